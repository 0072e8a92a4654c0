"""The image pass: the relit (or truth, error, coverage, depth) image into the window.

One full-screen triangle (``shaders/fullscreen.vert``) drawn into the viewport of
the image's visible part by ``shaders/viewer_display.frag``; each fragment fetches
its field pixel (nearest, or bilinear between neighbouring pixels' colours) from the
relighter's output texture directly, so the relit image never leaves the GPU. The transfer to 8 bits is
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
UNCOVERED_ERROR = (0.10, 0.10, 0.35)
# The depth mode's colour map (viewer_display.frag's colour_map): viridis through 5 stops.
COLOUR_MAP = ((0.267, 0.005, 0.329), (0.231, 0.322, 0.545), (0.129, 0.569, 0.549),
              (0.369, 0.788, 0.384), (0.993, 0.906, 0.144))
ODD_LAYER_SHADE = 0.75  # odd depth layers darker: the layers show as bands
# The coverage mode's classes, their names and colours (viewer_display.frag's
# coverage_colour; classes 1 and 2 are shaded by the relit image's luminance).
COVERAGE_CLASSES = (("not seen", (0.08, 0.08, 0.08)), ("inside the grid", (0.20, 0.75, 0.35)),
                    ("outside the grid", (1.00, 0.55, 0.10)),
                    ("unlit or no depth", (0.30, 0.40, 1.00)))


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


def colour_map(t: np.ndarray) -> np.ndarray:
    """The depth colour map: float64 ``(..., 3)`` of ``t`` in [0, 1] (clipped), dark purple
    at 0 through blue and green to yellow at 1, linear between :data:`COLOUR_MAP`'s stops."""
    s = np.clip(np.asarray(t, np.float64), 0.0, 1.0) * (len(COLOUR_MAP) - 1)
    k = np.minimum(np.floor(s).astype(int), len(COLOUR_MAP) - 2)
    f = (s - k)[..., None]
    stops = np.asarray(COLOUR_MAP)
    return stops[k] * (1 - f) + stops[k + 1] * f


def depth_colour(texels: np.ndarray) -> np.ndarray:
    """The depth mode's colours, float64 ``(H, W, 3)``, of :func:`depth_texels`' output.

    :func:`colour_map` of ``1 - d`` (``d`` the depth scaled to [0, 1]: near is bright);
    pixels in odd depth layers are shaded by :data:`ODD_LAYER_SHADE`, so the layers show
    as bands over the depth. Black where nothing is seen.
    """
    d, layer = (np.asarray(texels[..., k], np.float64) for k in (0, 1))
    odd = (layer >= 0) & (np.mod(layer, 2.0) >= 0.5)
    colour = colour_map(1.0 - np.maximum(d, 0.0)) * np.where(odd, ODD_LAYER_SHADE, 1.0)[..., None]
    return np.where((d < 0)[..., None], 0.0, colour)


def depth_texels(field: Field, layers=None) -> np.ndarray | None:
    """What the depth mode shows, float32 ``(H, W, 3)``: depth scaled to [0, 1] over its
    finite range (-1 where nothing is seen), the depth layer (-1 where none, or
    everywhere when ``layers`` is None) and 0 (the coverage class, set per frame by
    :meth:`Display.set_coverage`); None for a field without depth.

    ``layers`` is a ``rif.core.layers.LayeredDepth`` of this field (what ``rif relight
    --layers auto`` uses): its index map is shown as it is.
    """
    if field.depth is None:
        return None
    a = np.asarray(field.depth, np.float64)
    seen = np.isfinite(a) & (a > 0)
    if field.mask is not None:
        seen &= field.mask
    out = np.full((*a.shape, 3), -1.0, np.float32)
    out[..., 2] = 0.0
    if seen.any():
        lo, hi = float(a[seen].min()), float(a[seen].max())
        out[..., 0] = np.where(seen, (a - lo) / (hi - lo) if hi > lo else 0.0, -1.0)
    if layers is not None:
        out[..., 1] = np.where(seen & layers.valid, layers.index, -1)
    return out


