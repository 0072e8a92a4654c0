"""NumPy reference relighting (docs/design.md §3): the judge the GL path is held to.

On-plane lights: per pixel, bilinear interpolation of the four samples around
``(q, r)`` times the light's intensity; any number of lights superpose. Off-plane
point lights and directional lights use depth: the line from the surface point
``A`` towards the light meets the plane at ``q*``, and the relit value is
``E(q*) * (|A q*| / |A L|)^2 * I`` (or ``E(q*) * |A q*|^2 * E_dir``). Outside the grid
a declared policy applies: ``clamp`` (to the edge sample) or ``zero`` (the light
contributes nothing and the coverage mask says so).

A directional field (``Field.light_kind == "directional"``, ``rif.core.directional``)
swaps the roles: directional lights need no depth (interpolation at their ``(u, v)``),
point lights read it from depth at the direction of ``L - A`` with gain ``1 / |AL|^2``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rif.core.directional import grid_query, point_query
from rif.core.field import Field, LightGrid
from rif.core.lights import (
    DirectionalLight, Light, LightError, intensity_for_channels, light_needs_depth, needs_depth_message,
)

POLICIES = ("clamp", "zero")
# Grid coordinates this close to an integer are that integer: q = q0 + i*dq rounds,
# and a light meant to sit on a sample (or the grid's edge) must reproduce it exactly.
SNAP = 1e-9


def _snap(f):
    nearest = np.rint(f)
    return np.where(np.abs(f - nearest) < SNAP, nearest, f)


@dataclass(frozen=True, eq=False)
class Relit:
    """A relit image: ``image`` ``(H, W, C)`` in the requested dtype; ``coverage`` bool
    ``(H, W)``, False where some light's query fell outside the grid (``zero`` policy)
    or where the field's mask says nothing is seen."""

    image: np.ndarray
    coverage: np.ndarray


def bilinear_weights(grid: LightGrid, q: float, r: float, policy: str = "clamp"):
    """The four samples around ``(q, r)`` and their weights.

    Returns ``(i0, j0, wq, wr, inside)``: samples ``[j0:j0+2, i0:i0+2]`` with weights
    ``(1-wq, wq)`` along q and ``(1-wr, wr)`` along r. ``inside`` is False when the
    point lies outside the grid; under ``clamp`` the weights then select the edge.
    Exactly on a sample the weights are exactly 0 and 1 (bit-exact reproduction).
    """
    if policy not in POLICIES:
        raise ValueError(f"out-of-grid policy must be one of {POLICIES}, not {policy!r}")
    fi, fj = (float(_snap(x)) for x in grid.index(q, r))
    inside = 0.0 <= fi <= grid.nq - 1 and 0.0 <= fj <= grid.nr - 1
    fi = min(max(fi, 0.0), grid.nq - 1.0)
    fj = min(max(fj, 0.0), grid.nr - 1.0)
    i0 = min(int(np.floor(fi)), grid.nq - 2)
    j0 = min(int(np.floor(fj)), grid.nr - 2)
    return i0, j0, fi - i0, fj - j0, inside


def sample_weights(field: Field, lights: Sequence[Light], policy: str = "clamp"):
    """Superposed interpolation weights of lights that need no depth (on-plane point
    lights; directional lights on a directional field), per sample and channel.

    Returns ``(weights, all_inside)``: float64 ``(nr, nq, C)`` so that the relit image
    is ``sum_{j,i} weights[j, i] * samples[j, i]``, and whether every light was inside.
    """
    nr, nq, c = field.grid.nr, field.grid.nq, field.shape[-1]
    weights = np.zeros((nr, nq, c))
    all_inside = True
    for light in lights:
        power = intensity_for_channels(light, c)
        where = grid_query(light, field.light_kind)
        if where is None:
            raise LightError(f"{light!r} needs depth on a {field.light_kind} field")
        i0, j0, wq, wr, inside = bilinear_weights(field.grid, *where, policy)
        all_inside &= inside
        if not inside and policy == "zero":
            continue
        weights[j0, i0] += (1 - wq) * (1 - wr) * power
        weights[j0, i0 + 1] += wq * (1 - wr) * power
        weights[j0 + 1, i0] += (1 - wq) * wr * power
        weights[j0 + 1, i0 + 1] += wq * wr * power
    return weights, all_inside


# Pixels per block of the weighted sum: the running sum and one product stay in the
# L2 cache, so each touched sample is streamed from memory once (measured 3.9x faster
# than whole-image temporaries at 512x512 RGB).
BLOCK_VALUES = 16384


