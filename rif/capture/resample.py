"""Scattered lights onto a regular grid: a thin-plate RBF or Delaunay-linear.

Both work on every pixel at once: an image stack ``(N, P)`` (``P`` = pixels x channels)
is interpolated in the 2D light coordinates. Delaunay-linear is computed as barycentric
weights of the triangle around each grid node (what ``scipy.interpolate.LinearNDInterpolator``
does), so every output sample is a convex mix of three captured images: noise never
grows and memory is one output sample at a time. Grid nodes outside the lights' convex
hull take the nearest light's image. The RBF is scipy's ``RBFInterpolator`` (thin-plate
spline, exact at the lights, negative results clamped to 0); its coefficients take
``8 (N + 3) P`` bytes. Measured by leave-one-out error on simulated random captures
(README "Bring your own capture") the RBF errs less on every preset tried, so ``auto``
takes it when its coefficients fit ``RBF_BUDGET`` and Delaunay-linear otherwise.

Leave-one-out error: each light inside the hull is predicted from the others and
compared with its own image; per pixel, the largest and the RMS error over lights, in
greylevels. Lights on the hull are skipped (their prediction would be extrapolation).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, QhullError, cKDTree

from rif.core.field import LightGrid
from rif.errors import InputError

INTERPOLATORS = ("auto", "linear", "rbf")
RBF_BUDGET = 512 * 2**20  # bytes of RBF coefficients ``auto`` allows
RBF_CHUNK = 64 * 2**20  # bytes of float64 RBF output evaluated at once


class ResampleError(InputError):
    """Scattered lights that cannot be resampled."""


def triangulate(coords: np.ndarray) -> Delaunay:
    """The Delaunay triangulation of the light coordinates ``(N, 2)``."""
    try:
        return Delaunay(coords)
    except QhullError:
        raise ResampleError(f"the {len(coords)} lights are collinear or too few to triangulate; "
                            "a grid needs lights spread in two directions") from None


def linear_weights(tri: Delaunay, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Barycentric ``(index (M, 3), weight (M, 3), inside (M,))`` of ``points`` ``(M, 2)``;
    outside the hull the nearest light takes weight 1."""
    simplex = tri.find_simplex(points)
    inside = simplex >= 0
    index = np.zeros((len(points), 3), np.int64)
    weight = np.zeros((len(points), 3))
    s = simplex[inside]
    t = tri.transform[s]
    b = np.einsum("mij,mj->mi", t[:, :2], points[inside] - t[:, 2])
    index[inside] = tri.simplices[s]
    weight[inside] = np.column_stack([b, 1 - b.sum(axis=1)])
    if (~inside).any():
        _, nearest = cKDTree(tri.points).query(points[~inside])
        index[~inside, 0] = nearest
        weight[~inside, 0] = 1.0
    return index, weight, inside


def density_spacing(coords: np.ndarray) -> float:
    """The spacing of a regular grid with as many nodes as lights over their convex hull:
    ``sqrt(hull area / N)``."""
    try:
        area = ConvexHull(coords).volume  # 2D "volume" is the area
    except QhullError:
        raise ResampleError("the lights are collinear: no area to put a grid on") from None
    return math.sqrt(area / len(coords))


def grid_over(coords: np.ndarray, spacing: float) -> LightGrid:
    """The grid of spacing at most ``spacing`` spanning the lights' bounding box."""
    lo, hi = coords.min(axis=0), coords.max(axis=0)
    return LightGrid.covering((float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1])), spacing)


def resample_linear(coords: np.ndarray, stack: np.ndarray, grid: LightGrid) -> Iterator[tuple[int, np.ndarray]]:
    """Delaunay-linear samples of ``stack`` ``(N, ...)`` float32 at the grid nodes, yielded as
    ``(flat node index j * nq + i, float32 sample)``; see :func:`linear_weights`."""
    tri = triangulate(coords)
    nodes = grid.positions().reshape(-1, 3)[:, :2]
    index, weight, _ = linear_weights(tri, nodes)
    for g in range(len(nodes)):
        out = stack[index[g, 0]] * np.float32(weight[g, 0])
        for k in (1, 2):
            if weight[g, k]:
                out += stack[index[g, k]] * np.float32(weight[g, k])
        yield g, out


def choose_interpolator(method: str, stack: np.ndarray) -> str:
    """``auto`` -> ``rbf`` if its coefficients fit :data:`RBF_BUDGET`, else ``linear``."""
    if method not in INTERPOLATORS:
        raise ResampleError(f"interpolator must be one of {INTERPOLATORS}, not {method!r}")
    if method != "auto":
        return method
    return "rbf" if 8 * (len(stack) + 3) * stack[0].size <= RBF_BUDGET else "linear"


