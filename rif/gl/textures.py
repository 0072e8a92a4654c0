"""The field packed into 3D textures (docs/design.md §5).

Layout: a texture of size ``(W, H, Nq * Nr)`` holds every pixel of every sample;
texel ``(x, y, z)`` is pixel ``(u, v) = (x, y)`` of sample ``(i, j)`` with
``z = j * Nq + i`` (light index on the third axis, q fastest). This is exactly the
memory order of ``Field.samples`` ``(Nr, Nq, H, W, C)``, so a slice uploads without
reordering. Hardware LINEAR filtering on z interpolates in q between slices
``i0`` and ``i0 + 1`` of one light row; since ``i0 <= Nq - 2`` the coordinate
``z0 + w_q + 0.5`` never reaches the next row's first sample, so no clamping is
needed. r takes one ``mix`` of two such fetches. x and y are sampled at texel
centres (the framebuffer has the field's pixel grid), so their filter weights are
0 up to coordinate rounding. Texture row ``y = v`` is framebuffer row ``v``: the
image reads back top row first with no flip.

Measured alternative (llvmpipe, Mesa 22.3.6, 2 cores, 512x512 RGB, 16x16 lights):
a 2D texture ``(W * Nq, H * Nr)`` holding each pixel's samples as an ``Nq x Nr``
tile gives q and r in a single bilinear fetch, but took 6.6 ms per light (half)
and 10.0 ms (float) against 5.2 ms and 8.3 ms for this layout, because one
light's four samples are scattered over ``Nq * C`` texels per pixel instead of
streaming through four contiguous slices, and its width ``W * Nq`` exceeds
``GL_MAX_3D_TEXTURE_SIZE`` at once. The ``texelFetch`` variant on this layout
took 4.0 ms (half) and 6.0 ms (float).

Splitting: when an axis exceeds ``max_texture_size`` or one texture would exceed
``byte_budget``, the field becomes chunks. Pixel tiles split ``W`` and ``H`` with no
overlap; light chunks split the light rows (and, past ``max_size / 2`` samples per
row, q) into ranges overlapping by one sample, so every bilinear cell
``(i0..i0+1, j0..j0+1)`` lies in exactly one chunk, which draws it.

Half storage: the samples are scaled by ``2**k`` so that the largest magnitude
lands in ``[2**14, 2**15)`` (far from half's 65504, and small values stay normal
down to ``2**-29`` of the largest), rounded to float16, and the shader multiplies
by ``2**-k`` (``storage_scale``), which is exact.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rif.errors import InputError
from rif.core.field import Field

if TYPE_CHECKING:
    import moderngl

PRECISIONS = {"half": "f2", "float": "f4"}
DEFAULT_BYTE_BUDGET = 512 * 2**20  # per texture; some drivers refuse larger single allocations
HALF_TOP_EXPONENT = 15  # the largest stored magnitude lies in [2**14, 2**15)


@dataclass(frozen=True)
class ChunkPlan:
    """One texture's share of the field.

    Pixels ``[y0, y0 + height) x [x0, x0 + width)``; samples ``i in [i0, i0 + nq)``,
    ``j in [j0, j0 + nr)``; it draws the cells ``(i0 .. i0 + nq - 2, j0 .. j0 + nr - 2)``.
    """

    x0: int
    y0: int
    width: int
    height: int
    i0: int
    j0: int
    nq: int
    nr: int

    @property
    def depth(self) -> int:
        return self.nq * self.nr

    @property
    def last_cell(self) -> tuple[int, int]:
        return (self.i0 + self.nq - 2, self.j0 + self.nr - 2)

    def nbytes(self, texel_bytes: int) -> int:
        return self.width * self.height * self.depth * texel_bytes


def _spans(n: int, per: int) -> list[tuple[int, int]]:
    """Sample ranges ``(start, count)`` of at most ``per`` samples overlapping by one."""
    out, start = [], 0
    while True:
        count = min(per, n - start)
        out.append((start, count))
        if start + count == n:
            return out
        start += count - 1


def _tiles(n: int, per: int) -> list[tuple[int, int]]:
    return [(s, min(per, n - s)) for s in range(0, n, per)]


def plan_chunks(
    shape: tuple[int, int, int, int, int],
    texel_bytes: int,
    max_size: int,
    byte_budget: int,
) -> list[ChunkPlan]:
    """How to split a field of samples ``shape = (nr, nq, H, W, C)`` into textures.

    Parameters
    ----------
    texel_bytes : bytes of one texel (``C`` times 2 or 4).
    max_size : the largest texture axis (``GL_MAX_3D_TEXTURE_SIZE``).
    byte_budget : the largest texture in bytes.
    """
    nr, nq, h, w, _ = shape
    if max_size < 4:
        raise InputError(f"max_texture_size must be >= 4 (2x2 samples), not {max_size}")
    nq_c = min(nq, max_size // 2)
    nr_c = min(nr, max_size // nq_c)
    w_t, h_t = min(w, max_size), min(h, max_size)
    while w_t * h_t * nq_c * nr_c * texel_bytes > byte_budget:
        if w_t * h_t > 1:  # pixel tiles first: they duplicate nothing
            if w_t >= h_t:
                w_t = -(-w_t // 2)
            else:
                h_t = -(-h_t // 2)
        elif nr_c > 2:
            nr_c = max(2, nr_c // 2)
        elif nq_c > 2:
            nq_c = max(2, nq_c // 2)
        else:
            raise InputError(
                f"byte_budget {byte_budget} cannot hold one pixel of 2x2 samples "
                f"({4 * texel_bytes} bytes); raise it"
            )
    return [
        ChunkPlan(x, y, tw, th, i, j, cq, cr)
        for y, th in _tiles(h, h_t)
        for x, tw in _tiles(w, w_t)
        for j, cr in _spans(nr, nr_c)
        for i, cq in _spans(nq, nq_c)
    ]


def storage_exponent(samples: np.ndarray, precision: str) -> int:
    """The ``k`` of the ``2**k`` scale applied to the samples before storage.

    0 for float storage; for half, ``k`` puts the largest magnitude in
    ``[2**14, 2**15)``.

    Raises
    ------
    InputError : half storage of samples that are not all finite.
    """
    if precision == "float":
        return 0
    top = float(np.max(np.abs(samples))) if samples.size else 0.0
    if not math.isfinite(top):
        raise InputError("field samples hold inf or NaN: half storage cannot scale them; "
                         "use precision 'float'")
    if top == 0.0:
        return 0
    return HALF_TOP_EXPONENT - math.frexp(top)[1]


@dataclass
class FieldTexture:
    """One uploaded chunk: its plan and its 3D texture."""

    plan: ChunkPlan
    texture: moderngl.Texture3D


def _slices(field: Field, plan: ChunkPlan, dtype: str, scale: np.float32) -> Iterator[bytes]:
    """The chunk's z slices in texture order, each ``(height, width, C)`` as bytes."""
    for j in range(plan.j0, plan.j0 + plan.nr):
        for i in range(plan.i0, plan.i0 + plan.nq):
            tile = field.samples[j, i, plan.y0:plan.y0 + plan.height, plan.x0:plan.x0 + plan.width]
            if scale != 1:
                tile = tile * scale
            yield np.ascontiguousarray(tile, dtype=dtype).tobytes()


