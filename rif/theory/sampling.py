"""The paper's sampling bounds (Sec. 4, 5, 5.1, 7, App. A-E): how many lights are enough.

The public face of three modules: ``rif.theory.phi`` (``Phi = rho N·L / d^2``, its exact
light-position derivatives, the certified numeric B2, B0, B1 over lit and visible
configurations), ``rif.theory.offplane`` (Eq. (5), radiometric depth, depth layers Eq. (6)/(7))
and ``rif.theory.optimize`` (the search engine). Here: the analytic bounds (Lambert exact,
Eq. (2) extended to 3D, Eq. (4), App. D), the spacing (Eq. (3), 2D-safe bilinear, Sec. 7's
``dtheta``), the full report of ``rif bound`` and the scene spacing of ``rif synth``.

Units: ``c1 = 1`` (unit sample lights), so ``eps = n_e / 255 * I_max`` is in exposure.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from rif.theory.brdf import BRDF, Lafortune, Lambert
from rif.theory.offplane import (
    A_INF, DepthLayerError, depth_error_bound, depth_k, depth_layers, depth_layers_bisect, eps_tilde,
    geometric_depth, kappa, layer_next, radiometric_depth,
)
from rif.theory.optimize import REL_TOL, SearchResult, certified_max
from rif.theory.phi import (
    B2Result, PhiDerivatives, SamplingError, ViewCone, b2_directional, b2_numeric, check_depth,
    is_isotropic,
    phi_derivatives, search, spherical,
)

__all__ = [
    "A_INF", "B1_COEF", "EQ2_COEF", "REL_TOL", "B2Result", "BoundReport", "DepthLayerError",
    "PhiDerivatives", "SamplingError", "SearchResult", "ViewCone",
    "b0_b1_analytic", "b2_analytic", "b2_directional", "b2_eq2", "b2_eq4", "b2_numeric", "bound",
    "depth_error_bound", "depth_k", "depth_layers", "depth_layers_bisect", "directional_bound",
    "dq_2d", "dq_paper", "dtheta",
    "eps_from_tolerance", "geometric_depth", "layer_next", "phi_derivatives",
    "radiometric_depth", "scene_inputs", "scene_spacing", "search", "spacing_for",
]

# Eq. (2) coefficients (App. A) per BRDF term, as max over geometry of |coefficient| z^4/d^4.
# The paper's 2D values for (t, n) = (l1, l2), except 't': the maximum is 2.04641, which the
# paper rounds down to 2.046 (too small by 2e-4), so 2.0465; ('n': the maximum is 2.000,
# the paper's 2.098 is kept). The bitangent terms, absent from the printed 2D bracket, take
# the tangent's by the t <-> b symmetry; 'tb' = max 2|a_t a_b| N·L z^4/d^4 <= 1.
# test_sampling re-derives every one by search, in 2D and 3D.
EQ2_COEF = {"tt": 1.0, "bb": 1.0, "tb": 1.0, "tn": 0.77, "bn": 0.77, "nn": 0.385,
            "t": 2.0465, "b": 2.0465, "n": 2.098, "rho": 3.0}
B1_COEF = {"t": 1.0, "b": 1.0, "n": 0.5, "rho": 2.0}  # App. D (bitangent added as above)
_HALF = math.pi / 2
_CHUNK = 1 << 15  # configurations per BRDF call (bounds memory)


# --------------------------------------------------------------------------- analytic bounds


def b2_eq4(brdf: BRDF, z_min: float) -> float | None:
    """Eq. (4), the Lafortune bound (every lobe ``k >= 2``), plus ``3 rho_d / z^4`` for a
    diffuse term (exact, Sec. 4.3.1; Phi is linear in rho). ``None`` if it does not apply."""
    z = check_depth(z_min)
    if not isinstance(brdf, Lafortune) or any(lb[3] < 2 for lb in brdf.lobes):
        return None
    total = 3 * brdf.diffuse
    for cx, cy, cz, k in brdf.lobes:
        b = max(abs(cx), abs(cy), abs(cz))
        total += b**k * (2.254 * k * k + 2.305 * k + 1.317)
    return total / z**4


class _LocalSpace:
    """``(theta_l, phi_l, theta_v, phi_v)`` in the local frame (``phi_l`` fixed for an
    isotropic BRDF); polar angles folded as in ``_Space``."""

    def __init__(self, isotropic: bool) -> None:
        self.active = [0, 2, 3] if isotropic else [0, 1, 2, 3]

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        u = rng.uniform(0, 1, (n, len(self.active)))
        hi = np.array([1.0, 2 * math.pi, 1.0, 2 * math.pi])[self.active]
        u = u * hi
        for j, i in enumerate(self.active):
            if i in (0, 2):
                u[:, j] = np.arcsin(u[:, j])
        return u

    def decode(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = np.zeros((x.shape[0], 4))
        p[:, self.active] = x
        return (spherical(_HALF * np.sin(p[:, 0]), p[:, 1])[0],
                spherical(_HALF * np.sin(p[:, 2]), p[:, 3])[0])


def _bracket(brdf: BRDF, which: str) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """The BRDF-only brackets: Eq. (2) ("b2"), App. D general ``B1`` ("b1"), ``rho`` ("b0")."""

    def f(l: np.ndarray, v: np.ndarray) -> np.ndarray:
        if which == "b0":
            return brdf.value(l, v)
        rho, g, H = brdf.value_grad_hess(l, v)
        ag, aH = np.abs(g), np.abs(H)
        if which == "b1":
            c = B1_COEF
            return c["t"] * ag[:, 0] + c["b"] * ag[:, 1] + c["n"] * ag[:, 2] + c["rho"] * rho
        c = EQ2_COEF
        return (c["tt"] * aH[:, 0, 0] + c["bb"] * aH[:, 1, 1] + c["nn"] * aH[:, 2, 2]
                + c["tb"] * aH[:, 0, 1] + c["tn"] * aH[:, 0, 2] + c["bn"] * aH[:, 1, 2]
                + c["t"] * ag[:, 0] + c["b"] * ag[:, 1] + c["n"] * ag[:, 2] + c["rho"] * rho)

    return f


def _bracket_max(brdf: BRDF, which: str, seed: int | None = 0) -> SearchResult:
    """``max over l, v`` (upper hemispheres) of a bracket, by the certified search."""
    rng = np.random.default_rng(seed)
    space = _LocalSpace(is_isotropic(brdf, rng))
    br = _bracket(brdf, which)

    def f(x: np.ndarray) -> np.ndarray:
        out = np.empty(x.shape[0])
        for i in range(0, x.shape[0], _CHUNK):
            l, v = space.decode(x[i:i + _CHUNK])
            val = br(l, v)
            out[i:i + _CHUNK] = np.where(np.isfinite(val) & (l[:, 2] > 0) & (v[:, 2] > 0),
                                         val, -1.0)
        return out

    def seeds(rng: np.random.Generator, k: int, fc: Callable) -> np.ndarray:
        if not isinstance(brdf, Lafortune):
            return space.sample(0, rng)
        out = []
        for cx, cy, cz, _ in brdf.lobes:  # l on the lobe's peak: l = (C o v)/|C o v|
            x = space.sample(32 * k, rng)
            _, v = space.decode(x)
            cv = v * np.array([cx, cy, cz])
            ln = cv / np.maximum(np.linalg.norm(cv, axis=1, keepdims=True), 1e-300)
            th = np.arccos(np.clip(ln[:, 2], -1, 1))
            x[:, 0] = np.arcsin(np.clip(th / _HALF, -1, 1))
            if 1 in space.active:
                x[:, 1] = np.arctan2(ln[:, 1], ln[:, 0])
            out.append(x[np.argsort(fc(x))[-k:]])
        return np.concatenate(out)

    return certified_max(f, space.sample, seeds, rng)


def b2_eq2(brdf: BRDF, z_min: float, seed: int | None = 0) -> float:
    """Eq. (2) (App. A) in 3D: ``max_{l,v}`` of the bracket with ``EQ2_COEF``, over ``z^4``.

    The paper's frame ``{M, N, P}`` maps to ours as ``l1 = l_t``, ``l2 = l_n``; its printed
    bracket is the 2D case (``l_b = 0``); the bitangent terms make it hold in 3D.
    """
    return _bracket_max(brdf, "b2", seed).value / check_depth(z_min) ** 4


def b2_analytic(brdf: BRDF, z_min: float, seed: int | None = 0) -> tuple[float, str]:
    """The model's analytic B2 and its name: Lambert ``3 rho0 / z^4`` (exact), Lafortune
    Eq. (4) (``k >= 2``), else Eq. (2)."""
    z = check_depth(z_min)
    if isinstance(brdf, Lambert):
        return 3 * brdf.rho / z**4, "lambert-exact"
    eq4 = b2_eq4(brdf, z)
    if eq4 is not None:
        return eq4, "eq4"
    return b2_eq2(brdf, z, seed), "eq2"


def b0_b1_analytic(brdf: BRDF, seed: int | None = 0) -> tuple[float, float]:
    """App. D: Lambert ``(rho0, 2 rho0)``; Lafortune ``(sum b^k, sum b^k (1.5k + 1))`` (+
    the diffuse term's ``(rho_d, 2 rho_d)``); else ``(max rho, max |rho_t| + |rho_b| +
    0.5 |rho_n| + 2 rho)`` by search (the bitangent term added for 3D, as in Eq. (2)),
    ``inf`` where that search does not converge (derivatives unbounded at the horizon)."""
    if isinstance(brdf, Lambert):
        return brdf.rho, 2 * brdf.rho
    if isinstance(brdf, Lafortune):
        bk = [(max(abs(c) for c in lb[:3]) ** lb[3], lb[3]) for lb in brdf.lobes]
        return (brdf.diffuse + sum(b for b, _ in bk),
                2 * brdf.diffuse + sum(b * (1.5 * k + 1) for b, k in bk))
    out = [_bracket_max(brdf, w, seed) for w in ("b0", "b1")]
    return tuple(r.value if r.converged else math.inf for r in out)  # inf: unbounded


# --------------------------------------------------------------------------- spacing


def eps_from_tolerance(tolerance: float, i_max: float) -> float:
    """``eps = n_e / 255 * I_max`` (paper Sec. 6), in exposure units."""
    for name, x in (("tolerance", tolerance), ("i_max", i_max)):
        if not (isinstance(x, int | float) and math.isfinite(x) and x > 0):
            raise SamplingError(f"{name} must be a finite number > 0, not {x!r}")
    return tolerance / 255.0 * i_max


def dq_paper(eps: float, b2: float) -> float:
    """Eq. (3) with ``c1 = 1``: ``sqrt(8 eps / B2)`` (1D linear interpolation)."""
    return math.sqrt(8 * eps / b2)


def dq_2d(eps: float, b2_q: float, b2_r: float) -> float:
    """The 2D-safe spacing ``dq = dr``: bilinear errors add, ``dq^2 (B2_q + B2_r) <= 8 eps``."""
    return math.sqrt(8 * eps / (b2_q + b2_r))


def dtheta(eps: float, b2: float, z_min: float, c2: float = 1.0) -> float:
    """Sec. 7: ``sqrt(8 eps / (c2 B2~))``, ``B2~ = B2 z_min^4`` (z-free since B2 ~ z^-4);
    ``c2`` is the directional light's irradiance scale (1: the unit of exposure). Equal to
    ``dq / z_min`` for a point light of intensity ``c2 z_min^2`` (same irradiance at z_min)."""
    return math.sqrt(8 * eps / (c2 * b2 * z_min**4))


def directional_bound(brdf: BRDF, tolerance: float = 16.0, i_max: float = 1.0,
                      views: ViewCone | np.ndarray | None = None, seed: int | None = 0,
                      scale: float = 1.0, c2: float = 1.0) -> dict:
    """The grid spacing of a directional field (``rif.core.directional``), JSON-ready.

    The samples ``E = rho N·w`` are interpolated bilinearly in ``(u, v)``, so the 2D-safe
    spacing is ``du = dv = sqrt(8 eps / (c2 (B2_u + B2_v)))`` with ``B2_u = max |d2E/du2|``
    (certified search, ``rif.theory.phi.b2_directional``); ``du_paper`` is the 1D
    ``sqrt(8 eps / (c2 max(B2_u, B2_v)))``. Since ``|dw| <= du`` (``dw/du`` has norm
    ``sqrt(1 + v^2) / (1 + u^2 + v^2) <= 1``), neighbouring samples are at most ``du``
    radians apart. ``dtheta_paper`` is Sec. 7's ``sqrt(8 eps / (c2 B2~))``, ``B2~`` the
    point field's B2 at unit depth: the paper's small-angle reading, which the exact
    ``B2_u`` differs from (Lambert: ``B2_u = rho``, ``B2~ = 3 rho``).
    """
    eps = eps_from_tolerance(tolerance, i_max)
    vc = _views_of(views)
    r = b2_directional(brdf, vc, seed)
    b2u, b2v = r.B2 * scale, r.B2_r * scale
    point = b2_numeric(brdf, 1.0, vc, seed)
    b2_tilde = max(point.B2, point.B2_r) * scale
    return {"B2_u": b2u, "B2_v": b2v, "du_2d": dq_2d(eps / c2, b2u, b2v),
            "du_paper": dq_paper(eps / c2, max(b2u, b2v)), "B2_tilde": b2_tilde,
            "dtheta_paper": dtheta(eps, b2_tilde, 1.0, c2), "c2": c2,
            "converged": r.converged and point.converged, "argmax": r.argmax,
            "seconds": r.seconds + point.seconds}


# --------------------------------------------------------------------------- the report


@dataclass(frozen=True)
class BoundReport:
    """Everything ``rif bound`` prints; ``to_dict()`` gives its JSON keys."""

    brdf: str
    z_min: float
    tolerance: float
    i_max: float
    eps: float
    views: str
    b2: B2Result
    B2_analytic: float | None
    B2_analytic_kind: str
    B2_eq2: float | None
    B2_eq4: float | None
    B0: float
    B1: float
    B0_numeric: float
    B1_numeric: float
    dq_paper: float
    dq_2d: float
    dtheta: float
    cos_phi: float
    modified: bool
    depth_error_bound: float
    layers: tuple[np.ndarray, np.ndarray] | None  # Eq. (7) (start, rep), rif.theory.offplane
    converged: bool
    iterations: int
    seconds: float
    scale: float = 1.0
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """The JSON figures (``None`` for a bound that does not exist or is infinite)."""
        start, rep = self.layers if self.layers is not None else (np.zeros(0), np.zeros(0))
        end = np.append(start[1:], np.inf) if start.size else start  # no table: no layers
        layers = [
            {"a_hat": float(s), "a_hat_rep": float(r), "a_hat_end": _finite(e),
             "z": float(s) / self._ahat_per_z(), "z_rep": float(r) / self._ahat_per_z(),
             "z_end": _finite(e / self._ahat_per_z())}
            for s, r, e in zip(start, rep, end, strict=True)]
        return {
            "brdf": self.brdf, "scale": self.scale, "views": self.views,
            "B2_numeric": self.b2.B2, "B2_r_numeric": self.b2.B2_r,
            "B2_analytic": self.B2_analytic, "B2_analytic_kind": self.B2_analytic_kind,
            "B2_eq2": self.B2_eq2, "B2_eq4": self.B2_eq4, "argmax": self.b2.argmax,
            "dq_paper": self.dq_paper, "dq_2d": self.dq_2d, "dtheta": self.dtheta,
            "B0": _finite(self.B0), "B1": _finite(self.B1), "B0_numeric": self.B0_numeric,
            "B1_numeric": self.B1_numeric, "cos_phi": self.cos_phi, "modified": self.modified,
            "depth_error_bound": self.depth_error_bound, "depth_layers": layers,
            "tolerance": self.tolerance, "i_max": self.i_max, "eps": self.eps,
            "z_min": self.z_min, "converged": self.converged, "iterations": self.iterations,
            "seconds": self.seconds, "notes": list(self.notes),
        }

    def _ahat_per_z(self) -> float:
        return float(kappa(self.cos_phi, eps_tilde(self.eps, self.modified), self.B0_numeric,
                           self.B1_numeric))


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _views_of(views: ViewCone | np.ndarray | None) -> ViewCone | None:
    if views is None or isinstance(views, ViewCone):
        return views
    return ViewCone.from_directions(np.asarray(views, np.float64))


def _describe_views(views: ViewCone | None) -> str:
    if views is None:
        return "any view (hemisphere about the normal)"
    ax = ", ".join(f"{x:.4g}" for x in views.axis)
    return f"cone about ({ax}), half-angle {math.degrees(views.half_angle):.4g} deg"


def _worst_cos_phi(views: ViewCone | None) -> float:
    """The largest ``|V·Z|`` the views reach (the smallest Eq. (5) bound)."""
    if views is None:
        return 1.0
    off = math.acos(min(1.0, abs(views.axis[2])))
    return math.cos(max(0.0, off - views.half_angle))


def _analytic(brdf: BRDF, z: float, scale: float, seed: int | None, notes: list) -> tuple:
    """``(B2_analytic, kind, B2_eq2, B2_eq4, B0, B1)`` for ``bound``, times ``scale``."""
    eq2 = _bracket_max(brdf, "b2", seed)
    eq2_v = scale * eq2.value / z**4 if eq2.converged else None
    if eq2_v is None:
        notes.append("Eq. (2)'s bracket did not converge: this BRDF's derivatives are "
                     "unbounded near the horizon, so Eq. (2) gives no finite bound")
    eq4 = b2_eq4(brdf, z)
    eq4 = None if eq4 is None else eq4 * scale
    if isinstance(brdf, Lambert):
        an, kind = scale * 3 * brdf.rho / z**4, "lambert-exact"
    elif eq4 is not None:
        an, kind = eq4, "eq4"
    else:
        an, kind = eq2_v, "eq2"
    b0a, b1a = (scale * b for b in b0_b1_analytic(brdf, seed))
    return an, kind, eq2_v, eq4, b0a, b1a


def bound(brdf: BRDF, z_min: float, tolerance: float = 16.0, i_max: float = 1.0,
          views: ViewCone | np.ndarray | None = None, modified: bool = False,
          cos_phi: float | None = None, max_layers: int = 10000, seed: int | None = 0,
          scale: float = 1.0) -> BoundReport:
    """All of the paper's bounds for one BRDF at nearest depth ``z_min``.

    ``views``: ``None`` (any view), a ViewCone, or view directions ``(n, 3)`` (their
    bounding cone). ``cos_phi`` of Eq. (5) and the layers defaults to the largest the
    views reach. The depth bound and the layers use the numeric B0, B1. ``scale``
    multiplies the BRDF (a material's colour factor: every B is linear in ``rho``).
    """
    t0 = time.perf_counter()
    z = check_depth(z_min)
    eps = eps_from_tolerance(tolerance, i_max)
    if not (math.isfinite(scale) and scale > 0):
        raise SamplingError(f"BRDF scale must be a finite number > 0, not {scale!r}")
    vc = _views_of(views)
    notes = []
    b2 = b2_numeric(brdf, z, vc, seed)
    b2 = replace(b2, B2=b2.B2 * scale, B2_r=b2.B2_r * scale,
                 argmax={**b2.argmax, "value": b2.argmax["value"] * scale})
    r0, _ = search(brdf, z, "b0", vc, seed=seed)
    r1, _ = search(brdf, z, "b1", vc, seed=seed)
    r0, r1 = replace(r0, value=r0.value * scale), replace(r1, value=r1.value * scale)
    an, kind, eq2_v, eq4, b0a, b1a = _analytic(brdf, z, scale, seed, notes)
    converged = b2.converged and r0.converged and r1.converged
    if not converged:
        notes.append("the numeric search did not converge (the maximum kept growing): the "
                     "BRDF's second derivatives may be unbounded (the paper assumes bounded), "
                     "so the spacing below is not guaranteed")
    c = _worst_cos_phi(vc) if cos_phi is None else abs(float(cos_phi))
    layers = None
    try:
        a0 = float(radiometric_depth(z, eps, r0.value, r1.value, c, modified))
        layers = depth_layers(a0, max_layers)
    except DepthLayerError as exc:
        notes.append(str(exc))
    bmax = max(b2.B2, b2.B2_r)
    return BoundReport(
        brdf=brdf.spec(), z_min=z, tolerance=float(tolerance), i_max=float(i_max), eps=eps,
        views=_describe_views(vc), b2=b2, B2_analytic=an, B2_analytic_kind=kind, B2_eq2=eq2_v,
        B2_eq4=eq4, B0=b0a, B1=b1a, B0_numeric=r0.value, B1_numeric=r1.value,
        dq_paper=dq_paper(eps, bmax), dq_2d=dq_2d(eps, b2.B2, b2.B2_r),
        dtheta=dtheta(eps, bmax, z), cos_phi=c, modified=modified,
        depth_error_bound=float(depth_error_bound(z, eps, r0.value, r1.value, c, modified)),
        layers=layers, converged=converged,
        iterations=b2.iterations + r0.iterations + r1.iterations,
        seconds=time.perf_counter() - t0, scale=float(scale), notes=tuple(notes))


def spacing_for(materials_brdfs: Sequence[BRDF], z_min: float, tolerance: float = 16.0,
                i_max: float = 1.0, view_dirs: ViewCone | np.ndarray | None = None,
                mode: str = "2d", seed: int | None = 0,
                scales: Sequence[float] | None = None, light_kind: str = "point") -> float:
    """The light-grid spacing for a scene (``rif synth --spacing auto|paper``).

    ``mode="2d"``: ``min`` over materials of ``sqrt(8 eps / (B2_q + B2_r))`` (bilinear,
    docs/design.md §3); ``"paper"``: Eq. (3) with each material's larger of ``B2_q, B2_r``.
    ``view_dirs``: ``None`` for any view, a ViewCone or directions ``(n, 3)``. Raises
    SamplingError if a material's search does not converge (no guaranteed spacing).
    ``scales``: per material, the factor on its BRDF (its colour's largest channel).
    ``light_kind="directional"``: the ``(u, v)`` spacing of a directional field (B2 of
    :func:`b2_directional`, depth-free: ``z_min`` is not used).
    """
    if mode not in ("2d", "paper"):
        raise SamplingError(f"spacing mode must be '2d' or 'paper', not {mode!r}")
    if not materials_brdfs:
        raise SamplingError("spacing_for needs at least one material BRDF")
    eps = eps_from_tolerance(tolerance, i_max)
    vc = _views_of(view_dirs)
    scales = [1.0] * len(materials_brdfs) if scales is None else [float(x) for x in scales]
    if len(scales) != len(materials_brdfs) or not all(x > 0 for x in scales):
        raise SamplingError(f"scales must be one number > 0 per material, not {scales!r}")
    out, seen = math.inf, {}
    for brdf, sc in zip(materials_brdfs, scales, strict=True):
        key = brdf.spec()
        if key not in seen:
            seen[key] = (b2_directional(brdf, vc, seed) if light_kind == "directional"
                         else b2_numeric(brdf, z_min, vc, seed))
        r = seen[key]
        r = replace(r, B2=r.B2 * sc, B2_r=r.B2_r * sc)
        if not r.converged:
            raise SamplingError(f"the B2 search for BRDF {brdf.spec()} did not converge (its "
                                "second derivatives may be unbounded near the horizon); give "
                                "the spacing explicitly")
        dq = dq_2d(eps, r.B2, r.B2_r) if mode == "2d" else dq_paper(eps, max(r.B2, r.B2_r))
        out = min(out, dq)
    return out


def scene_inputs(scene, gbuf, any_view: bool = False) -> tuple[list, float, ViewCone | None]:
    """``([(brdf, scale), ...], z_min, views)`` of a scene (``rif.scenes.scene.Scene``) and its
    G-buffer: one entry per material (``scale`` its colour factor's largest channel),
    ``z_min`` the smallest ``z`` over covered pixels, ``views`` the bounding cone of the
    directions from the covered points to the camera (``None`` with ``any_view``)."""
    cov = np.asarray(gbuf.coverage, bool)
    if not cov.any():
        raise SamplingError(f"scene {scene.name!r} covers no pixel: nothing to bound")
    pos = np.asarray(gbuf.position, np.float64)[cov]
    views = None
    if not any_view:
        v = np.asarray(scene.camera.C, np.float64) - pos
        views = ViewCone.from_directions(v / np.linalg.norm(v, axis=1, keepdims=True))
    mats = [(m.brdf, float(m.factor(scene.channels).max())) for m in scene.materials]
    return mats, float(pos[:, 2].min()), views


def scene_spacing(scene, gbuf, tolerance: float = 16.0, mode: str = "2d",
                  any_view: bool = False, seed: int | None = 0,
                  light_kind: str = "point") -> tuple[float, dict]:
    """``(spacing, why)`` for ``rif synth --spacing auto|paper``: :func:`spacing_for` over
    the scene's materials at its ``z_min`` and ``I_max``, views from its camera; ``why``
    holds the inputs (JSON-ready scalars). ``light_kind="directional"``: the ``(u, v)``
    spacing of a directional field."""
    mats, z_min, views = scene_inputs(scene, gbuf, any_view)
    step = spacing_for([b for b, _ in mats], z_min, tolerance, scene.i_max, views, mode, seed,
                       scales=[s for _, s in mats], light_kind=light_kind)
    why = {"spacing_bound": step, "bound_mode": mode, "light_kind": light_kind,
           "z_min": z_min, "i_max": scene.i_max,
           "tolerance": tolerance, "eps": eps_from_tolerance(tolerance, scene.i_max),
           "views": _describe_views(views),
           "materials": ", ".join(sorted({b.spec() for b, _ in mats}))}
    return step, why