def depth_range(field: Field) -> tuple[float, float] | None:
    """The finite depth range (distance along the rays) the depth mode's map spans."""
    if field.depth is None:
        return None
    a = np.asarray(field.depth, np.float64)
    seen = np.isfinite(a) & (a > 0) & (field.mask if field.mask is not None else True)
    return (float(a[seen].min()), float(a[seen].max())) if seen.any() else None


def coverage_classes(field: Field, lights, policy: str) -> np.ndarray:
    """Each pixel's :data:`COVERAGE_CLASSES` index, uint8 ``(H, W)``: 0 not seen (off the
    mask), 3 where a light relit from depth cannot light it (no depth, or the light on
    the far side of its surface point), else 2 where some light's query leaves the light
    grid (``rif.core.relight.outside_grid``: clamped, or zero under ``zero``), else 1."""
    from rif.core.directional import point_query
    from rif.core.lights import light_needs_depth
    from rif.core.relight import outside_grid, plane_query, surface_points

    h, w = field.shape[:2]
    seen = np.ones((h, w), bool) if field.mask is None else np.asarray(field.mask, bool)
    classes = np.where(seen, 1, 0).astype(np.uint8)
    off = [x for x in lights if light_needs_depth(x, field.light_kind)]
    query = point_query if field.light_kind == "directional" else plane_query
    unlit = np.zeros((h, w), bool)
    if off and field.depth is None:
        unlit[:] = True
    elif off:
        points, valid = surface_points(field)
        unlit = ~valid
        for light in off:
            unlit |= ~query(points, light)[2]
    usable = lights if field.depth is not None else [
        x for x in lights if not light_needs_depth(x, field.light_kind)]
    classes[seen & outside_grid(field, usable)] = 2
    classes[seen & unlit] = 3
    return classes


class Display:
    """Draws the image rectangle; owns the truth and depth (+ coverage) textures."""

    def __init__(self, ctx: moderngl.Context, field: Field, depth: np.ndarray | None) -> None:
        self.ctx = ctx
        h, w, c = field.shape
        self.size, self.channels = (w, h), c
        self._vaos: dict[tuple, tuple[moderngl.Program, moderngl.VertexArray]] = {}
        self.truth = self._texture(np.zeros((h, w, 4), np.float32))
        texels = depth if depth is not None else np.full((h, w, 3), -1.0, np.float32)
        self._texels = np.ascontiguousarray(texels, np.float32)
        self._texels[..., 2] = 0.0
        self.depth = self._texture(self._texels)

    def _texture(self, data: np.ndarray) -> moderngl.Texture:
        h, w, comps = data.shape
        tex = self.ctx.texture((w, h), comps, np.ascontiguousarray(data, np.float32).tobytes(),
                               dtype="f4")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return tex

    def _program(self, mode: str, srgb: bool, held: bool, smooth: bool
                 ) -> tuple[moderngl.Program, moderngl.VertexArray]:
        """The program of one display mode: each mode compiles only what it reads."""
        key = (mode, srgb, held, smooth)
        if key not in self._vaos:
            defines = {"CHANNELS": self.channels, "MODE": MODE_INDEX[mode], "SRGB": int(srgb),
                       "ADD_HELD": int(held), "SMOOTH": int(smooth)}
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

    def set_coverage(self, classes: np.ndarray) -> None:
        """Upload :func:`coverage_classes` (once per light change, in the coverage mode)."""
        self._texels[..., 2] = classes
        self.depth.write(self._texels.tobytes())

    def draw(self, relit: moderngl.Texture, held: moderngl.Texture | None, layout: Layout,
             state: ViewerState) -> None:
        """Draw the current mode into the visible part of the image rectangle of the bound
        framebuffer; ``held`` (the still lights' sum, or None) is added to ``relit``."""
        if not layout.visible:
            return
        self.ctx.viewport = layout.viewport()
        self.ctx.disable(moderngl.BLEND)
        prog, vao = self._program(state.mode, state.srgb, held is not None, state.smooth)
        _set(prog, "u_origin", layout.gl_origin())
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