def _rbf(coords: np.ndarray, values: np.ndarray):
    from scipy.interpolate import RBFInterpolator

    scale = float(np.ptp(coords, axis=0).max())
    rbf = RBFInterpolator(coords / scale, values.reshape(len(values), -1), kernel="thin_plate_spline")
    return lambda points: rbf(np.asarray(points) / scale)


def resample_rbf(coords: np.ndarray, stack: np.ndarray, grid: LightGrid) -> Iterator[tuple[int, np.ndarray]]:
    """Thin-plate-spline RBF samples at the grid nodes (clamped at 0), yielded as ``(flat
    node index, float32 sample)``, evaluated a bounded chunk of nodes at a time."""
    nodes = grid.positions().reshape(-1, 3)[:, :2]
    rbf = _rbf(coords, stack)
    step = max(1, RBF_CHUNK // (8 * stack[0].size))
    for start in range(0, len(nodes), step):
        out = rbf(nodes[start:start + step])
        for k, row in enumerate(out):
            yield start + k, np.maximum(row, 0).astype(np.float32).reshape(stack.shape[1:])


def rbf_loo_rows(coords: np.ndarray) -> np.ndarray:
    """Rippa's leave-one-out rows of the thin-plate spline: row ``n`` (``(N,)``) dotted with
    the data gives ``y_n - s_n(x_n)``, the residual at light ``n`` of the spline fitted to
    the others. With ``M`` the augmented system ``[[Phi, P], [P^T, 0]]`` (``Phi_ij =
    r^2 log r``, ``P = [1, x, y]``), the residual is ``(M^-1 y)_n / (M^-1)_nn`` (Rippa 1999),
    one factorisation instead of N fits. Float64 ``(N, N)``."""
    x = coords / float(np.ptp(coords, axis=0).max())
    n = len(x)
    r = np.linalg.norm(x[:, None] - x[None], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(r > 0, r**2 * np.log(r), 0.0)
    m = np.zeros((n + 3, n + 3))
    m[:n, :n] = phi
    m[:n, n] = m[n, :n] = 1.0
    m[:n, n + 1:] = x
    m[n + 1:, :n] = x.T
    inv = np.linalg.inv(m)[:n, :n]
    return inv / np.diag(inv)[:, None]


def hull_vertices(coords: np.ndarray) -> np.ndarray:
    """Indices of the lights on the convex hull."""
    return np.unique(triangulate(coords).convex_hull)


def leave_one_out(coords: np.ndarray, stack: np.ndarray, i_max: float, method: str = "linear",
                  usable: np.ndarray | None = None, progress: bool = False) -> dict:
    """Per-pixel leave-one-out error of ``method`` in greylevels over the interior lights.

    ``stack`` float32 ``(N, H, W, C)``; ``usable`` bool ``(H, W)`` the pixels to judge (all
    if None). Returns ``max_map`` and ``rms_map`` float64 ``(H, W)`` (0 where not usable),
    ``lights`` (how many were left out) and ``skipped_hull``. ``progress``: a bar on a
    terminal's stderr.
    """
    if method not in ("linear", "rbf"):
        raise ResampleError(f"leave-one-out needs 'linear' or 'rbf', not {method!r}")
    hull = set(hull_vertices(coords).tolist())
    interior = [n for n in range(len(coords)) if n not in hull]
    h, w = stack.shape[1:3]
    worst = np.zeros((h, w))
    sq = np.zeros((h, w))
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        interior = tqdm(interior, unit="light", desc="leave-one-out", leave=False)
    rows = rbf_loo_rows(coords) if method == "rbf" else None
    flat = stack.reshape(len(stack), -1)
    for n in interior:
        if method == "linear":
            keep = np.array([k for k in range(len(coords)) if k != n])
            idx, wt, _ = linear_weights(triangulate(coords[keep]), coords[n:n + 1])
            pred = sum(stack[keep[idx[0, k]]].astype(np.float64) * wt[0, k] for k in range(3))
        else:  # the spline of the others at x_n, clamped at 0 as the resampling is
            pred = np.maximum(flat[n] - rows[n] @ flat, 0).reshape(stack.shape[1:])
        err = (np.abs(pred - stack[n]) * (255.0 / i_max)).max(axis=-1)
        worst = np.maximum(worst, err)
        sq += err**2
    rms = np.sqrt(sq / max(len(interior), 1))
    if usable is not None:
        worst, rms = np.where(usable, worst, 0.0), np.where(usable, rms, 0.0)
    return {"max_map": worst, "rms_map": rms, "lights": len(interior), "skipped_hull": len(hull)}
