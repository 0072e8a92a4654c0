"""Depth recovery by a discrete search along each viewing ray (paper Sec. 5.1).

A field without depth can still be relit by off-plane lights once every pixel has a
depth ``a`` along its ray. The paper notes (Sec. 5.1) that the depth "may be searched
along the viewing direction in a discrete manner", over depth layers. Here, per pixel,
every candidate depth ``a`` puts the surface point at ``A = C + a * V_hat``; the
pixel's samples ``E_m`` (light at ``P_m`` on the qr plane, unit intensity) are then
explained by the near-light Lambertian model

    E_m = max(0, b . X_m),   X_m = (P_m - A) / |P_m - A|^3,   b = rho * N,

which is *linear* in the 3-vector ``b`` wherever the pixel is lit. The candidate
whose best ``b`` leaves the smallest residual wins. The search is scored in exposure
units (the residual of the model's predicted samples), so every candidate of a pixel
is judged on the same data with the same weights.

Shadowed samples (``N . L <= 0`` gives ``E = 0``) are not linear in ``b``: a plain
least-squares fit over all samples would pull ``b`` towards predicting the zeros.
They are handled as a one-sided constraint: samples with ``E > tau`` ("lit", ``tau``
a noise threshold in greylevels) are fitted, samples with ``E <= tau`` ("dark") only
penalise a fit that predicts *more* than they hold, ``max(0, b . X_m - E_m)^2``. The
objective is convex and piecewise quadratic; it is minimised by a few active-set
steps (fit, add the dark samples the fit over-predicts, refit), each a stack of 3x3
normal equations. The score is then the residual of the clamped model,
``sum_m (E_m - max(0, b . X_m))^2``, over all samples.

Candidates that cannot be the surface score ``inf``: behind the camera, on or behind
the qr plane, or fitted with a normal facing away from the camera (``b . V_hat >= 0``:
such a surface would not be seen). Colour fields are scored on the channel mean (a
Lambertian surface stays Lambertian in it).

Glossy highlights are not Lambertian; with ``trim > 0`` the ``floor(trim * n_lit)``
largest squared residuals of each pixel are left out of its score (the same count
for every candidate of a pixel) and the fit is redone without them, ``TRIM_ROUNDS``
times: a least-trimmed-squares fit. A surface with no diffuse part at all (the
paper's Note 1 Lafortune material) is not explained by any candidate: the search
then reports low confidence rather than a right depth.

The search, per pixel (vectorised over chunks of pixels; no per-pixel Python): (1)
every layer's representative depth; (2) ``subdivide`` evenly spaced sub-depths of the
best layer and of its two neighbours; (3) a bracketing bisection (``POLISH_STEPS``
halvings) around the best sub-depth. The layer holding the final depth is the
pixel's layer; the depth itself is kept (``DepthResult.depth``), so a relighter can
quantise it to the layer's representative or use it as it is.

Confidence: ``1 - sqrt(S_best / S_other)``, where ``S_other`` is the lowest score of
the representatives of layers at least two away from the chosen one (at least one
whole layer between them; one away if the table has fewer than three). It is the
relative RMS margin by which the chosen depth beats any clearly different depth: 0
when another depth explains the samples equally well, 1 when the chosen one explains
them exactly and no distant one does. Pixels with fewer than ``min_lit`` lit samples
are undetermined: confidence 0, depth the median ``z`` of the determined pixels (they
are dark under almost every light, so their depth hardly matters to a relight).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rif.limits import check_count
from rif.core.field import Field
from rif.core.layers import LayerTable, eq7_table, even_table, representative_depth
from rif.core.metrics import DEFAULT_TOLERANCE
from rif.errors import InputError

# A directional field's sample is E = rho(w, V) N·w: the pixel fixes V, the surface its
# normal, and nothing depends on where along the ray the surface lies (the scene scaled
# about the camera gives the same field), so every candidate depth scores the same.
DIRECTIONAL_UNIDENTIFIABLE = (
    "depth cannot be recovered from a directional field: its samples E = rho N·w depend on "
    "each pixel's normal, not on where along its ray the surface lies (the scene scaled about "
    "the camera gives the same field); give the depth of a point-light field or a depth map")
# A sample is lit when it exceeds this many greylevels: well above float rounding,
# below the faintest shading worth fitting; raise it to ~3 sigma for noisy captures.
SHADOW_GREYLEVELS = 1.0
# Three unknowns in b; a fourth lit sample is the least that leaves a residual.
MIN_LIT = 4
# Active-set steps for the dark samples; the active set settles in 1-2 on test scenes.
FIT_STEPS = 3
# Relative ridge added to the 3x3 normal equations so rank-deficient stacks solve;
# far below float64 rounding of any well-posed system.
RIDGE = 1e-12
# Samples x pixels per chunk: the (3, pixels, M) float64 design stays ~25 MB.
CHUNK_ELEMENTS = 1 << 20
# float64 arrays of a chunk's shape alive at once in the search (E, lit, the light
# vectors' three components and the fit's temporaries), and of its candidates' shape
# (values, scores, depths, brackets): the memory estimate the size budget checks.
CHUNK_ARRAYS, CANDIDATE_ARRAYS = 12, 8
# Trim-and-refit rounds (the C-steps of least trimmed squares); on Blinn and Lafortune
# lobes over a Lambertian base, 3 rounds lift exact-layer hits from 78% (1 round) to 93%.
TRIM_ROUNDS = 3
# Bracket halvings around the best sub-depth: final resolution ~ layer / (subdivide * 2**6).
POLISH_STEPS = 6
# A polished depth this close (relative) to a layer boundary is moved to its better side:
# above the float32 rounding of stored depth (~1e-7), far below the search's resolution.
BOUNDARY_RTOL = 1e-6
# Sub-depths searched per finite layer by default (the representative when 1).
DEFAULT_SUBDIVIDE = 3


class DepthError(InputError):
    """Depth recovery inputs that cannot work; the message says what to change."""


@dataclass(frozen=True, eq=False)
class DepthResult:
    """Recovered depth.

    Attributes
    ----------
    depth : float32 ``(H, W)``, distance along each pixel's ray; ``inf`` where the
        field's mask says nothing is seen.
    layer : int16 ``(H, W)``, the chosen layer; -1 where uncovered.
    confidence : float32 ``(H, W)`` in [0, 1] (module docstring); 0 where uncovered
        or undetermined.
    candidates : the layer table searched (``rif.core.layers.LayerTable``).
    determined : bool ``(H, W)``, covered pixels with enough lit samples to fit.
    score : float64 ``(H, W)``, the chosen candidate's residual (exposure^2).
    """

    depth: np.ndarray
    layer: np.ndarray
    confidence: np.ndarray
    candidates: LayerTable
    determined: np.ndarray
    score: np.ndarray

    def representative_depth(self, camera) -> np.ndarray:
        """Each pixel's depth quantised to its layer's representative, along its ray:
        float32 ``(H, W)``, ``inf`` where uncovered (and for an unbounded layer whose
        representative lies behind the ray's start)."""
        return representative_depth(self.candidates, self.layer, camera).astype(np.float32)

    def summary(self, covered: np.ndarray | None = None) -> dict:
        """Figures for reports and file metadata (JSON-ready)."""
        covered = self.layer >= 0 if covered is None else covered
        conf = self.confidence[covered]
        q = np.quantile(conf, [0.1, 0.5]) if conf.size else [0.0, 0.0]
        return {"layers": self.candidates.count, "space": self.candidates.space,
                "covered": int(np.count_nonzero(covered)),
                "undetermined": int(np.count_nonzero(covered & ~self.determined)),
                "confidence_mean": float(conf.mean()) if conf.size else 0.0,
                "confidence_p10": float(q[0]), "confidence_median": float(q[1])}


def uniform_layers(z_min: float, z_max: float, count: int) -> LayerTable:
    """``count`` plane-parallel layers of equal thickness in ``z`` over ``[z_min, z_max]``."""
    if not (math.isfinite(z_min) and math.isfinite(z_max) and 0 < z_min < z_max):
        raise DepthError(f"depth range must satisfy 0 < z_min < z_max, not {z_min}, {z_max}")
    if int(count) != count or count < 1:
        raise DepthError(f"layer count must be an integer >= 1, not {count}")
    return even_table(z_min, z_max, count, "z",
                      source=f"uniform in z, {count} layers over [{z_min:g}, {z_max:g}]")


def radiometric_layers(z_min: float, z_max: float, cos_range: tuple[float, float],
                       eps: float, b0: float, b1: float) -> LayerTable:
    """The paper's depth layers (Eq. 6/7) in radiometric depth, for every ray with
    ``|cos phi|`` in ``cos_range``, from ``z_min`` up to the layer holding ``z_max``.

    ``a_hat = kappa(cos phi) z`` (``rif.theory.offplane.kappa``); ``kappa`` grows with
    ``cos phi``, so the table starts at ``kappa(cos_min) z_min`` (every ray's search begins
    at or before ``z_min``) and stops after the layer holding ``kappa(cos_max) z_max``
    (``inf``: every layer).
    """
    from rif.theory.offplane import eps_tilde, kappa

    c_min, c_max = cos_range
    if not (0 < c_min <= c_max <= 1):
        raise DepthError(f"viewing-ray cos phi must lie in (0, 1], not {cos_range}")
    if not (math.isfinite(z_min) and 0 < z_min < z_max):
        raise DepthError(f"depth range must satisfy 0 < z_min < z_max, not {z_min}, {z_max}")
    k_min, k_max = (float(kappa(c, eps_tilde(eps), b0, b1)) for c in (c_min, c_max))
    return eq7_table(k_min * z_min, k_max * z_max, eps, b0, b1,
                     source=f"Eq. (6)/(7), eps {eps:.4g}, B0 {b0:.4g}, B1 {b1:.4g}, "
                            f"z from {z_min:g}" + (f" to {z_max:g}" if math.isfinite(z_max)
                                                   else ""))


def candidate_depths(field: Field, layers: int | str = "auto",
                     zrange: tuple[float, float] | None = None, *, brdf=None,
                     tolerance: float = DEFAULT_TOLERANCE) -> LayerTable:
    """The depth layers to search for ``field``.

    Parameters
    ----------
    layers : ``"auto"``: the paper's layers (Eq. 6/7, :func:`radiometric_layers`) for
        ``brdf`` at ``tolerance`` greylevels of the field's ``I_max``; an int: that many
        equal layers in ``z`` over ``zrange``.
    zrange : ``(z_min, z_max)`` distances to the qr plane the surface lies within
        (``z_max`` may be ``inf`` for ``auto``); defaults to the field's ``meta["z_range"]``.
    brdf : a BRDF or a spec (``rif.theory.brdf.parse_brdf``) giving B0 and B1 (App. D). Unknown
        (None): Lambertian at the largest energy-conserving albedo, ``rho = 1/pi``, so
        ``B0 = 1/pi``, ``B1 = 2/pi``.
    """
    from rif.theory.brdf import Lambert, parse_brdf
    from rif.theory.sampling import b0_b1_analytic, eps_from_tolerance

    if zrange is None:
        zrange = field.meta.get("z_range")
        if zrange is None:
            raise DepthError("the field records no depth range (meta 'z_range'); give one: "
                             "--zrange ZMIN,ZMAX (distances to the qr plane)")
    z_min, z_max = (float(v) for v in zrange)
    if layers != "auto":
        return uniform_layers(z_min, z_max, layers)
    model = Lambert(1.0 / math.pi) if brdf is None else (
        parse_brdf(brdf) if isinstance(brdf, str) else brdf)
    b0, b1 = b0_b1_analytic(model)
    cos_phi = field.camera.rays()[..., 2]
    seen = (cos_phi > 0) if field.mask is None else (cos_phi > 0) & field.mask
    if not np.any(seen):
        raise DepthError("no covered pixel looks towards +z (the scene side of the qr plane)")
    c = cos_phi[seen]
    return radiometric_layers(z_min, z_max, (float(c.min()), float(c.max())),
                              eps_from_tolerance(tolerance, field.i_max), b0, b1)


def refine_points(layers: LayerTable, best: np.ndarray, subdivide: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Sub-depths of each pixel's best layer and its two neighbours, in the table's space.

    ``best`` int ``(P,)``. Each finite layer gives ``subdivide`` evenly spaced depths
    (cell centres), an unbounded last layer its representative; neighbours beyond the
    table are NaN (never chosen). Returns float64 ``(P, 3*subdivide)`` and their layer
    indices int64 ``(P, 3*subdivide)``.
    """
    f = (np.arange(subdivide) + 0.5) / subdivide
    k = np.asarray(best)[:, None] + np.array([-1, 0, 1])
    valid = (k >= 0) & (k < layers.count)
    k = np.clip(k, 0, layers.count - 1)
    lo, hi = layers.boundaries[k], layers.boundaries[k + 1]
    with np.errstate(invalid="ignore"):
        pts = lo[..., None] + f * (hi - lo)[..., None]
    pts = np.where(np.isfinite(hi)[..., None], pts, layers.representatives[k][..., None])
    pts = np.where(valid[..., None], pts, np.nan)
    return pts.reshape(k.shape[0], -1), np.repeat(k, subdivide, axis=1)


def _solve(X: np.ndarray, E: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted least squares ``min sum_m w (E - X . b)^2`` per pixel.

    ``X`` float64 ``(3, P, M)`` (the design by component), ``E`` and ``w`` ``(P, M)``.
    The 3x3 normal equations of every pixel are solved at once by the adjugate
    (Cramer's rule) on whole stacks, ~2.5x faster than ``np.linalg.solve`` on
    ``(P, 3, 3)``; the small relative ridge keeps them positive definite (a condition
    number up to ~1e12, so ``b`` keeps >= 4 digits even on the worst-posed pixels). ``b`` is
    float64 ``(3, P)``.
    """
    wx = X * w
    g = np.matmul(wx.transpose(1, 0, 2), X.transpose(1, 2, 0))  # (P, 3, 3), batched BLAS
    h = np.einsum("ipm,pm->ip", wx, E)
    ridge = RIDGE * (g[:, 0, 0] + g[:, 1, 1] + g[:, 2, 2]) + 1e-100  # det >= 1e-300
    g00, g11, g22 = g[:, 0, 0] + ridge, g[:, 1, 1] + ridge, g[:, 2, 2] + ridge
    g01, g02, g12 = g[:, 0, 1], g[:, 0, 2], g[:, 1, 2]
    c00, c01, c02 = g11 * g22 - g12 * g12, g02 * g12 - g01 * g22, g01 * g12 - g02 * g11
    c11, c12, c22 = g00 * g22 - g02 * g02, g01 * g02 - g00 * g12, g00 * g11 - g01 * g01
    inv_det = 1.0 / (g00 * c00 + g01 * c01 + g02 * c02)
    return np.stack([(c00 * h[0] + c01 * h[1] + c02 * h[2]) * inv_det,
                     (c01 * h[0] + c11 * h[1] + c12 * h[2]) * inv_det,
                     (c02 * h[0] + c12 * h[1] + c22 * h[2]) * inv_det])


def _predict(X: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``X . b`` per pixel and sample, ``(P, M)``."""
    return np.einsum("ipm,ip->pm", X, b)


def fit_scores(E: np.ndarray, lit: np.ndarray, X: np.ndarray, trim_k: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Fit ``b = rho N`` for one candidate per pixel and score it.

    Parameters
    ----------
    E : float64 ``(P, M)``, the pixels' samples.
    lit : bool ``(P, M)``, samples above the shadow threshold; the others are dark
        (one-sided: only a prediction above them costs).
    X : float64 ``(3, P, M)``, the design ``(P_m - A) / |P_m - A|^3`` by component.
    trim_k : int ``(P,)``, the largest squared residuals left out of each score, or None.

    Returns
    -------
    score : float64 ``(P,)``, residual of the clamped model ``sum (E - max(0, X.b))^2``.
    b : float64 ``(P, 3)``, the fitted albedo times normal.
    """
    w = lit
    for _ in range(FIT_STEPS):
        b = _solve(X, E, w)
        active = lit | (_predict(X, b) > E)
        if np.array_equal(active, w):
            break
        w = active
    else:
        b = _solve(X, E, w)
    r2 = (E - np.maximum(_predict(X, b), 0.0)) ** 2
    if trim_k is None or not np.any(trim_k):
        return r2.sum(axis=1), b.T
    keep_n = (E.shape[1] - trim_k)[:, None]
    for _ in range(TRIM_ROUNDS):
        thr = np.take_along_axis(np.sort(r2, axis=1), np.maximum(keep_n - 1, 0), axis=1)
        b = _solve(X, E, w & (r2 <= thr))
        r2 = (E - np.maximum(_predict(X, b), 0.0)) ** 2
    s = np.sort(r2, axis=1)
    return np.where(np.arange(E.shape[1])[None, :] < keep_n, s, 0.0).sum(axis=1), b.T


def _scores(E: np.ndarray, lit: np.ndarray, trim_k: np.ndarray | None, rays: np.ndarray,
            centre: np.ndarray, lights: np.ndarray, layers: LayerTable, values: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """Scores of per-pixel candidate depths for a chunk of pixels.

    ``E``, ``lit`` ``(P, M)``; ``rays`` ``(P, 3)``; ``lights`` ``(M, 3)``; ``values``
    ``(P, Kc)`` candidate depths in the table's space (NaN: none). Returns scores
    ``(P, Kc)``, ``inf`` where a candidate is impossible (behind the camera, on or behind
    the qr plane, or fitted with a normal facing away from the camera), and the depths
    along the ray ``(P, Kc)``.
    """
    cos_phi = rays[:, 2]
    scale = layers.scale(cos_phi)
    scores = np.full(values.shape, np.inf)
    depths = np.full(values.shape, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        for c in range(values.shape[1]):
            z = values[:, c] / scale
            a = (z - centre[2]) / cos_phi
            ok = np.isfinite(a) & (a > 0) & (z > 0) & (cos_phi > 0)
            if not np.any(ok):
                continue
            A = centre + np.where(ok, a, 1.0)[:, None] * rays
            X = lights.T[:, None, :] - A.T[:, :, None]
            d2 = X[0] * X[0] + X[1] * X[1] + X[2] * X[2]
            X *= 1.0 / (d2 * np.sqrt(d2))
            s, b = fit_scores(E, lit, X, trim_k)
            facing = np.einsum("pi,pi->p", b, rays) < 0
            scores[:, c] = np.where(ok & facing, s, np.inf)
            depths[:, c] = np.where(ok, a, np.nan)
    return scores, depths


def _confidence(s_best: np.ndarray, layer_scores: np.ndarray, layer: np.ndarray) -> np.ndarray:
    """``1 - sqrt(S_best / S_other)``, ``S_other`` the best representative score among
    layers >= 2 from ``layer`` (>= 1 when the table has fewer than 3); ``(P,)`` in [0, 1]."""
    k = layer_scores.shape[1]
    gap = 2 if k >= 3 else 1
    far = np.abs(np.arange(k)[None, :] - layer[:, None]) >= gap
    s_other = np.where(far, layer_scores, np.inf).min(axis=1, initial=np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(s_other > 0, s_best / s_other, 1.0)
    return np.clip(1.0 - np.sqrt(np.clip(ratio, 0.0, 1.0)), 0.0, 1.0)


def _pick(better: np.ndarray, pairs: tuple) -> tuple[np.ndarray, ...]:
    """Per pixel, the first of each ``(new, old)`` pair where ``better``, else the second."""
    return tuple(np.where(better, new, old) for new, old in pairs)


def _bracket(v2: np.ndarray, j: np.ndarray, layers: LayerTable, k: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """The neighbours of each pixel's best refinement point ``v2[p, j]`` in value order,
    or the edges of its three-layer window where it has none: ``(lo, hi)`` ``(P,)``."""
    rows = np.arange(v2.shape[0])
    n = v2.shape[1]
    left = np.where(j > 0, v2[rows, np.maximum(j - 1, 0)], np.nan)
    right = np.where(j < n - 1, v2[rows, np.minimum(j + 1, n - 1)], np.nan)
    bnd = layers.boundaries
    lo_edge = bnd[np.maximum(k - 1, 0)]
    hi_edge = bnd[np.minimum(k + 2, layers.count)]
    lo = np.where(np.isfinite(left), left, lo_edge)
    hi = np.where(np.isfinite(right), right, hi_edge)
    return lo, np.where(np.isfinite(hi), hi, v2[rows, j])  # unbounded: no step up


def _polish(args: tuple, v: np.ndarray, s: np.ndarray, d: np.ndarray, lo: np.ndarray,
            hi: np.ndarray, layers: LayerTable) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bracketing bisection of the score around ``v`` within ``(lo, hi)``; a result on a
    layer boundary (where the layer would be a coin toss) moves to its better side."""
    rows = np.arange(v.size)
    for _ in range(POLISH_STEPS):
        m = np.stack([0.5 * (lo + v), 0.5 * (v + hi)], axis=1)
        sm, dm = _scores(*args, m)
        left = (sm[:, 0] < s) & (sm[:, 0] <= sm[:, 1])
        right = ~left & (sm[:, 1] < s)
        stay = ~left & ~right
        lo, hi = (np.where(left, lo, np.where(right, v, m[:, 0])),
                  np.where(left, v, np.where(right, hi, m[:, 1])))
        j = np.where(left, 0, 1)
        v, s, d = _pick(~stay, ((m[rows, j], v), (sm[rows, j], s), (dm[rows, j], d)))
    bnd = layers.boundaries[np.isfinite(layers.boundaries)]
    near = np.abs(v[:, None] - bnd[None, :]) <= BOUNDARY_RTOL * bnd[None, :]
    on_edge = near.any(axis=1)
    if np.any(on_edge):  # step a quarter bracket to the better side of the boundary
        q = 0.25 * (hi - lo)
        m = np.stack([v - q, v + q], axis=1)
        m[~on_edge] = np.nan
        sm, dm = _scores(*args, m)
        j = np.argmin(np.where(np.isnan(sm), np.inf, sm), axis=1)
        v, s, d = _pick(on_edge & np.isfinite(sm[rows, j]),
                        ((m[rows, j], v), (sm[rows, j], s), (dm[rows, j], d)))
    return v, s, d


def _search_chunk(E: np.ndarray, rays: np.ndarray, ctx: dict) -> tuple[np.ndarray, ...]:
    """Depth, layer, confidence, score and determined-ness of a chunk of pixels.

    Three stages: every layer's representative; ``subdivide`` sub-depths of the best
    layer and its neighbours; then a bracketing bisection around the best of those
    (``POLISH_STEPS`` halvings), whose layer is the answer.
    """
    layers, sub = ctx["layers"], ctx["subdivide"]
    lit = E > ctx["threshold"]
    n_lit = lit.sum(axis=1)
    trim_k = np.floor(ctx["trim"] * n_lit).astype(np.int64) if ctx["trim"] > 0 else None
    args = (E, lit, trim_k, rays, ctx["centre"], ctx["lights"], layers)
    rows = np.arange(E.shape[0])
    v1 = np.broadcast_to(layers.representatives, (E.shape[0], layers.count))
    s1, d1 = _scores(*args, v1)
    best = np.argmin(s1, axis=1)
    v, s, d = v1[rows, best], s1[rows, best], d1[rows, best]
    if sub > 1:
        v2, _ = refine_points(layers, best, sub)
        s2, d2 = _scores(*args, v2)
        j = np.argmin(s2, axis=1)
        lo, hi = _bracket(v2, j, layers, best)
        vp, sp, dp = _polish(args, v2[rows, j], s2[rows, j], d2[rows, j], lo, hi, layers)
        v, s, d = _pick(sp <= s, ((vp, v), (sp, s), (dp, d)))  # else the representative
    layer = np.clip(np.searchsorted(layers.boundaries, v, side="right") - 1, 0,
                    layers.count - 1)
    ok = (n_lit >= ctx["min_lit"]) & np.isfinite(s)
    conf = np.where(ok, _confidence(s, s1, layer), 0.0)
    return d, layer, conf, s, ok


def _check_options(subdivide: int, shadow_greylevels: float, trim: float, min_lit: int) -> None:
    if not (math.isfinite(shadow_greylevels) and shadow_greylevels >= 0):
        raise DepthError(f"shadow threshold must be >= 0 greylevels, not {shadow_greylevels}")
    if not (0.0 <= trim < 0.5):
        raise DepthError(f"trim must be in [0, 0.5), not {trim}")
    if int(min_lit) != min_lit or min_lit < MIN_LIT:
        raise DepthError(f"min_lit must be an integer >= 4 (three unknowns + 1), not {min_lit}")
    if int(subdivide) != subdivide or subdivide < 1:
        raise DepthError(f"subdivide must be an integer >= 1, not {subdivide}")


def recover_depth(
    field: Field,
    candidates: LayerTable | None = None,
    *,
    subdivide: int = DEFAULT_SUBDIVIDE,
    shadow_greylevels: float = SHADOW_GREYLEVELS,
    trim: float = 0.0,
    min_lit: int = MIN_LIT,
    progress: Callable[[int, int], None] | None = None,
) -> DepthResult:
    """Per-pixel depth by a discrete search over depth layers (module docstring).

    The search scores every layer's representative, then ``subdivide`` sub-depths of
    the best layer and of its two neighbours; the best of all wins, and its layer is
    the pixel's layer.

    Parameters
    ----------
    field : a field; its samples ``(nr, nq, H, W, C)`` are averaged over channels
        (a Lambertian surface stays Lambertian in the channel mean).
    candidates : the layer table; ``candidate_depths(field)`` when None.
    subdivide : sub-depths per layer in the refinement (1: representatives only).
    shadow_greylevels : samples at or below this many greylevels count as dark.
    trim : fraction of each pixel's lit-sample count left out of its score, in [0, 0.5).
    min_lit : fewer lit samples leave a pixel undetermined.
    progress : called as ``progress(done, total)`` pixels after each chunk.
    """
    if field.light_kind == "directional":
        raise InputError(DIRECTIONAL_UNIDENTIFIABLE)
    _check_options(subdivide, shadow_greylevels, trim, min_lit)
    layers = candidate_depths(field) if candidates is None else candidates
    nr, nq, h, w, c = field.samples.shape
    m, n = nr * nq, h * w
    flat = field.samples.reshape(m, n, c)
    rays = field.camera.rays().reshape(n, 3)
    ctx = {"layers": layers, "subdivide": int(subdivide), "trim": trim, "min_lit": min_lit,
           "threshold": shadow_greylevels / 255.0 * field.i_max, "centre": field.camera.C,
           "lights": field.grid.positions().reshape(m, 3)}
    covered = np.ones(n, bool) if field.mask is None else field.mask.reshape(n).copy()
    depth, layer = np.full(n, np.inf), np.full(n, -1, np.int16)
    conf, score, determined = np.zeros(n), np.full(n, np.inf), np.zeros(n, bool)
    step = max(1, CHUNK_ELEMENTS // m)
    # per chunk: (P, M) float64 working arrays, and (P, candidates) ones per stage
    check_count(step * (m * CHUNK_ARRAYS + (layers.count + 3 * int(subdivide)) * CANDIDATE_ARRAYS), 8,
                f"the depth search ({layers.count} layers, subdivide {subdivide}, {m} lights)")
    todo = np.flatnonzero(covered)
    for start in range(0, todo.size, step):
        idx = todo[start:start + step]
        E = flat[:, idx].astype(np.float64).mean(axis=-1).T
        depth[idx], layer[idx], conf[idx], score[idx], determined[idx] = _search_chunk(
            E, rays[idx], ctx)
        if progress is not None:
            progress(min(start + step, todo.size), todo.size)
    _fill_undetermined(depth, covered & ~determined, determined, rays, field)
    depth32 = depth.astype(np.float32)
    # the layer of the depth as stored (float32), so layer_of(depth) == layer exactly
    z = field.camera.C[2] + depth32[covered].astype(np.float64) * rays[covered, 2]
    layer[covered] = np.clip(layers.layer_of(z, rays[covered, 2]), 0, layers.count - 1)
    shape = (h, w)
    return DepthResult(depth32.reshape(shape), layer.reshape(shape),
                       conf.reshape(shape).astype(np.float32), layers,
                       determined.reshape(shape), score.reshape(shape))


def _fill_undetermined(depth: np.ndarray, holes: np.ndarray, determined: np.ndarray,
                       rays: np.ndarray, field: Field) -> None:
    """Give undetermined covered pixels the median ``z`` of the determined ones, in place."""
    if not np.any(holes):
        return
    if not np.any(determined):
        raise DepthError(
            "no covered pixel has enough lit samples to fit a surface; the field is dark "
            "at this shadow threshold (lower --shadow, in greylevels)")
    cz, cos_phi = field.camera.C[2], rays[:, 2]
    z_med = float(np.median(cz + depth[determined] * cos_phi[determined]))
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (z_med - cz) / cos_phi[holes]
    depth[holes] = np.where(np.isfinite(a) & (a > 0), a, float(np.median(depth[determined])))