def weighted_sum(samples: np.ndarray, weights: np.ndarray, out: np.ndarray) -> None:
    """``out += sum_{j,i} weights[j, i] * samples[j, i]`` over the touched samples only.

    ``samples`` ``(nr, nq, H, W, C)``, ``weights`` ``(nr, nq, C)``, ``out`` ``(H, W, C)``
    contiguous. Works on the flat ``H*W*C`` values: a channel-independent weight is a
    scalar, an RGB one a pattern tiled once per block length (both keep the inner loop
    a contiguous multiply, several times faster than broadcasting over C = 3).
    """
    touched = list(zip(*np.nonzero(np.any(weights != 0, axis=-1)), strict=True))
    if not touched:
        return
    c = out.shape[-1]
    flat_out = out.reshape(-1)
    step = max(1, BLOCK_VALUES // c) * c
    terms = []
    for j, i in touched:
        wt = weights[j, i].astype(out.dtype)
        pattern = wt[0] if np.all(wt == wt[0]) else np.tile(wt, step // c)
        terms.append((samples[j, i].reshape(-1), pattern))
    buffer = np.empty(step, out.dtype)
    for a in range(0, flat_out.size, step):
        b = min(a + step, flat_out.size)
        o, t = flat_out[a:b], buffer[: b - a]
        for row, wt in terms:
            np.multiply(row[a:b], wt if np.ndim(wt) == 0 else wt[: b - a], out=t, casting="unsafe")
            o += t


def depth_along_rays(field: Field, depth: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The depth off-plane relighting uses, float64 ``(H, W)`` (0 where unusable), and
    which pixels have one: finite, ``> 0`` and covered, bool ``(H, W)``. ``depth``
    defaults to the field's ``Z`` channel."""
    depth = field.depth if depth is None else depth
    if depth is None:
        raise LightError(needs_depth_message(field.light_kind))
    depth = np.asarray(depth, np.float64)
    if depth.shape != field.shape[:2]:
        raise LightError(f"depth map must have shape {field.shape[:2]}, not {depth.shape}")
    valid = np.isfinite(depth) & (depth > 0)
    if field.mask is not None:
        valid &= field.mask
    return np.where(valid, depth, 0.0), valid


def surface_points(field: Field, depth: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World points ``A = C + a * V_hat`` of every pixel, float64 ``(H, W, 3)``, and
    which pixels have one (:func:`depth_along_rays`)."""
    a, valid = depth_along_rays(field, depth)
    return field.camera.C + a[..., None] * field.camera.rays(), valid


def plane_query(points: np.ndarray, light: Light) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the line from each surface point towards ``light`` meets the qr plane.

    Returns ``(qr, factor, lit)``: the qr point ``q*`` float64 ``(H, W, 2)``, the
    attenuation correction ``(|A q*| / |A L|)^2`` (point light) or ``|A q*|^2``
    (directional) ``(H, W)``, and where the light is on the camera's side of the point
    (``L_z < A_z``; always for directional lights, whose ``w_z < 0``).
    """
    az = points[..., 2]
    # A grazing query may overflow to inf: it is far outside the grid, where the
    # policy (zero, or clamped_gain) decides, so the overflow is expected, not an error.
    with np.errstate(over="ignore", invalid="ignore"):
        if isinstance(light, DirectionalLight):
            w = np.asarray(light.direction)
            t = -az / w[2]  # = |A q*| since w is a unit vector
            return points[..., :2] + t[..., None] * w[:2], t * t, np.ones(az.shape, bool)
        lpos = np.asarray(light.position)
        gap = az - lpos[2]
        lit = gap > 0
        t = np.divide(az, gap, out=np.zeros_like(az), where=lit)  # |A q*| / |A L|
        qr = points[..., :2] + t[..., None] * (lpos[:2] - points[..., :2])
        return qr, t * t, lit


def clamped_gain(grid: LightGrid, points: np.ndarray, light: Light, qr: np.ndarray) -> np.ndarray:
    """The gain of a light whose query ``q*`` is clamped to the grid, float64 ``(H, W)``.

    The edge sample at ``q_c`` carries the falloff ``1/|A q_c|^2``, so the gain is
    ``|A q_c|^2 / |A L|^2`` (point) or ``|A q_c|^2`` (directional): equal to
    :func:`plane_query`'s inside the grid, and bounded where ``t`` itself would blow
    up (a light between the plane and the surface, a grazing directional light).
    """
    (qa, qb), (ra, rb) = grid.q_range, grid.r_range
    qc = np.stack([np.clip(np.nan_to_num(qr[..., 0]), qa, qb),
                   np.clip(np.nan_to_num(qr[..., 1]), ra, rb)], axis=-1)
    aq2 = np.sum((qc - points[..., :2]) ** 2, axis=-1) + points[..., 2] ** 2
    if isinstance(light, DirectionalLight):
        return aq2
    al2 = np.sum((np.asarray(light.position) - points) ** 2, axis=-1)
    return np.divide(aq2, al2, out=np.zeros_like(aq2), where=al2 > 0)


def cell_coordinates(grid: LightGrid, qr: np.ndarray):
    """Per-pixel cells of per-pixel qr points ``(H, W, 2)``.

    Returns ``(i0, j0, wq, wr, inside)``: int64 ``(H, W)`` first sample of each cell
    (clamped to the grid), float64 ``(H, W)`` weights along q and r, and bool
    ``(H, W)`` whether the point lies inside the grid.
    """
    fi, fj = (_snap(x) for x in grid.index(qr[..., 0], qr[..., 1]))
    inside = (fi >= 0) & (fi <= grid.nq - 1) & (fj >= 0) & (fj <= grid.nr - 1)
    fi = np.clip(np.nan_to_num(fi), 0.0, grid.nq - 1.0)
    fj = np.clip(np.nan_to_num(fj), 0.0, grid.nr - 1.0)
    i0 = np.minimum(fi.astype(np.int64), grid.nq - 2)
    j0 = np.minimum(fj.astype(np.int64), grid.nr - 2)
    return i0, j0, fi - i0, fj - j0, inside


def outside_grid(field: Field, lights: Sequence[Light], depth=None) -> np.ndarray:
    """Pixels where some light's query falls outside the light grid, bool ``(H, W)``.

    A light that needs no depth (an on-plane point light; a directional light on a
    directional field) is queried at one grid point (``grid_query``), so it is outside
    for every pixel or none; the others at each pixel's query (:func:`plane_query`, or
    ``point_query`` on a directional field, from ``depth`` or the field's). Only pixels
    the relight would light count: off the mask, without depth or with the light on the
    far side of the surface point (``L_z >= A_z``) a pixel is not counted. Under
    ``clamp`` these pixels read the edge samples; under ``zero`` they are uncovered.
    """
    g = field.grid
    seen = np.ones(field.shape[:2], bool) if field.mask is None else field.mask.copy()
    out = np.zeros(field.shape[:2], bool)
    points = valid = None
    query = point_query if field.light_kind == "directional" else plane_query
    for light in lights:
        where = grid_query(light, field.light_kind)
        if where is not None:
            if not cell_coordinates(g, np.array([[where]], np.float64))[4][0, 0]:
                out |= seen
            continue
        if points is None:
            points, valid = surface_points(field, depth)
        qr, _, lit = query(points, light)
        out |= seen & valid & lit & ~cell_coordinates(g, qr)[4]
    return out


def gather_bilinear(field: Field, qr: np.ndarray, policy: str, dtype: np.dtype, reader=None):
    """Per-pixel bilinear interpolation of the field at per-pixel qr points.

    Returns ``(values (H, W, C) of dtype, inside (H, W) bool)``; under ``clamp``
    the query is clamped to the grid, under ``zero`` outside pixels read 0.
    ``reader`` (for example a compressed form, ``rif.store``) answers
    ``reader.gather(i0, j0, wq, wr, dtype)`` instead of ``field.samples``.
    """
    i0, j0, fq, fr, inside = cell_coordinates(field.grid, qr)
    if reader is not None:
        values = reader.gather(i0, j0, fq, fr, dtype)
    else:
        wq, wr = fq.astype(dtype)[..., None], fr.astype(dtype)[..., None]
        yy, xx = np.indices(i0.shape)
        s = field.samples

        def at(dj, di):
            return s[j0 + dj, i0 + di, yy, xx].astype(dtype, copy=False)

        top = at(0, 0) * (1 - wq) + at(0, 1) * wq
        bottom = at(1, 0) * (1 - wq) + at(1, 1) * wq
        values = top * (1 - wr) + bottom * wr
    if policy == "zero":
        values[~inside] = 0
    return values, inside


def relight(
    field: Field,
    lights: Sequence[Light],
    *,
    policy: str = "clamp",
    dtype: type = np.float32,
    depth: np.ndarray | None = None,
) -> Relit:
    """Relight ``field`` under ``lights`` (docs/design.md §3).

    Parameters
    ----------
    field : the reflected irradiance field.
    lights : point lights (on the qr plane, ``z = 0``, need no depth; off it, ``z != 0``)
        and directional lights; intensities scalar or RGB. On a directional field the
        directional lights need no depth and every point light needs it.
    policy : ``"clamp"`` or ``"zero"`` for queries outside the grid.
    dtype : ``np.float32`` or ``np.float64``, the arithmetic precision (geometry is
        always float64).
    depth : float ``(H, W)`` depth along each viewing ray used for off-plane and
        directional lights (for example depth-layer representatives); default the
        field's own ``Z`` channel.

    Returns
    -------
    Relit with ``image`` ``(H, W, C)`` of ``dtype``; ``coverage`` is False where any
    light's query fell outside the grid (``zero``), where an off-plane light is not on
    the camera's side of the surface point, where depth is missing, or off the mask.
    """
    return _relight(field, lights, policy, dtype, lambda: surface_points(field, depth))


def _relight(field: Field, lights: Sequence[Light], policy: str, dtype, surface, reader=None) -> Relit:
    """:func:`relight` with the surface points supplied by ``surface()`` (called only
    when some light needs depth, so a relighter can compute them once) and the
    samples read through ``reader`` when given (``weighted_sum(weights, out)`` and
    ``gather(i0, j0, wq, wr, dtype)``, e.g. a compressed form) instead of
    ``field.samples``."""
    dtype = np.dtype(dtype)
    if dtype not in (np.float32, np.float64):
        raise ValueError(f"relight dtype must be float32 or float64, not {dtype}")
    if policy not in POLICIES:
        raise ValueError(f"out-of-grid policy must be one of {POLICIES}, not {policy!r}")
    on_plane = [x for x in lights if not light_needs_depth(x, field.light_kind)]
    off_plane = [x for x in lights if light_needs_depth(x, field.light_kind)]
    h, w, c = field.shape
    image = np.zeros((h, w, c), dtype)
    coverage = np.ones((h, w), bool) if field.mask is None else field.mask.copy()

    weights, all_inside = sample_weights(field, on_plane, policy)
    coverage &= all_inside or policy == "clamp"
    if reader is None:
        weighted_sum(field.samples, weights, image)
    else:
        reader.weighted_sum(weights, image)

    if off_plane:
        points, valid = surface()
        coverage &= valid
        directional = field.light_kind == "directional"
        for light in off_plane:
            qr, factor, lit = (point_query if directional else plane_query)(points, light)
            values, inside = gather_bilinear(field, qr, policy, dtype, reader)
            # Outside the grid the query's own gain means nothing (and may be inf), except
            # on a directional field, whose edge sample has unit irradiance too.
            outside_gain = (factor if directional else clamped_gain(field.grid, points, light, qr)
                            ) if policy == "clamp" else 0.0
            factor = np.where(inside, factor, outside_gain)
            usable = valid & lit
            scale = np.where(usable, factor, 0.0)[..., None] * intensity_for_channels(light, c)
            image += values * scale.astype(dtype)
            coverage &= lit & (inside | (policy == "clamp"))
    return Relit(image, coverage)


class NumpyRelighter:
    """The NumPy relighter behind the call signature the GL relighter shares.

    ``NumpyRelighter(field, dtype=...).relight(lights, policy=...) -> Relit``;
    ``rif.gl.relighter.GLRelighter`` takes the same ``relight`` arguments, so a test
    can swap one for the other. ``reader`` reads the samples from another form than
    ``field.samples`` (see :func:`_relight`; ``rif.store`` relights compressed fields so).
    """

    def __init__(self, field: Field, *, dtype: type = np.float32, reader=None) -> None:
        self.field = field
        self.dtype = np.dtype(dtype)
        self.reader = reader
        self._surface_depth = None  # the depth map the cached surface points came from
        self._surface = None

    def relight(
        self, lights: Sequence[Light], *, policy: str = "clamp", depth: np.ndarray | None = None
    ) -> Relit:
        return _relight(self.field, lights, policy, self.dtype, lambda: self._points(depth), self.reader)

    def _points(self, depth: np.ndarray | None):
        # Surface points depend only on the depth map: computed once per map, not per frame.
        if self._surface is None or self._surface_depth is not depth:
            self._surface = surface_points(self.field, depth)
            self._surface_depth = depth
        return self._surface