def upload_field(
    ctx: moderngl.Context,
    field: Field,
    *,
    precision: str = "float",
    filtered: bool = True,
    max_texture_size: int | None = None,
    byte_budget: int | None = None,
) -> tuple[list[FieldTexture], float]:
    """Upload ``field``'s samples as 3D textures.

    Parameters
    ----------
    precision : ``"half"`` (R16F/RGB16F) or ``"float"`` (R32F/RGB32F).
    filtered : LINEAR filtering (the hardware variant) or NEAREST (``texelFetch``).
    max_texture_size : the largest axis; default and upper limit
        ``GL_MAX_3D_TEXTURE_SIZE``.
    byte_budget : the largest texture in bytes (default ``DEFAULT_BYTE_BUDGET``).

    Returns
    -------
    ``(textures, storage_scale)``: the chunks, and the factor (a power of two) the
    shader multiplies stored values by to get exposures back.
    """
    import moderngl

    if precision not in PRECISIONS:
        raise InputError(f"precision must be one of {tuple(PRECISIONS)}, not {precision!r}")
    dtype = PRECISIONS[precision]
    hw_max = int(ctx.info["GL_MAX_3D_TEXTURE_SIZE"])
    size = hw_max if max_texture_size is None else min(int(max_texture_size), hw_max)
    budget = DEFAULT_BYTE_BUDGET if byte_budget is None else int(byte_budget)
    c = field.samples.shape[-1]
    texel_bytes = c * np.dtype(dtype).itemsize
    plans = plan_chunks(field.samples.shape, texel_bytes, size, budget)
    k = storage_exponent(field.samples, precision)
    scale = np.float32(2.0**k)
    out = []
    for plan in plans:
        tex = ctx.texture3d((plan.width, plan.height, plan.depth), c, dtype=dtype)
        for z, data in enumerate(_slices(field, plan, dtype, scale)):
            tex.write(data, viewport=(0, 0, z, plan.width, plan.height, 1))
        mode = moderngl.LINEAR if filtered else moderngl.NEAREST
        tex.filter = (mode, mode)
        tex.repeat_x = tex.repeat_y = tex.repeat_z = False
        out.append(FieldTexture(plan, tex))
    return out, float(2.0**-k)


