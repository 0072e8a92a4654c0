"""``GLBaseline``: a PTM or HSH baseline (``rif.recover.baselines``) evaluated in GLSL.

The fit's coefficients are uploaded once as a 2D texture array (one layer per basis term,
one component per channel; half or float storage, a power-of-two scale keeping half in
range, as for the field), with the LRGB chroma and, in per-pixel mode, each pixel's world
point. ``shaders/baseline.frag`` computes the light's weight vector
(``shaders/include/baseline_basis.glsl``: ``to_local``, ``light_weights``, the twins of
``rif.recover.baselines.to_local`` / ``BaselineFit.light_weights``) and the dot product, summed over
the lights. ``relight()`` returns the same ``Relit`` as the other relighters (coverage: the
field's mask); ``render()`` only draws (benchmarks).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from rif.recover.baselines import BaselineFit
from rif.errors import InputError
from rif.core.lights import Light
from rif.core.relight import Relit
from rif.gl.passes import GLPass, light_bucket, light_uniforms
from rif.gl.programs import set_uniform
from rif.gl.textures import PRECISIONS, storage_exponent

if TYPE_CHECKING:
    import moderngl

VERTEX, FRAGMENT = "fullscreen.vert", "baseline.frag"


class GLBaseline(GLPass):
    """Evaluate a :class:`rif.recover.baselines.BaselineFit` in GLSL.

    Parameters
    ----------
    fit : the fitted model (``coefficients`` float32 ``(H, W, C, K)`` or ``(H, W, K)``).
    ctx : a context from ``rif.gl.context``; None makes (and later releases) one.
    precision : coefficient storage, ``"half"`` or ``"float"``.
    mask : bool ``(H, W)`` coverage (the field's), or None for every pixel.

    Attributes
    ----------
    nbytes : bytes of the model as uploaded (coefficients, chroma, points; not the mask).
    """

    def __init__(self, fit: BaselineFit, *, ctx: moderngl.Context | None = None,
                 precision: str = "float", mask: np.ndarray | None = None) -> None:
        if precision not in PRECISIONS:
            raise InputError(f"GL precision must be one of {tuple(PRECISIONS)}, not {precision!r}")
        super().__init__(ctx)
        ctx = self.ctx
        self.fit, self.precision = fit, precision
        h, w, c = fit.shape
        self.channels = c
        dtype = PRECISIONS[precision]
        coef = fit.coefficients if fit.chroma is None else fit.coefficients[:, :, None, :]
        k = storage_exponent(coef, precision)
        self.storage_scale = float(2.0**-k)
        layers = np.ascontiguousarray(np.moveaxis(coef * np.float32(2.0**k), -1, 0), dtype)
        self._coef = self.keep(ctx.texture_array((w, h, fit.terms), coef.shape[2],
                                                 layers.tobytes(), dtype=dtype))
        self._coef.filter = (ctx.NEAREST, ctx.NEAREST)
        self._chroma = self._points = None
        if fit.chroma is not None:
            self._chroma = self._image(fit.chroma, dtype)
        if fit.points is not None:
            self._points = self._image(fit.points.astype(np.float32), "f4")
        model = [t for t in (self._coef, self._chroma, self._points) if t is not None]
        self.nbytes = sum(t.width * t.height * getattr(t, "layers", 1) * t.components
                          * int(t.dtype[1]) for t in model)
        self._mask = self.mask_texture(mask)
        self._components = 2 if c == 1 else 4
        self.target((w, h), self._components)

    def _image(self, data: np.ndarray, dtype: str):
        h, w, c = data.shape
        return self.texture((w, h), c, np.ascontiguousarray(data, dtype).tobytes(), dtype=dtype)

    def _program(self, lights: int):
        model = self.fit.model
        defines = {"MODEL_HSH": int(model.startswith("hsh")), "TERMS": self.fit.terms,
                   "CHANNELS": self.channels, "LRGB": int(self.fit.chroma is not None),
                   "PER_PIXEL": int(self.fit.points is not None),
                   "MAX_LIGHTS": light_bucket(lights), "HAS_MASK": int(self._mask is not None)}
        prog, vao = self.program_for(VERTEX, FRAGMENT, defines)
        for name, value in (("u_coef", 0), ("u_chroma", 1), ("u_points", 2), ("u_mask", 3),
                            ("u_storage_scale", self.storage_scale),
                            ("u_centre", tuple(float(x) for x in self.fit.centre))):
            set_uniform(prog, name, value)
        return prog, vao

    def render(self, lights: Sequence[Light]) -> None:
        """Draw the image under ``lights`` into ``output_texture`` (no readback, no sync)."""
        position, intensity = light_uniforms(lights, self.channels)
        prog, vao = self._program(len(lights))
        h, w, _ = self.fit.shape
        bound = ((self._coef, 0), (self._chroma, 1), (self._points, 2), (self._mask, 3))
        with self.scope(bound):
            self.draw_lights(prog, vao, position, intensity, [((0, 0, w, h), None)])

    def relight(self, lights: Sequence[Light], *, policy: str = "clamp",
                depth: np.ndarray | None = None) -> Relit:
        """The image under ``lights``: ``Relit`` with float32 ``(H, W, C)`` and the mask as
        coverage (``policy`` and ``depth`` are accepted for the shared signature; a baseline
        is defined for every light and takes its directions from the fit)."""
        self.render(lights)
        h, w, c = self.fit.shape
        out = self.read((0, 0, w, h), self._components)
        return Relit(out[..., :c].copy(), out[..., c] == 0.0)


__all__ = ["GLBaseline"]
