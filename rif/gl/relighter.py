"""``GLRelighter``: relighting in GLSL, the twin of ``NumpyRelighter``.

The field is uploaded once (``rif.gl.textures``); a relight writes the light
uniforms and draws one full-screen triangle per (field chunk, light batch) into a
float32 framebuffer, then reads it back. ``relight()`` returns the same ``Relit``
as ``rif.core.relight.relight``; ``render()`` only draws (for benchmarks and viewers,
the result stays in ``output_texture``).

Off-plane point lights and directional lights need depth: the field's own ``Z`` (or a
``depth=`` array), uploaded as R32F (``DEPTH_MODE`` exact), or depth layers
(``rif.core.layers.LayeredDepth``: an R8UI/R16UI index map and an R32F table, ``DEPTH_MODE``
layers). Depth is uploaded the first time a light set needs it, never for a set of
on-plane lights, which runs the unchanged on-plane program (``DEPTH_MODE 0``);
``depth_bytes`` counts what was uploaded. On a directional field (``FIELD_DIRECTIONAL 1``,
``shaders/include/directional_field.glsl``) directional lights need no depth and point
lights need it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from rif.errors import InputError
from rif.core.directional import grid_query
from rif.core.field import Field
from rif.core.layers import LayeredDepth, pixel_geometry
from rif.core.lights import DirectionalLight, Light, LightError, intensity_for_channels
from rif.core.relight import POLICIES, Relit
from rif.gl.programs import get_program, set_uniform
from rif.gl.textures import (
    PRECISIONS, DepthTextures, upload_exact_depth, upload_field, upload_layered_depth,
)

if TYPE_CHECKING:
    import moderngl

VARIANTS = ("hardware", "exact")
DEPTH_MODES = {"none": 0, "layers": 1, "exact": 2}  # the shader's DEPTH_MODE
LIGHT_BATCH = 256  # lights per draw: 2 vec4 each, within GL 3.3's 1024 fragment uniform vectors
VERTEX, FRAGMENT = "fullscreen.vert", "relight.frag"


def needs_depth(light: Light, light_kind: str = "point") -> bool:
    """Whether a light is relit from depth: on a point field, one off the qr plane or
    directional; on a directional field, a point light (``rif.core.directional``)."""
    return grid_query(light, light_kind) is None


def light_uniforms(lights: Sequence[Light], channels: int, offplane: bool = False,
                   light_kind: str = "point") -> tuple[np.ndarray, np.ndarray]:
    """The ``u_light_position`` / ``u_light_intensity`` arrays of ``lights``.

    Returns float32 ``(n, 4)`` homogeneous positions (``w = 1`` point at ``(q, r, z)``,
    ``w = 0`` directional, ``xyz`` the unit direction towards the light; on a directional
    field ``light_kind="directional"``, ``(u, v, 0, 0)``: its grid coordinates, computed
    here in float64) and float32 ``(n, 3)`` RGB intensities (a scalar repeated).

    Raises
    ------
    LightError : with ``offplane`` False, a light that is not on the qr plane (there is
        no depth to relight it from); an RGB intensity on a one-channel field.
    """
    position = np.zeros((len(lights), 4), np.float32)
    intensity = np.zeros((len(lights), 3), np.float32)
    for n, light in enumerate(lights):
        if needs_depth(light, light_kind) and not offplane:
            raise LightError(
                f"{light!r} needs depth on a {light_kind} field (a program compiled with "
                "DEPTH_MODE != 0)"
            )
        if isinstance(light, DirectionalLight) and light_kind == "directional":
            position[n] = (*grid_query(light, light_kind), 0.0, 0.0)
        elif isinstance(light, DirectionalLight):
            position[n] = (*light.direction, 0.0)
        else:
            position[n] = (*light.position, 1.0)
        power = intensity_for_channels(light, channels)
        intensity[n] = np.resize(power, 3)
    return position, intensity


def _bucket(n: int) -> int:
    """The uniform array size compiled for ``n`` lights: the next power of two."""
    return 1 << (min(max(n, 1), LIGHT_BATCH) - 1).bit_length()


class GLRelighter:
    """Relight a field with GLSL on an OpenGL 3.3 context.

    Parameters
    ----------
    field : the field; its samples are uploaded once, here.
    ctx : a context from ``rif.gl.context``; None makes (and later releases) one.
    precision : texture storage, ``"half"`` or ``"float"``.
    variant : ``"hardware"`` (the texture unit's linear filter interpolates in q) or
        ``"exact"`` (``texelFetch`` and ``mix`` in the shader).
    max_texture_size, byte_budget : splitting limits, see ``rif.gl.textures``.
    depth : the depth off-plane and directional lights are relit from: a float array
        ``(H, W)`` (distance along each ray; exact), a ``rif.core.layers.LayeredDepth``
        (layers), or None for the field's own ``Z``. Uploaded on the first light set
        that needs it; an array is uploaded once per object (do not change it in place).
    """

    def __init__(
        self,
        field: Field,
        *,
        ctx: moderngl.Context | None = None,
        precision: str = "float",
        variant: str = "hardware",
        max_texture_size: int | None = None,
        byte_budget: int | None = None,
        depth: np.ndarray | LayeredDepth | None = None,
    ) -> None:
        if variant not in VARIANTS:
            raise InputError(f"GL variant must be one of {VARIANTS}, not {variant!r}")
        if precision not in PRECISIONS:
            raise InputError(f"GL precision must be one of {tuple(PRECISIONS)}, not {precision!r}")
        self._own_ctx = ctx is None
        if ctx is None:
            from rif.gl.context import create_context

            ctx = create_context()
        self.ctx = ctx
        self.field, self.precision, self.variant = field, precision, variant
        h, w, c = field.shape
        limit = min(int(ctx.info["GL_MAX_TEXTURE_SIZE"]), *ctx.info["GL_MAX_VIEWPORT_DIMS"])
        if w > limit or h > limit:
            raise InputError(
                f"the field's {w}x{h} pixels exceed this GL's largest framebuffer ({limit}); "
                "use --backend numpy"
            )
        self.channels = c
        self.chunks, self.storage_scale = upload_field(
            ctx, field, precision=precision, filtered=variant == "hardware",
            max_texture_size=max_texture_size, byte_budget=byte_budget,
        )
        self._mask = None
        if field.mask is not None:
            m = np.ascontiguousarray(field.mask, dtype=np.uint8) * np.uint8(255)  # unorm 1.0
            self._mask = ctx.texture((w, h), 1, m.tobytes(), dtype="f1")
            self._mask.filter = (ctx.NEAREST, ctx.NEAREST)
        self._components = 2 if c == 1 else 4
        self.output_texture = ctx.texture((w, h), self._components, dtype="f4")
        self.output_texture.filter = (ctx.NEAREST, ctx.NEAREST)
        self.fbo = ctx.framebuffer(color_attachments=[self.output_texture])
        self._vaos: dict = {}
        self._depth_source = depth
        self._depth: DepthTextures | None = None  # uploaded on first need
        self._depth_of: object = None  # the source it was uploaded from
        self.depth_bytes = 0  # bytes of depth ever uploaded (0 for on-plane light sets)

    # -- drawing ---------------------------------------------------------------------

    def _program(self, lights: int, policy: str, depth_mode: str = "none"
                 ) -> tuple[moderngl.Program, moderngl.VertexArray]:
        defines = {
            "DEPTH_MODE": DEPTH_MODES[depth_mode],
            "CHANNELS": self.channels,
            "MAX_LIGHTS": _bucket(lights),
            "POLICY_ZERO": int(policy == "zero"),
            "VARIANT_EXACT": int(self.variant == "exact"),
            "HAS_MASK": int(self._mask is not None),
            "FIELD_DIRECTIONAL": int(self.field.light_kind == "directional"),
        }
        prog = get_program(self.ctx, VERTEX, FRAGMENT, defines)
        if prog not in self._vaos:
            self._vaos[prog] = self.ctx.vertex_array(prog, [])
        # Programs are shared by every relighter on the context: set this field's
        # uniforms on every draw, not once.
        grid = self.field.grid
        set_uniform(prog, "u_grid_origin", (grid.q0, grid.r0))
        set_uniform(prog, "u_grid_spacing", (grid.dq, grid.dr))
        set_uniform(prog, "u_grid_size", (grid.nq, grid.nr))
        set_uniform(prog, "u_storage_scale", self.storage_scale)
        set_uniform(prog, "u_field", 0)
        set_uniform(prog, "u_mask", 1)
        if depth_mode != "none":
            self._set_depth_uniforms(prog)
        return prog, self._vaos[prog]

    def _set_depth_uniforms(self, prog) -> None:
        cam = self.field.camera
        rays = cam.R @ np.linalg.inv(cam.K)  # pixel (u, v, 1) -> world ray, as Camera.rays
        if "u_ray_matrix" in prog:
            prog["u_ray_matrix"].write(np.ascontiguousarray(rays.T, np.float32).tobytes())
        set_uniform(prog, "u_camera_centre", tuple(float(x) for x in cam.C))
        set_uniform(prog, "u_depth", 2)
        set_uniform(prog, "u_depth_layer", 2)
        set_uniform(prog, "u_layer_rep", 3)
        source = self._depth_of
        if isinstance(source, LayeredDepth):
            set_uniform(prog, "u_no_layer", source.no_layer)
            t = source.table
            kappa = (t.eps_tilde, 3.0 * t.b0, t.b1) if t.space == "radiometric" else (0.0,) * 3
            set_uniform(prog, "u_layer_kappa", kappa)

    def _ensure_depth(self, depth) -> DepthTextures:
        """The uploaded depth of ``depth`` (or the relighter's, or the field's own),
        uploading it when it is not the one on the GPU already.

        Raises
        ------
        LightError : there is no depth.
        InputError : a depth or layered depth that does not fit the field.
        """
        source = depth if depth is not None else (
            self._depth_source if self._depth_source is not None else self.field.depth)
        if source is None:
            raise LightError(
                "lights not on the qr plane: off-plane and directional lights need depth, and "
                "the field has none (give a depth map, --depth, or recover one with `rif depth`)")
        if self._depth is not None and source is self._depth_of:
            return self._depth
        if isinstance(source, LayeredDepth):
            textures = self._upload_layers(source)
        else:
            _, _, _, valid = pixel_geometry(self.field, source)
            textures = upload_exact_depth(self.ctx, np.asarray(source, np.float64), valid)
        if self._depth is not None:
            self._depth.release()
        self._depth, self._depth_of = textures, source
        self.depth_bytes += textures.nbytes
        return textures

    def _upload_layers(self, layered: LayeredDepth) -> DepthTextures:
        cam, own = layered.camera, self.field.camera
        if not (cam.width == own.width and cam.height == own.height and np.array_equal(cam.K, own.K)
                and np.array_equal(cam.R, own.R) and np.array_equal(cam.C, own.C)):
            raise InputError("the layered depth was made for another camera than the field's")
        index = layered.index
        if self.field.mask is not None:  # the NumPy reference's rule: no depth off the mask
            index = np.where(self.field.mask, index, layered.no_layer).astype(index.dtype)
        return upload_layered_depth(self.ctx, index, layered.table.representatives)

    def render(self, lights: Sequence[Light], policy: str = "clamp",
               depth: np.ndarray | LayeredDepth | None = None) -> None:
        """Draw the relit image into ``output_texture`` (no readback, no synchronisation).

        ``depth`` overrides the relighter's depth for off-plane and directional lights
        (see the class); a light set of on-plane lights uses (and uploads) none.

        Sets blending (off, or ``ONE, ONE`` add for the later draws of a tile), turns
        depth test and face culling off, and rebinds the framebuffer bound before.

        Raises
        ------
        LightError : an off-plane or directional light and no depth.
        ValueError : an unknown policy.
        """
        if policy not in POLICIES:
            raise ValueError(f"out-of-grid policy must be one of {POLICIES}, not {policy!r}")
        kind = self.field.light_kind
        offplane = any(needs_depth(x, kind) for x in lights)
        position, intensity = light_uniforms(lights, self.channels, offplane, kind)
        textures = self._ensure_depth(depth) if offplane else None
        prog, vao = self._program(len(lights), policy, textures.mode if textures else "none")
        size = prog["u_light_position"].array_length if "u_light_position" in prog else 1
        starts = range(0, max(len(lights), 1), size)
        ctx = self.ctx
        previous = ctx.fbo
        self.fbo.use()
        if self._mask is not None:
            self._mask.use(1)
        if textures is not None:
            textures.depth.use(2)
            if textures.table is not None:
                textures.table.use(3)
        ctx.disable(ctx.BLEND | ctx.DEPTH_TEST | ctx.CULL_FACE)
        ctx.blend_func = ctx.ONE, ctx.ONE
        ctx.blend_equation = ctx.FUNC_ADD
        drawn_tiles: set[tuple[int, int]] = set()
        for start in starts:
            self._write_lights(prog, position[start:start + size], intensity[start:start + size])
            for chunk in self.chunks:
                p = chunk.plan
                tile = (p.x0, p.y0)
                if tile in drawn_tiles:  # later draws of a tile add to the first
                    ctx.enable(ctx.BLEND)
                else:
                    ctx.disable(ctx.BLEND)
                    drawn_tiles.add(tile)
                self._bind_chunk(prog, chunk)
                self.fbo.viewport = (p.x0, p.y0, p.width, p.height)
                vao.render(ctx.TRIANGLES, vertices=3)
        ctx.disable(ctx.BLEND)
        h, w, _ = self.field.shape
        self.fbo.viewport = (0, 0, w, h)
        if previous is not None and previous is not self.fbo:
            previous.use()  # leave a window's framebuffer bound as it was

    def _write_lights(self, prog, position: np.ndarray, intensity: np.ndarray) -> None:
        set_uniform(prog, "u_light_count", len(position))
        if "u_light_position" not in prog:  # a program that reads no light
            return
        size = prog["u_light_position"].array_length
        pad = np.zeros((size, 4), np.float32)
        pad[: len(position)] = position
        prog["u_light_position"].write(pad.tobytes())
        pad = np.zeros((size, 3), np.float32)
        pad[: len(intensity)] = intensity
        prog["u_light_intensity"].write(pad.tobytes())

    def _bind_chunk(self, prog, chunk) -> None:
        p = chunk.plan
        chunk.texture.use(0)
        set_uniform(prog, "u_tile_origin", (p.x0, p.y0))
        set_uniform(prog, "u_tile_inv_size", (1.0 / p.width, 1.0 / p.height))
        set_uniform(prog, "u_chunk_first", (p.i0, p.j0))
        set_uniform(prog, "u_chunk_last", p.last_cell)
        set_uniform(prog, "u_chunk_nq", p.nq)
        set_uniform(prog, "u_chunk_inv_depth", 1.0 / p.depth)

    # -- results ---------------------------------------------------------------------

    def relight(
        self, lights: Sequence[Light], *, policy: str = "clamp", depth: np.ndarray | None = None
    ) -> Relit:
        """Relight under ``lights``; the same contract as ``NumpyRelighter``.

        ``depth``: for off-plane and directional lights, a float array ``(H, W)`` or a
        ``rif.core.layers.LayeredDepth`` (default: the relighter's, else the field's ``Z``);
        on-plane lights need none.

        Returns
        -------
        Relit with ``image`` float32 ``(H, W, C)`` read back from the float32
        framebuffer, and ``coverage`` bool ``(H, W)``.
        """
        self.render(lights, policy, depth)
        h, w, c = self.field.shape
        raw = self.fbo.read(viewport=(0, 0, w, h), components=self._components, dtype="f4")
        out = np.frombuffer(raw, np.float32).reshape(h, w, self._components)
        return Relit(out[..., :c].copy(), out[..., c] == 0.0)

    def release(self) -> None:
        """Free the textures and framebuffer (and the context, if this relighter made it)."""
        for chunk in self.chunks:
            chunk.texture.release()
        self.chunks = []
        for vao in self._vaos.values():
            vao.release()
        self._vaos = {}
        if self._mask is not None:
            self._mask.release()
        if self._depth is not None:
            self._depth.release()
            self._depth = self._depth_of = None
        if self.ctx.fbo is self.fbo:  # never leave a deleted framebuffer bound
            self.ctx.detect_framebuffer(0).use()
        self.fbo.release()
        self.output_texture.release()
        if self._own_ctx:
            self.ctx.release()

    def __enter__(self) -> GLRelighter:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