@dataclass
class DepthTextures:
    """The depth a relight of off-plane or directional lights reads (uploaded only then).

    ``mode`` ``"exact"``: ``depth`` is an R32F ``(W, H)`` texture of the distance ``a``
    along each ray (0 where there is none). ``"layers"``: ``depth`` is an R8UI/R16UI
    ``(W, H)`` layer-index map, ``table`` an R32F ``(K, 1)`` row of representative
    radiometric depths. ``nbytes`` counts every byte uploaded.
    """

    mode: str
    depth: moderngl.Texture
    table: moderngl.Texture | None
    nbytes: int

    def release(self) -> None:
        self.depth.release()
        if self.table is not None:
            self.table.release()


def upload_exact_depth(ctx: moderngl.Context, depth: np.ndarray, valid: np.ndarray
                       ) -> DepthTextures:
    """Upload per-pixel depth ``(H, W)`` (float, distance along the ray) as R32F; pixels
    not ``valid`` (bool ``(H, W)``) hold 0, which the shader reads as "no surface point".
    Row ``v`` of the image is texture row ``y = v``, like the mask."""
    data = np.ascontiguousarray(np.where(valid, depth, 0.0), np.float32)
    h, w = data.shape
    tex = ctx.texture((w, h), 1, data.tobytes(), dtype="f4")
    tex.filter = (ctx.NEAREST, ctx.NEAREST)
    return DepthTextures("exact", tex, None, data.nbytes)


def upload_layered_depth(ctx: moderngl.Context, index: np.ndarray,
                         representatives: np.ndarray) -> DepthTextures:
    """Upload a layer-index map (uint8 or uint16 ``(H, W)``) as R8UI/R16UI and the layer
    table's representatives (float ``(K,)``) as an R32F ``(K, 1)`` row."""
    index = np.ascontiguousarray(index)
    dtype = {np.dtype(np.uint8): "u1", np.dtype(np.uint16): "u2"}.get(index.dtype)
    if dtype is None:
        raise InputError(f"a layer-index map must be uint8 or uint16, not {index.dtype}")
    reps = np.ascontiguousarray(representatives, np.float32)
    size = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
    if not 1 <= reps.size <= size:
        raise InputError(f"a layer table of {reps.size} layers does not fit one texture row "
                         f"(1 to {size}); use fewer layers or exact depth")
    h, w = index.shape
    tex = ctx.texture((w, h), 1, index.tobytes(), dtype=dtype)
    tex.filter = (ctx.NEAREST, ctx.NEAREST)
    table = ctx.texture((reps.size, 1), 1, reps.tobytes(), dtype="f4")
    table.filter = (ctx.NEAREST, ctx.NEAREST)
    return DepthTextures("layers", tex, table, index.nbytes + reps.nbytes)
