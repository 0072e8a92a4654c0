"""Ground truth for ``rif view --scene``: the exact image, its error, the sampling bound.

``Reference`` loads the scene the field was synthesised from (at the field's
resolution; its camera must be the field's) and ray casts its G-buffer once. The
float64 truth (``rif.scenes.truth.exposure``) is recomputed when the lights change and the
display needs it; the error statistics are ``rif.core.metrics.error_stats`` of
``rif.core.metrics.greylevel_error`` over the pixels both cover. The spacing the paper's
bound allows for the scene (``rif.theory.sampling.scene_spacing``, a certified search that
takes a while) runs once in a background thread; until it is done the panel says so.
"""

from __future__ import annotations

import threading
from dataclasses import replace
from collections.abc import Sequence

import numpy as np

from rif.errors import InputError
from rif.core.field import Field
from rif.core.lights import Light
from rif.core.metrics import ErrorStats, error_stats, greylevel_error
from rif.core.relight import Relit

CAMERA_ATOL = 1e-6  # K, R, C of the scene and of the field agree to file rounding


class Reference:
    """The scene behind a field: truth images, errors and the sampling bound."""

    def __init__(self, scene_name: str, field: Field, tolerance: float) -> None:
        from rif.scenes.scene import gbuffer, load_scene

        scene = load_scene(scene_name)
        h, w, c = field.shape
        if (scene.camera.width, scene.camera.height) != (w, h):
            scene = scene.with_resolution(w, h)
        cam, fc = scene.camera, field.camera
        if not all(np.allclose(a, b, atol=CAMERA_ATOL)
                   for a, b in ((cam.K, fc.K), (cam.R, fc.R), (cam.C, fc.C))):
            raise InputError(f"scene {scene.name!r} has another camera than the field: give the "
                             "scene the field was synthesised from")
        if scene.channels != c:
            raise InputError(f"scene {scene.name!r} has {scene.channels} channel(s), the field {c}")
        self.scene, self.field = scene, field
        self.gbuf = gbuffer(scene)
        self._key: tuple | None = None
        self._surface = None  # rif.scenes.truth.Surface of the G-buffer, made on first use
        self._truth = np.zeros((h, w, c))
        self.bound: dict | None = None
        self.bound_note = "computing the sampling bound..."
        self._thread = threading.Thread(target=self._find_bound, args=(tolerance,), daemon=True)
        self._thread.start()

    def truth(self, lights: Sequence[Light], key: tuple) -> tuple[np.ndarray, bool]:
        """The float64 truth ``(H, W, C)`` under ``lights``; and whether it changed."""
        if key == self._key:
            return self._truth, False
        from rif.scenes.truth import exposure, surface

        if self._surface is None:  # the G-buffer's lit pixels, once per viewer
            self._surface = surface(self.scene, self.gbuf)
        h, w, c = self.field.shape
        lights = list(lights)
        self._truth = (exposure(self.scene, self.gbuf, lights, self._surface) if lights
                       else np.zeros((h, w, c)))
        self._key = key
        return self._truth, True

    def stats(self, relit: Relit, i_max: float, tolerance: float) -> ErrorStats | None:
        """Greylevel error of ``relit`` against the current truth, over covered pixels."""
        mask = relit.coverage & self.gbuf.coverage
        if not mask.any():
            return None
        err = greylevel_error(relit.image, self._truth, i_max)
        return error_stats(err, mask, tolerance)

    def wait_bound(self, timeout: float) -> dict | None:
        """The sampling bound, waiting up to ``timeout`` seconds for its search."""
        self._thread.join(timeout)
        return self.bound

    def _find_bound(self, tolerance: float) -> None:
        try:
            from rif.theory.sampling import scene_spacing
        except ImportError:
            self.bound_note = "sampling bound: rif.theory.sampling.scene_spacing is not available"
            return
        try:
            kind = self.field.light_kind  # a directional field: its (u, v) bound, its I_max
            scene = self.scene if kind == "point" else replace(self.scene, i_max=self.field.i_max)
            step, why = scene_spacing(scene, self.gbuf, tolerance=tolerance, mode="2d",
                                      light_kind=kind)
        except Exception as exc:  # the bound is informative; the viewer carries on
            self.bound_note = f"sampling bound failed: {' '.join(str(exc).split())[:160]}"
            return
        grid = self.field.grid
        self.bound = {"spacing_bound": float(step), "dq": grid.dq, "dr": grid.dr,
                      "tolerance": tolerance, "undersampled": max(grid.dq, grid.dr) > step,
                      **{k: v for k, v in dict(why).items() if isinstance(v, int | float | str)}}
        self.bound_note = ""
