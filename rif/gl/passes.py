"""One fragment pass: the GL plumbing every program of ``rif.gl`` shares.

:class:`GLPass` owns what ``GLRelighter``, ``GLBaseline`` and ``GLCapture`` would each
repeat: the context (given, or made here and released with the pass), the textures
and framebuffer it allocates (released together), one vertex array per program, the
coverage-mask texture, the GL state of a draw (scoped: :meth:`GLPass.scope` binds the
framebuffer and textures and turns every capability off through ``ctx.scope``, which
restores the framebuffer and the capabilities bound before), light batches written
into the ``u_light_position`` / ``u_light_intensity`` arrays, additive blending of
the later draws into a tile, and float32 readback. A subclass supplies only its
program's defines, uniforms and textures.

Blending: a tile's first draw in a scope replaces what the framebuffer held, every
later draw into the same tile adds to it (``ONE, ONE``, ``FUNC_ADD``): light transport
is linear, so the sum over light batches and field chunks is the relit image.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING

import numpy as np

from rif.core.directional import direction_coords
from rif.core.lights import DirectionalLight, Light, LightError, PointLight, intensity_for_channels
from rif.gl.programs import get_program, set_uniform, write_uniform

if TYPE_CHECKING:
    import moderngl

LIGHT_BATCH = 256  # lights per draw: 2 vec4 each, within GL 3.3's 1024 fragment uniform vectors
Viewport = tuple[int, int, int, int]


def light_bucket(n: int) -> int:
    """The uniform array size (``MAX_LIGHTS``) compiled for ``n`` lights: the next power
    of two, at most ``LIGHT_BATCH``, so a few programs serve every light count."""
    return 1 << (min(max(n, 1), LIGHT_BATCH) - 1).bit_length()


def light_uniforms(lights: Sequence[Light], channels: int,
                   light_kind: str = "point") -> tuple[np.ndarray, np.ndarray]:
    """The ``u_light_position`` / ``u_light_intensity`` arrays of ``lights``.

    Returns float32 ``(n, 4)`` homogeneous positions (``w = 1``: point at ``(q, r, z)``;
    ``w = 0``: directional, ``xyz`` the unit direction towards the light; a directional
    light on a directional field, ``light_kind="directional"``: ``(u, v, 0, 0)``, its grid
    coordinates computed here in float64) and float32 ``(n, 3)`` RGB intensities (a
    scalar repeated).

    Raises
    ------
    LightError : a light that is neither a point nor a directional light; an RGB
        intensity on a one-channel field.
    """
    position = np.zeros((len(lights), 4), np.float32)
    intensity = np.zeros((len(lights), 3), np.float32)
    for n, light in enumerate(lights):
        if isinstance(light, DirectionalLight) and light_kind == "directional":
            position[n] = (*direction_coords(light.direction), 0.0, 0.0)
        elif isinstance(light, DirectionalLight):
            position[n] = (*light.direction, 0.0)
        elif isinstance(light, PointLight):
            position[n] = (*light.position, 1.0)
        else:
            raise LightError(f"GL relights point or directional lights, not {light!r}")
        intensity[n] = np.resize(intensity_for_channels(light, channels), 3)
    return position, intensity


def mask_bytes(mask: np.ndarray) -> bytes:
    """A bool ``(H, W)`` coverage mask as R8 unorm texels: 1.0 covered, 0.0 not."""
    return np.where(np.asarray(mask) != 0, np.uint8(255), np.uint8(0)).tobytes()  # no uint8 wrap-around


class GLPass:
    """The context, objects, state and readback of one kind of full-screen pass.

    Parameters
    ----------
    ctx : a context from ``rif.gl.context``; None makes one, released with the pass.
    """

    def __init__(self, ctx: moderngl.Context | None = None) -> None:
        self._own_ctx = ctx is None
        if ctx is None:
            from rif.gl.context import create_context

            ctx = create_context()
        self.ctx = ctx
        self._objects: list = []  # released by release(), last first
        self._vaos: dict = {}
        self.fbo: moderngl.Framebuffer | None = None
        self.output_texture: moderngl.Texture | None = None

    # -- objects ---------------------------------------------------------------------

    def keep(self, obj):
        """Register a GL object to be released with the pass; returns it."""
        self._objects.append(obj)
        return obj

    def texture(self, size: tuple[int, int], components: int, data: bytes | None = None,
                dtype: str = "f4"):
        """A nearest-filtered 2D texture, released with the pass."""
        tex = self.keep(self.ctx.texture(size, components, data, dtype=dtype))
        tex.filter = (self.ctx.NEAREST, self.ctx.NEAREST)
        return tex

    def mask_texture(self, mask: np.ndarray | None):
        """The coverage mask bool ``(H, W)`` as an R8 texture (``u_mask``), or None."""
        if mask is None:
            return None
        h, w = mask.shape
        return self.texture((w, h), 1, mask_bytes(mask), dtype="f1")

    def target(self, size: tuple[int, int], components: int, *, renderbuffer: bool = False):
        """Make the float32 colour target ``(width, height)`` and its framebuffer
        (``self.fbo``); a texture (``self.output_texture``) unless ``renderbuffer``."""
        ctx = self.ctx
        if renderbuffer:
            color = self.keep(ctx.renderbuffer(size, components=components, dtype="f4"))
        else:
            color = self.texture(size, components, dtype="f4")
            self.output_texture = color
        self.fbo = self.keep(ctx.framebuffer(color_attachments=[color]))
        return self.fbo

    def program_for(self, vertex: str, fragment: str, defines: Mapping[str, int | str]
                    ) -> tuple[moderngl.Program, moderngl.VertexArray]:
        """The specialised program (cached per context) and this pass's vertex array
        for it (no attributes: the vertex shader makes its vertices)."""
        prog = get_program(self.ctx, vertex, fragment, defines)
        if prog not in self._vaos:
            self._vaos[prog] = self.ctx.vertex_array(prog, [])
        return prog, self._vaos[prog]

    # -- drawing ---------------------------------------------------------------------

    @contextmanager
    def scope(self, textures: Iterable[tuple[object, int]] = ()):
        """Draw into ``self.fbo`` with ``textures`` (``(texture, unit)`` pairs, None
        skipped) bound, every capability off (blending, depth test, culling) and
        additive blend factors; the framebuffer and capabilities bound before are
        restored on exit (``ctx.scope``), and the viewport reset to the whole target."""
        ctx = self.ctx
        # Textures are bound here, not by ctx.scope: moderngl 5.13's scope binds them
        # with an enum Mesa rejects (GL_INVALID_ENUM).
        with ctx.scope(self.fbo, enable_only=ctx.NOTHING):
            for tex, unit in textures:
                if tex is not None:
                    tex.use(unit)
            ctx.blend_func = ctx.ONE, ctx.ONE
            ctx.blend_equation = ctx.FUNC_ADD
            self._drawn: set[tuple[int, int]] = set()
            try:
                yield
            finally:
                self.fbo.viewport = (0, 0, *self.fbo.size)

    def draw(self, vao: moderngl.VertexArray, viewport: Viewport, mode: int | None = None,
             vertices: int = 3, instances: int = 1, replace: bool = False) -> None:
        """One draw into ``viewport`` (inside :meth:`scope`): the tile's first draw
        (or any with ``replace``) replaces, later draws into the same tile add."""
        ctx = self.ctx
        tile = viewport[:2]
        if tile in self._drawn and not replace:
            ctx.enable(ctx.BLEND)
        else:
            ctx.disable(ctx.BLEND)
            self._drawn.add(tile)
        self.fbo.viewport = viewport
        vao.render(ctx.TRIANGLES if mode is None else mode, vertices=vertices,
                   instances=instances)

    def draw_lights(self, prog: moderngl.Program, vao: moderngl.VertexArray,
                    position: np.ndarray, intensity: np.ndarray,
                    tiles: Sequence[tuple[Viewport, Callable[[], None] | None]]) -> None:
        """Every light batch over every tile (inside :meth:`scope`).

        ``position`` float32 ``(n, 4)`` and ``intensity`` ``(n, 3)`` are written a batch
        (the program's ``u_light_position`` length) at a time; ``tiles`` are
        ``(viewport, bind)`` pairs, ``bind()`` setting that tile's textures and uniforms.
        """
        size = prog["u_light_position"].array_length if "u_light_position" in prog else 1
        for start in range(0, max(len(position), 1), size):
            self._write_lights(prog, size, position[start:start + size],
                               intensity[start:start + size])
            for viewport, bind in tiles:
                if bind is not None:
                    bind()
                self.draw(vao, viewport)

    @staticmethod
    def _write_lights(prog, size: int, position: np.ndarray, intensity: np.ndarray) -> None:
        set_uniform(prog, "u_light_count", len(position))
        for name, data, width in (("u_light_position", position, 4),
                                  ("u_light_intensity", intensity, 3)):
            pad = np.zeros((size, width), np.float32)
            pad[: len(data)] = data
            write_uniform(prog, name, pad.tobytes())

    # -- results ---------------------------------------------------------------------

    def read(self, viewport: Viewport, components: int) -> np.ndarray:
        """The float32 framebuffer in ``viewport``: ``(height, width, components)``."""
        _, _, w, h = viewport
        raw = self.fbo.read(viewport=viewport, components=components, dtype="f4")
        return np.frombuffer(raw, np.float32).reshape(h, w, components)

    def release(self) -> None:
        """Free every object of the pass (and the context, if the pass made it)."""
        for vao in self._vaos.values():
            vao.release()
        self._vaos = {}
        if self.fbo is not None and self.ctx is not None and self.ctx.fbo is self.fbo:
            self.ctx.detect_framebuffer(0).use()  # never leave a deleted framebuffer bound
        for obj in reversed(self._objects):
            obj.release()
        self._objects = []
        self.fbo = self.output_texture = None
        if self._own_ctx and self.ctx is not None:
            self.ctx.release()
            self.ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.release()


__all__ = ["LIGHT_BATCH", "GLPass", "light_bucket", "light_uniforms", "mask_bytes"]
