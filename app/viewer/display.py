"""The image pass: the relit (or truth, error, coverage, depth) image into the window.

One full-screen triangle (``shaders/fullscreen.vert``) drawn into the viewport of
the image rectangle by ``shaders/viewer_display.frag``; each fragment fetches its
field pixel (nearest, integer zoom) from the relighter's output texture directly,
so the relit image never leaves the GPU. The transfer to 8 bits is
``rif.io.images.to_display`` of ``E * 2**exposure`` (linear or sRGB); the error map
is ``rif.core.metrics.greylevel_error`` coloured by :func:`error_colour`.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from rif.core.field import Field
from rif.gl.programs import get_program

from .mapping import Layout
from .state import DISPLAY_MODES, ViewerState

MODE_INDEX = {name: k for k, name in enumerate(DISPLAY_MODES)}
# Error colours (the GLSL twin is viewer_display.frag's error_colour).
ERROR_ZERO, ERROR_AT_TOLERANCE = (0.05, 0.05, 0.05), (0.10, 0.80, 0.20)
ERROR_OVER, ERROR_FAR_OVER = (1.0, 0.65, 0.0), (1.0, 0.0, 0.0)  # far: 4x the tolerance
UNCOVERED_ERROR, UNCOVERED_COVERAGE = (0.10, 0.10, 0.35), (1.0, 0.0, 1.0)
LAYER_EVEN, LAYER_ODD = (0.35, 0.55, 0.95), (0.95, 0.75, 0.30)  # alternate depth layers


def error_colour(error: np.ndarray, tolerance: float) -> np.ndarray:
    """The error map's colours: float64 ``(..., 3)`` in [0, 1] of greylevel errors ``(...)``.

    Up to the tolerance a ramp from near black to green; above it orange, turning red
    at 4x the tolerance.
    """
    t = np.asarray(error, np.float64)[..., None] / tolerance
    below = np.add(ERROR_ZERO, np.multiply(np.subtract(ERROR_AT_TOLERANCE, ERROR_ZERO),
                                           np.clip(t, 0, 1)))
    far = np.clip((t - 1) / 3, 0, 1)
    above = np.add(ERROR_OVER, np.multiply(np.subtract(ERROR_FAR_OVER, ERROR_OVER), far))
    return np.where(t <= 1, below, above)


def depth_colour(texels: np.ndarray) -> np.ndarray:
    """The depth mode's colours, float64 ``(H, W, 3)``, of :func:`depth_texels`' output.

    Nearer is brighter (``1 - 0.6 d``, ``d`` the depth scaled to [0, 1]); with layers,
    alternate layers are blue and amber, a little brighter every layer for six
    layers; black where nothing is seen. The GLSL twin is viewer_display.frag.
    """
    d, layer = (np.asarray(texels[..., k], np.float64) for k in (0, 1))
    shade = (1.0 - 0.6 * np.maximum(d, 0.0))[..., None]
    base = np.where((np.mod(layer, 2.0) < 0.5)[..., None], LAYER_EVEN, LAYER_ODD)
    base = base * (0.55 + 0.09 * np.mod(layer, 6.0))[..., None]
    colour = np.where((layer >= 0)[..., None], base * shade, shade * np.ones(3))
    return np.where((d < 0)[..., None], 0.0, colour)


def depth_texels(field: Field, layers=None) -> np.ndarray | None:
    """What the depth mode shows, float32 ``(H, W, 2)``: depth scaled to [0, 1] over its
    finite range (-1 where nothing is seen) and the depth layer (-1 where none, or
    everywhere when ``layers`` is None); None for a field without depth.

    ``layers`` is a ``rif.core.layers.LayerTable``; a pixel's layer is that of the ``z``
    (distance to the qr plane) of its surface point.
    """
    if field.depth is None:
        return None
    a = np.asarray(field.depth, np.float64)
    seen = np.isfinite(a) & (a > 0)
    if field.mask is not None:
        seen &= field.mask
    out = np.full((*a.shape, 2), -1.0, np.float32)
    if seen.any():
        lo, hi = float(a[seen].min()), float(a[seen].max())
        out[..., 0] = np.where(seen, (a - lo) / (hi - lo) if hi > lo else 0.0, -1.0)
    if layers is not None:
        rays = field.camera.rays()
        z = field.camera.C[2] + np.where(seen, a, 0.0) * rays[..., 2]
        k = layers.layer_of(np.where(seen, z, np.inf), rays[..., 2])
        out[..., 1] = np.where(seen, k, -1)
    return out


class Display:
    """Draws the image rectangle; owns the truth and depth textures."""

    def __init__(self, ctx: moderngl.Context, field: Field, depth: np.ndarray | None) -> None:
        self.ctx = ctx
        h, w, c = field.shape
        self.size, self.channels = (w, h), c
        self._vaos: dict[tuple, tuple[moderngl.Program, moderngl.VertexArray]] = {}
        self.truth = self._texture(np.zeros((h, w, 4), np.float32))
        texels = depth if depth is not None else np.full((h, w, 2), -1.0, np.float32)
        self.depth = self._texture(np.ascontiguousarray(texels, np.float32))

    def _texture(self, data: np.ndarray) -> moderngl.Texture:
        h, w, comps = data.shape
        tex = self.ctx.texture((w, h), comps, np.ascontiguousarray(data, np.float32).tobytes(),
                               dtype="f4")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return tex

    def _program(self, mode: str, srgb: bool, held: bool
                 ) -> tuple[moderngl.Program, moderngl.VertexArray]:
        """The program of one display mode: each mode compiles only what it reads."""
        key = (mode, srgb, held)
        if key not in self._vaos:
            defines = {"CHANNELS": self.channels, "MODE": MODE_INDEX[mode], "SRGB": int(srgb),
                       "ADD_HELD": int(held)}
            prog = get_program(self.ctx, "fullscreen.vert", "viewer_display.frag", defines)
            for name, value in (("u_relit", 0), ("u_truth", 1), ("u_depth", 2), ("u_held", 3),
                                ("u_size", self.size)):
                _set(prog, name, value)
            self._vaos[key] = (prog, self.ctx.vertex_array(prog, []))
        return self._vaos[key]

    def set_truth(self, image: np.ndarray) -> None:
        """Upload a ground-truth exposure image ``(H, W, C)`` (once per light change)."""
        h, w = image.shape[:2]
        data = np.zeros((h, w, 4), np.float32)
        data[..., : image.shape[2]] = image
        self.truth.write(data.tobytes())

    def draw(self, relit: moderngl.Texture, held: moderngl.Texture | None, layout: Layout,
             state: ViewerState) -> None:
        """Draw the current mode into the image rectangle of the bound framebuffer;
        ``held`` (the still lights' sum, or None) is added to ``relit``."""
        if not layout.visible:
            return
        x, y, w, h = layout.viewport()
        self.ctx.viewport = (x, y, w, h)
        self.ctx.disable(moderngl.BLEND)
        prog, vao = self._program(state.mode, state.srgb, held is not None)
        _set(prog, "u_origin", (float(x), float(y)))
        _set(prog, "u_zoom", float(layout.zoom))
        _set(prog, "u_gain", math.pow(2.0, state.exposure) / state.i_max)
        _set(prog, "u_error_scale", 255.0 / state.i_max)
        _set(prog, "u_tolerance", float(state.tolerance))
        relit.use(0)
        self.truth.use(1)
        self.depth.use(2)
        if held is not None:
            held.use(3)
        vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        for _, vao in self._vaos.values():
            vao.release()
        self._vaos.clear()
        self.truth.release()
        self.depth.release()


def _set(prog: moderngl.Program, name: str, value) -> None:
    """Set a uniform the program kept (a mode that does not read it has none)."""
    if name in prog:
        prog[name].value = value
