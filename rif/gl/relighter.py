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
from rif.core.field import Field
from rif.core.layers import LayeredDepth, pixel_geometry
from rif.core.lights import Light, LightError, needs_depth, needs_depth_message
from rif.core.relight import POLICIES, Relit
from rif.gl.passes import GLPass, light_bucket, light_uniforms
from rif.gl.programs import set_uniform, write_uniform
from rif.gl.textures import (
    PRECISIONS, DepthTextures, upload_exact_depth, upload_field, upload_layered_depth,
)

if TYPE_CHECKING:
    import moderngl

VARIANTS = ("hardware", "exact")
DEPTH_MODES = {"none": 0, "layers": 1, "exact": 2}  # the shader's DEPTH_MODE
VERTEX, FRAGMENT = "fullscreen.vert", "relight.frag"


class GLRelighter(GLPass):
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
        super().__init__(ctx)
        ctx = self.ctx
        self.chunks: list = []
        self._depth: DepthTextures | None = None  # uploaded on first need
        self._depth_of: object = None  # the source it was uploaded from
        self.field, self.precision, self.variant = field, precision, variant
        h, w, c = field.shape
        limit = min(int(ctx.info["GL_MAX_TEXTURE_SIZE"]), *ctx.info["GL_MAX_VIEWPORT_DIMS"])
        if w > limit or h > limit:
            self.release()
            raise InputError(
                f"the field's {w}x{h} pixels exceed this GL's largest framebuffer ({limit}); "
                "use --backend numpy"
            )
        self.channels = c
        self.chunks, self.storage_scale = upload_field(
            ctx, field, precision=precision, filtered=variant == "hardware",
            max_texture_size=max_texture_size, byte_budget=byte_budget,
        )
        for chunk in self.chunks:
            self.keep(chunk.texture)
        self._mask = self.mask_texture(field.mask)
        self._components = 2 if c == 1 else 4
        self.target((w, h), self._components)
        self._depth_source = depth
        self.depth_bytes = 0  # bytes of depth ever uploaded (0 for on-plane light sets)

    # -- drawing ---------------------------------------------------------------------

    def _program(self, lights: int, policy: str, depth_mode: str = "none"
                 ) -> tuple[moderngl.Program, moderngl.VertexArray]:
        defines = {
            "DEPTH_MODE": DEPTH_MODES[depth_mode],
            "CHANNELS": self.channels,
            "MAX_LIGHTS": light_bucket(lights),
            "POLICY_ZERO": int(policy == "zero"),
            "VARIANT_EXACT": int(self.variant == "exact"),
            "HAS_MASK": int(self._mask is not None),
            "FIELD_DIRECTIONAL": int(self.field.light_kind == "directional"),
        }
        prog, vao = self.program_for(VERTEX, FRAGMENT, defines)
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
        return prog, vao

    def _set_depth_uniforms(self, prog) -> None:
        cam = self.field.camera
        rays = cam.R @ np.linalg.inv(cam.K)  # pixel (u, v, 1) -> world ray, as Camera.rays
        write_uniform(prog, "u_ray_matrix", np.ascontiguousarray(rays.T, np.float32).tobytes())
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
            raise LightError(needs_depth_message(self.field.light_kind))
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

        GL state is scoped (``rif.gl.passes.GLPass.scope``): the framebuffer and the
        capabilities bound before are restored.

        Raises
        ------
        LightError : an off-plane or directional light and no depth.
        ValueError : an unknown policy.
        """
        if policy not in POLICIES:
            raise ValueError(f"out-of-grid policy must be one of {POLICIES}, not {policy!r}")
        kind = self.field.light_kind
        offplane = needs_depth(lights, kind)
        position, intensity = light_uniforms(lights, self.channels, kind)
        textures = self._ensure_depth(depth) if offplane else None
        prog, vao = self._program(len(lights), policy, textures.mode if textures else "none")
        bound = [(self._mask, 1)]
        if textures is not None:
            bound += [(textures.depth, 2), (textures.table, 3)]
        tiles = [((c.plan.x0, c.plan.y0, c.plan.width, c.plan.height),
                  lambda c=c: self._bind_chunk(prog, c)) for c in self.chunks]
        with self.scope(bound):
            self.draw_lights(prog, vao, position, intensity, tiles)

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
        out = self.read((0, 0, w, h), self._components)
        return Relit(out[..., :c].copy(), out[..., c] == 0.0)

    def release(self) -> None:
        """Free the textures and framebuffer (and the context, if this relighter made it)."""
        if self._depth is not None:
            self._depth.release()
            self._depth = self._depth_of = None
        self.chunks = []
        super().release()
