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
from rif.core.lights import DirectionalLight, Light, PointLight, intensity_for_channels
from rif.core.relight import Relit
from rif.gl.programs import get_program
from rif.gl.textures import PRECISIONS, storage_exponent

if TYPE_CHECKING:
    import moderngl

VERTEX, FRAGMENT = "fullscreen.vert", "baseline.frag"
LIGHT_BATCH = 256  # lights per draw (2 vec4 uniforms each, as rif.gl.relighter)


def light_uniforms(lights: Sequence[Light], channels: int) -> tuple[np.ndarray, np.ndarray]:
    """float32 ``(n, 4)`` positions (``w = 1``) or directions (``w = 0``) and ``(n, 3)``
    intensities of ``lights``."""
    position = np.zeros((len(lights), 4), np.float32)
    intensity = np.zeros((len(lights), 3), np.float32)
    for n, light in enumerate(lights):
        if isinstance(light, DirectionalLight):
            position[n] = (*light.direction, 0.0)
        elif isinstance(light, PointLight):
            position[n] = (*light.position, 1.0)
        else:
            raise InputError(f"a baseline evaluates point or directional lights, not {light!r}")
        intensity[n] = np.resize(intensity_for_channels(light, channels), 3)
    return position, intensity


class GLBaseline:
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
        self._own_ctx = ctx is None
        if ctx is None:
            from rif.gl.context import create_context

            ctx = create_context()
        self.ctx, self.fit, self.precision = ctx, fit, precision
        h, w, c = fit.shape
        self.channels = c
        dtype = PRECISIONS[precision]
        coef = fit.coefficients if fit.chroma is None else fit.coefficients[:, :, None, :]
        k = storage_exponent(coef, precision)
        self.storage_scale = float(2.0**-k)
        layers = np.ascontiguousarray(np.moveaxis(coef * np.float32(2.0**k), -1, 0), dtype)
        self._coef = ctx.texture_array((w, h, fit.terms), coef.shape[2], layers.tobytes(),
                                       dtype=dtype)
        self._textures = [self._coef]
        self._chroma = self._points = self._mask = None
        if fit.chroma is not None:
            self._chroma = self._texture(fit.chroma, dtype)
        if fit.points is not None:
            self._points = self._texture(fit.points.astype(np.float32), "f4")
        self.nbytes = sum(t.width * t.height * getattr(t, "layers", 1) * t.components
                          * int(t.dtype[1]) for t in self._textures)
        if mask is not None:
            m = np.ascontiguousarray(mask, np.uint8) * np.uint8(255)
            self._mask = ctx.texture((w, h), 1, m.tobytes(), dtype="f1")
            self._textures.append(self._mask)
        for tex in self._textures:
            tex.filter = (ctx.NEAREST, ctx.NEAREST)
        self._components = 2 if c == 1 else 4
        self.output_texture = ctx.texture((w, h), self._components, dtype="f4")
        self.fbo = ctx.framebuffer(color_attachments=[self.output_texture])
        self._vaos: dict = {}

    def _texture(self, data: np.ndarray, dtype: str):
        h, w, c = data.shape
        tex = self.ctx.texture((w, h), c, np.ascontiguousarray(data, dtype).tobytes(),
                               dtype=dtype)
        self._textures.append(tex)
        return tex

    def _program(self, lights: int):
        model = self.fit.model
        defines = {"MODEL_HSH": int(model.startswith("hsh")), "TERMS": self.fit.terms,
                   "CHANNELS": self.channels, "LRGB": int(self.fit.chroma is not None),
                   "PER_PIXEL": int(self.fit.points is not None),
                   "MAX_LIGHTS": 1 << (min(max(lights, 1), LIGHT_BATCH) - 1).bit_length(),
                   "HAS_MASK": int(self._mask is not None)}
        prog = get_program(self.ctx, VERTEX, FRAGMENT, defines)
        if prog not in self._vaos:
            self._vaos[prog] = self.ctx.vertex_array(prog, [])
        for name, value in (("u_coef", 0), ("u_chroma", 1), ("u_points", 2), ("u_mask", 3),
                            ("u_storage_scale", self.storage_scale),
                            ("u_centre", tuple(float(x) for x in self.fit.centre))):
            if name in prog:
                prog[name].value = value
        return prog, self._vaos[prog]

    def render(self, lights: Sequence[Light]) -> None:
        """Draw the image under ``lights`` into ``output_texture`` (no readback, no sync)."""
        position, intensity = light_uniforms(lights, self.channels)
        prog, vao = self._program(len(lights))
        size = prog["u_light_position"].array_length if "u_light_position" in prog else 1
        ctx, previous = self.ctx, self.ctx.fbo
        self.fbo.use()
        for unit, tex in ((0, self._coef), (1, self._chroma), (2, self._points), (3, self._mask)):
            if tex is not None:
                tex.use(unit)
        ctx.disable(ctx.DEPTH_TEST | ctx.CULL_FACE)
        ctx.blend_func = ctx.ONE, ctx.ONE
        ctx.blend_equation = ctx.FUNC_ADD
        for n, start in enumerate(range(0, max(len(lights), 1), size)):
            (ctx.enable if n else ctx.disable)(ctx.BLEND)  # later batches add
            part = slice(start, start + size)
            if "u_light_count" in prog:
                prog["u_light_count"].value = len(position[part])
            if "u_light_position" in prog:
                for name, data, width in (("u_light_position", position[part], 4),
                                          ("u_light_intensity", intensity[part], 3)):
                    pad = np.zeros((size, width), np.float32)
                    pad[: len(data)] = data
                    prog[name].write(pad.tobytes())
            vao.render(ctx.TRIANGLES, vertices=3)
        ctx.disable(ctx.BLEND)
        if previous is not None and previous is not self.fbo:
            previous.use()

    def relight(self, lights: Sequence[Light], *, policy: str = "clamp",
                depth: np.ndarray | None = None) -> Relit:
        """The image under ``lights``: ``Relit`` with float32 ``(H, W, C)`` and the mask as
        coverage (``policy`` and ``depth`` are accepted for the shared signature; a baseline
        is defined for every light and takes its directions from the fit)."""
        self.render(lights)
        h, w, c = self.fit.shape
        raw = self.fbo.read(viewport=(0, 0, w, h), components=self._components, dtype="f4")
        out = np.frombuffer(raw, np.float32).reshape(h, w, self._components)
        return Relit(out[..., :c].copy(), out[..., c] == 0.0)

    def release(self) -> None:
        """Free the textures and framebuffer (and the context, if this object made it)."""
        for vao in self._vaos.values():
            vao.release()
        self._vaos = {}
        for tex in self._textures:
            tex.release()
        self._textures = []
        if self.ctx.fbo is self.fbo:
            self.ctx.detect_framebuffer(0).use()
        self.fbo.release()
        self.output_texture.release()
        if self._own_ctx:
            self.ctx.release()

    def __enter__(self) -> GLBaseline:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


__all__ = ["GLBaseline", "light_uniforms"]
