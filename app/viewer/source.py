"""The relit image as a GL texture, made where it is cheapest.

``RelitSource.update(lights, policy)`` returns a texture holding the relit image in
the layout of ``rif.gl.relighter.GLRelighter.output_texture`` (the field's channels,
then the count of reasons a pixel is uncovered; one texel per field pixel, row 0 at
the image's top). On-plane lights are drawn by ``GLRelighter.render`` into its own
framebuffer: the field was uploaded once, a change of lights writes only uniforms,
and nothing is read back. While one light of several is dragged only that light is
drawn; the others' sum, drawn once, waits in :attr:`held` for the display to add.
Off-plane and directional lights are drawn the same way, from the field's depth. A
light set the GL relighter refuses (a ``LightError``: say, lights that need depth on a
field without it) falls back to ``rif.core.relight.NumpyRelighter`` with the result
uploaded, and ``note`` says so; ``backend="numpy"`` always does that.
"""

from __future__ import annotations

from collections.abc import Sequence

import moderngl
import numpy as np

from rif.core.field import Field
from rif.core.lights import Light, LightError
from rif.core.relight import NumpyRelighter, Relit
from rif.gl.error_model import is_software_renderer

BACKENDS = ("gl", "numpy")
VARIANTS = ("auto", "hardware", "exact")


def choose_variant(variant: str, renderer: str) -> str:
    """``auto``: ``exact`` on a software rasteriser, ``hardware`` on a GPU."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, not {variant!r}")
    if variant != "auto":
        return variant
    # On a software rasteriser the texelFetch ("exact") variant is the faster one: a
    # hardware-filtered fetch costs more than the four texelFetch it replaces
    # (rif.gl.textures: 6.0 vs 8.3 ms per 512x512 light, float).
    return "exact" if is_software_renderer(renderer) else "hardware"


class RelitSource:
    """Relit images for the viewer; ``path`` is ``"gl"`` or ``"numpy"`` (the last one)."""

    def __init__(self, ctx: moderngl.Context, field: Field, backend: str = "gl",
                 precision: str = "half", variant: str = "auto") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, not {backend!r}")
        self.ctx, self.field = ctx, field
        self.numpy = NumpyRelighter(field)
        self.gl = None
        self.variant = choose_variant(variant, ctx.info["GL_RENDERER"])
        self.precision = precision
        if backend == "gl":
            from rif.gl.relighter import GLRelighter

            self.gl = GLRelighter(field, ctx=ctx, precision=precision, variant=self.variant)
        h, w, c = field.shape
        self._components = 2 if c == 1 else 4
        self._upload = ctx.texture((w, h), self._components, dtype="f4")
        self._upload.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.texture: moderngl.Texture = self._upload
        self._held = ctx.texture((w, h), self._components, dtype="f4")  # the still lights
        self._held.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self._held_fbo = ctx.framebuffer(color_attachments=[self._held])
        self.held: moderngl.Texture | None = None
        self._held_key: tuple | None = None
        self._keys: tuple | None = None
        self.path = "numpy"
        self.note = "" if backend == "gl" else "NumPy relighting (--backend numpy)"

    def update(self, lights: Sequence[Light], policy: str = "clamp",
               keys: Sequence[tuple] | None = None) -> moderngl.Texture:
        """Relight and return the texture that holds the result (plus :attr:`held`).

        ``keys`` (one hashable per light) let a drag draw only the light that moved:
        when exactly one key changed since the last update, the other lights' sum is
        drawn once into :attr:`held` and the display pass adds it, so every further
        frame of the drag costs one light whatever the number of lights.
        """
        self.held = None
        if self.gl is not None:
            try:
                self._gl_update(lights, policy, keys)
            except LightError as exc:  # a light set the GL relighter refuses
                reason = " ".join(str(exc).split())
                self.note = f"NumPy relighting (the GL path refused: {reason})"
                self.held, self._held_key, self._keys = None, None, None
            else:
                self.texture, self.path, self.note = self.gl.output_texture, "gl", ""
                return self.texture
        relit = self.numpy.relight(lights, policy=policy)
        h, w, c = self.field.shape
        packed = np.zeros((h, w, self._components), np.float32)
        packed[..., :c] = relit.image
        packed[..., c] = ~relit.coverage
        self._upload.write(packed.tobytes())
        self.texture, self.path = self._upload, "numpy"
        return self.texture

    def _moving(self, policy: str, keys: Sequence[tuple] | None) -> int | None:
        """The one light whose key changed since the last update, or None."""
        last, self._keys = self._keys, None if keys is None else (policy, tuple(keys))
        if keys is None or last is None or last[0] != policy or len(last[1]) != len(keys):
            return None
        changed = [k for k, (a, b) in enumerate(zip(last[1], keys, strict=True)) if a != b]
        return changed[0] if len(changed) == 1 and len(keys) > 1 else None

    def _gl_update(self, lights: Sequence[Light], policy: str, keys) -> None:
        moving = self._moving(policy, keys)
        if moving is None:
            self.gl.render(lights, policy)
            return
        others = [x for k, x in enumerate(lights) if k != moving]
        held_key = (policy, moving, tuple(x for k, x in enumerate(keys) if k != moving))
        if held_key != self._held_key:
            self.gl.render(others, policy)
            self.ctx.copy_framebuffer(self._held_fbo, self.gl.fbo)
            self._held_key = held_key
        self.gl.render([lights[moving]], policy)
        self.held = self._held

    def read(self) -> Relit:
        """The last result on the CPU (for the error statistics): reads the textures back."""
        h, w, c = self.field.shape
        raw = np.frombuffer(self.texture.read(), np.float32).reshape(h, w, self._components)
        if self.held is not None:
            raw = raw + np.frombuffer(self.held.read(), np.float32).reshape(raw.shape)
        return Relit(raw[..., :c].copy(), raw[..., c] == 0.0)

    def release(self) -> None:
        self._held_fbo.release()
        self._held.release()
        self._upload.release()
        if self.gl is not None:
            self.gl.release()
