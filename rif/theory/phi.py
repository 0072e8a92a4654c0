"""``Phi = rho(l, v) (N·L) / d^2``, its light-position derivatives, and their maxima.

Frame (docs/design.md §1): the qr plane is ``z = 0``; a surface point ``A`` at depth ``z > 0``
sees a light at ``P = (q, r, 0)``; ``L = (P - A)/d``, ``d = |P - A|``; ``V`` is the unit
vector from ``A`` to the camera; the local frame is ``(t, b, n)`` with ``b = n x t``.
``c1 = 1`` (unit sample lights, exposure units). The derivatives are exact (chain rule
through ``L`` with the BRDF's analytic gradient and Hessian); no finite differences.

:func:`search` finds the certified maximum (``rif.theory.optimize.certified_max``) of
``|d2Phi/dq2|``, ``|d2Phi/dr2|``, ``rho N·L`` (B0) or ``d^3 |grad_qr Phi|`` (B1) over
every lit and visible configuration (``N·L > 0``, ``N·V > 0``: the shadow edge is a kink
of ``Phi`` where Eq. (1) does not hold) at depth ``z_min``: light offsets, surface
orientations (and tangent angles for anisotropic BRDFs), and views -- any view in the
normal's hemisphere, or a :class:`ViewCone` (the directions a camera produces). Seeds on
each BRDF lobe's peak keep narrow lobes (Lafortune k of 200-1000) from being missed.
Since ``Phi(z s; z) = Phi(s; 1) / z^2`` for offsets ``s`` in units of ``z``,
``d2Phi/dq2 ~ z^-4`` exactly and ``z_min`` attains the maximum (the depth-range option of
:func:`search` shows it numerically).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from rif.theory.brdf import BRDF, Lafortune, Lambert
from rif.errors import InputError
from rif.theory.optimize import SearchResult, certified_max, pattern_search_rows

__all__ = ["B2Result", "PhiDerivatives", "SamplingError", "ViewCone", "b2_directional", "b2_numeric",
           "check_depth", "is_isotropic", "phi_derivatives", "search", "spherical"]

_HALF = math.pi / 2
_CHUNK = 1 << 15  # configurations per BRDF call (bounds memory)


class SamplingError(InputError):
    """A bound's input (depth, tolerance, views, BRDF) that cannot be used."""


# --------------------------------------------------------------------------- Phi


@dataclass(frozen=True)
class PhiDerivatives:
    """``Phi`` and its exact light-position derivatives (float64, shape ``(...)``).

    ``valid`` is ``N·L > 0 and N·V > 0`` (where ``Phi`` is the smooth branch); the other
    arrays are the formula's values everywhere (the caller masks).
    """

    value: np.ndarray
    d_q: np.ndarray
    d_r: np.ndarray
    d2_qq: np.ndarray
    d2_rr: np.ndarray
    d: np.ndarray
    valid: np.ndarray


def _local_terms(brdf: BRDF, R: np.ndarray, l_loc: np.ndarray, v_loc: np.ndarray,
                 d: np.ndarray, axes: Sequence[int], order: int) -> dict:
    """Chain rule through ``L = (P - A)/|P - A|`` for light motion along world ``axes``.

    ``R`` ``(n, 3, 3)`` world-to-local (rows t, b, n); ``l_loc, v_loc`` ``(n, 3)``; ``d``
    ``(n,)``. With ``e`` the axis, ``c = L·e``, ``a = R(e - cL)``, ``bb = R(-2ce + (3c^2-1)L)``:
    ``dL = (e - cL)/d``, ``d2L = (-2ce + (3c^2-1)L)/d^2``, ``w = N·L/d^2``,
    ``dw = (n_e - 3 N·L c)/d^3``, ``d2w = 3(-N·L - 2 n_e c + 5 N·L c^2)/d^4``, so
    ``d2Phi = [N·L (a^T H a + g·bb) + 2 (g·a)(n_e - 3 N·L c) + 3 rho (...)]/d^4``.
    """
    if order >= 2:
        rho, g, H = brdf.value_grad_hess(l_loc, v_loc)
    elif order == 1:
        rho, g, H = brdf.value(l_loc, v_loc), brdf.grad(l_loc, v_loc), None
    else:
        rho, g, H = brdf.value(l_loc, v_loc), None, None
    l2 = l_loc[:, 2]
    out = {"value": rho * l2 / (d * d), "b0": rho * l2}
    L = np.einsum("nij,ni->nj", R, l_loc)  # world L
    for ax in axes:
        if order == 0:
            break
        c, ne = L[:, ax], R[:, 2, ax]
        re = R[:, :, ax]  # local components of the world axis
        a = re - c[:, None] * l_loc
        ga = np.einsum("ni,ni->n", g, a)
        k1 = ne - 3 * l2 * c
        out[f"d1_{ax}"] = (l2 * ga + rho * k1) / d**3
        if order >= 2:
            bb = -2 * c[:, None] * re + (3 * c * c - 1)[:, None] * l_loc
            aha = np.einsum("ni,nij,nj->n", a, H, a)
            gb = np.einsum("ni,ni->n", g, bb)
            k2 = 3 * (-l2 - 2 * ne * c + 5 * l2 * c * c)
            out[f"d2_{ax}"] = (l2 * (aha + gb) + 2 * ga * k1 + rho * k2) / d**4
    return out


def phi_derivatives(brdf: BRDF, light: np.ndarray, point: np.ndarray, normal: np.ndarray,
                    tangent: np.ndarray, view: np.ndarray) -> PhiDerivatives:
    """``Phi`` and ``dPhi/dq, dPhi/dr, d2Phi/dq2, d2Phi/dr2`` by the chain rule (no FD).

    ``light, point, normal, tangent, view``: float64 ``(..., 3)`` world vectors (they
    broadcast); ``normal`` and ``tangent`` orthonormal, ``view`` unit (point to camera).
    The light moves along world ``x`` (q) and ``y`` (r); it need not lie on ``z = 0``.
    """
    arrs = np.broadcast_arrays(*(np.asarray(x, np.float64) for x in
                                 (light, point, normal, tangent, view)))
    shape = arrs[0].shape[:-1]
    P, A, N, T, V = (x.reshape(-1, 3) for x in arrs)
    u = P - A
    d = np.linalg.norm(u, axis=-1)
    R = np.stack([T, np.cross(N, T), N], axis=1)
    l_loc = np.einsum("nij,nj->ni", R, u / d[:, None])
    v_loc = np.einsum("nij,nj->ni", R, V)
    t = _local_terms(brdf, R, l_loc, v_loc, d, (0, 1), 2)
    valid = (l_loc[:, 2] > 0) & (v_loc[:, 2] > 0)
    return PhiDerivatives(*(x.reshape(shape) for x in (
        t["value"], t["d1_0"], t["d1_1"], t["d2_0"], t["d2_1"], d, valid)))


# --------------------------------------------------------------------------- views


@dataclass(frozen=True)
class ViewCone:
    """View directions (surface to camera, world) within ``half_angle`` (rad) of ``axis``."""

    axis: tuple[float, float, float]
    half_angle: float

    def __post_init__(self) -> None:
        a = np.asarray(self.axis, np.float64)
        n = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
        if not (math.isfinite(n) and n > 0):
            raise SamplingError(f"view cone axis must be a non-zero 3-vector, not {self.axis!r}")
        if not 0 <= self.half_angle < _HALF:
            raise SamplingError(f"view cone half-angle must be in [0, 90) degrees, not "
                                f"{math.degrees(self.half_angle):g}; use any_view instead")
        object.__setattr__(self, "axis", tuple(float(x) for x in a / n))

    @classmethod
    def from_directions(cls, dirs: np.ndarray, margin: float = 1e-9) -> ViewCone | None:
        """The cone about the mean of ``dirs`` ``(n, 3)`` containing them all; ``None``
        (any view) when they spread over 90 degrees or more."""
        dirs = np.asarray(dirs, np.float64).reshape(-1, 3)
        dirs = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
        axis = dirs.mean(axis=0)
        if not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-9:
            return None
        axis /= np.linalg.norm(axis)
        half = float(np.arccos(np.clip(dirs @ axis, -1, 1)).max()) + margin
        return cls(tuple(axis), half) if half < _HALF else None

    @functools.cached_property
    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(axis, p1, p2)``: the axis and two unit vectors orthogonal to it."""
        a = np.asarray(self.axis)
        p1 = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        p1 /= np.linalg.norm(p1)
        return a, p1, np.cross(a, p1)


def is_isotropic(brdf: BRDF, rng: np.random.Generator) -> bool:
    """Whether ``rho`` is invariant under rotations about the normal (checked numerically)."""
    l = _hemi(rng, 64)
    v = _hemi(rng, 64)
    ref = brdf.value(l, v)
    for ang in rng.uniform(0.1, 2 * math.pi - 0.1, 3):
        c, s = math.cos(ang), math.sin(ang)
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        if not np.allclose(brdf.value(l @ rot.T, v @ rot.T), ref, rtol=1e-9, atol=1e-300):
            return False
    return True


def _hemi(rng: np.random.Generator, n: int) -> np.ndarray:
    x = rng.normal(size=(n, 3))
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    x[:, 2] = np.abs(x[:, 2]) + 1e-3
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def spherical(theta: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vector at polar ``theta`` from +z, azimuth ``phi``, and its two tangents."""
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    u = np.stack([st * cp, st * sp, ct], -1)
    e1 = np.stack([ct * cp, ct * sp, -st], -1)
    e2 = np.stack([-sp, cp, np.zeros_like(sp)], -1)
    return u, e1, e2


# --------------------------------------------------------------------------- configurations

# Parameters of one configuration (all angles in radians):
#   alpha, beta   light direction: L = (sin a cos b, sin a sin b, -cos a); offset z tan(a)
#   gamma         rotation of the local frame about L
#   theta_l, phi_l  l in the local frame (N·L = cos theta_l > 0: lit by construction)
#   theta_v, phi_v  any view: v in the local frame; a cone: V about the cone axis (world)
#   s             depth z = z_min + s (z_max - z_min) when a depth range is searched
_NAMES = ("alpha", "beta", "gamma", "theta_l", "phi_l", "theta_v", "phi_v", "s")
_FOLDED = (0, 3, 5, 7)  # alpha, theta_l, theta_v, s: see _Space.physical


@dataclass
class _Space:
    z_min: float
    z_max: float | None
    views: ViewCone | None
    isotropic: bool
    active: list[int] = field(init=False)

    def __post_init__(self) -> None:
        skip = set()
        if self.isotropic:
            skip.add(4)  # phi_l: rotating the frame about n changes nothing
        if self.views is not None and self.views.half_angle == 0:
            skip.update((5, 6))
        if self.z_max is None:
            skip.add(7)
        self.active = [i for i in range(8) if i not in skip]

    def hi(self) -> np.ndarray:
        """Upper ends of the active parameters' physical ranges (lower ends are 0)."""
        th_v = _HALF if self.views is None else self.views.half_angle
        full = np.array([_HALF, 2 * math.pi, 2 * math.pi, _HALF, 2 * math.pi, th_v,
                         2 * math.pi, 1.0])
        return full[self.active]

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` parameter rows, uniform in the physical angles (and depth)."""
        u = rng.uniform(0, 1, (n, len(self.active))) * self.hi()
        for j, i in enumerate(self.active):
            if i in _FOLDED:
                u[:, j] = np.arcsin(u[:, j] / self.hi()[j]) if i != 7 else np.arccos(
                    1 - 2 * u[:, j])
        return u

    def physical(self, x: np.ndarray) -> np.ndarray:
        """The 8 physical parameters ``(n, 8)`` of rows ``x``: polar angles and depth are
        folded (``theta = theta_max sin(p)``, ``s = (1 - cos p)/2``), so the search meets no
        hard wall at the shadow edge, the visibility edge or the cone's rim."""
        p = np.zeros((x.shape[0], 8))
        p[:, self.active] = x
        th_v = _HALF if self.views is None else self.views.half_angle
        for i, top in ((0, _HALF), (3, _HALF), (5, th_v)):
            p[:, i] = top * np.sin(p[:, i])
        p[:, 7] = 0.5 * (1 - np.cos(p[:, 7]))
        return p

    def decode(self, x: np.ndarray) -> dict:
        """Configurations for parameters ``x`` ``(n, len(active))``: world-to-local ``R``,
        ``l_loc, v_loc``, ``d``, ``z``, world ``L, V, N, T`` and the validity mask ``ok``."""
        al, be, ga, thl, phl, thv, phv, s = self.physical(x).T
        z = self.z_min + (np.zeros_like(s) if self.z_max is None else s
                          * (self.z_max - self.z_min))
        ca, sa, cb, sb = np.cos(al), np.sin(al), np.cos(be), np.sin(be)
        L = np.stack([sa * cb, sa * sb, -ca], -1)
        ea = np.stack([ca * cb, ca * sb, sa], -1)
        eb = np.stack([-sb, cb, np.zeros_like(sb)], -1)
        cg, sg = np.cos(ga)[:, None], np.sin(ga)[:, None]
        u1, u2 = cg * ea + sg * eb, -sg * ea + cg * eb
        l_loc, f1, f2 = spherical(thl, phl)
        # R maps L -> l_loc, u1 -> f1, -u2 -> f2 (both triples then right-handed)
        R = (l_loc[:, :, None] * L[:, None, :] + f1[:, :, None] * u1[:, None, :]
             - f2[:, :, None] * u2[:, None, :])
        if self.views is None:
            v_loc = spherical(thv, phv)[0]
            V = np.einsum("nij,ni->nj", R, v_loc)
        else:
            a, b1, b2 = self.views.basis
            V = (np.cos(thv)[:, None] * a + np.sin(thv)[:, None]
                 * (np.cos(phv)[:, None] * b1 + np.sin(phv)[:, None] * b2))
            v_loc = np.einsum("nij,nj->ni", R, V)
        ok = (v_loc[:, 2] > 0) & (l_loc[:, 2] > 0) & (ca > 1e-9)
        d = z / np.where(ca > 1e-9, ca, 1.0)
        return {"R": R, "l_loc": l_loc, "v_loc": v_loc, "d": d, "z": z, "L": L, "V": V,
                "ok": ok}

    def describe(self, x: np.ndarray, axis: str, value: float) -> dict:
        """The arg-max as world vectors (JSON-ready)."""
        c = self.decode(x[None])
        R, z, L = c["R"][0], float(c["z"][0]), c["L"][0]
        offset = (L[:2] / -L[2] * z).tolist()
        return {"axis": axis, "value": float(value), "z": z,
                "offset": offset, "offset_over_z": [o / z for o in offset],
                "light": [offset[0], offset[1], 0.0], "point": [0.0, 0.0, z],
                "normal": R[2].tolist(), "tangent": R[0].tolist(), "view": c["V"][0].tolist(),
                "l_local": c["l_loc"][0].tolist(), "v_local": c["v_loc"][0].tolist()}


# --------------------------------------------------------------------------- objectives

_AXIS = {"q": 0, "r": 1}
_DIRECTION_AXIS = {"u": 0, "v": 1}  # a directional field's grid axes (plane at infinity)


def _direction_d2(brdf: BRDF, args: tuple, L: np.ndarray, z: np.ndarray, ax: int) -> np.ndarray:
    """``|d2E/du2|`` of a directional field's sample ``E = rho N·w`` over its grid
    coordinate ``u = w_x / -w_z`` (or ``v``), from Phi's exact derivatives: the light at
    ``P = A_xy + z (u, v)`` on the plane at distance ``z`` has direction ``w`` and
    ``E = Phi d^2``, so ``d2E/du2 = z^2 (Phi_qq d^2 + 4 d L_x Phi_q + 2 Phi)`` (z-free)."""
    t = _local_terms(brdf, *args, (ax,), 2)
    d = args[3]
    return np.abs(z * z * (t[f"d2_{ax}"] * d * d + 4 * d * L[:, ax] * t[f"d1_{ax}"]
                           + 2 * t["value"]))


def _objective(brdf: BRDF, space: _Space, what: str) -> Callable[[np.ndarray], np.ndarray]:
    """``f(x) -> (n,)``: ``|d2Phi/dq2|`` ("q"), ``|d2Phi/dr2|`` ("r"), ``rho N·L`` ("b0"),
    ``d^3 |grad_qr Phi|`` ("b1") or a directional sample's ``|d2E/du2|``, ``|d2E/dv2|``
    ("u", "v"); -1 where the configuration is not lit and visible."""

    def f(x: np.ndarray) -> np.ndarray:
        out = np.full(x.shape[0], -1.0)
        for i in range(0, x.shape[0], _CHUNK):
            c = space.decode(x[i:i + _CHUNK])
            ok = np.flatnonzero(c["ok"])
            if ok.size == 0:
                continue
            args = (c["R"][ok], c["l_loc"][ok], c["v_loc"][ok], c["d"][ok])
            if what in _AXIS:
                t = _local_terms(brdf, *args, (_AXIS[what],), 2)
                val = np.abs(t[f"d2_{_AXIS[what]}"])
            elif what in _DIRECTION_AXIS:
                val = _direction_d2(brdf, args, c["L"][ok], c["z"][ok], _DIRECTION_AXIS[what])
            elif what == "b0":
                val = _local_terms(brdf, *args, (), 0)["b0"]
            else:
                t = _local_terms(brdf, *args, (0, 1), 1)
                val = np.hypot(t["d1_0"], t["d1_1"]) * args[3] ** 3
            out[i + ok] = np.where(np.isfinite(val), val, -1.0)
        return out

    return f


def _lobe_seeder(brdf: BRDF, space: _Space, lobe: tuple | None) -> Callable:
    """The objective whose maxima are a lobe's peak: the Lafortune cosine ``C·(l∘v)``, or
    ``log rho`` for other models (broad where ``rho`` is narrow)."""

    def f(x: np.ndarray) -> np.ndarray:
        c = space.decode(x)
        if lobe is not None:
            val = np.einsum("ni,ni->n", c["l_loc"] * np.asarray(lobe[:3]), c["v_loc"])
        else:
            val = np.log(np.maximum(brdf.value(c["l_loc"], c["v_loc"]), 1e-300))
        return np.where(c["ok"], val, -np.inf)

    return f


def _peak_seeds(brdf: BRDF, space: _Space) -> Callable | None:
    """Seeds on the BRDF's peaks: random configurations moved (over the frame's angles
    only) to the maximum of each lobe's cosine, so a narrow lobe is never missed."""
    if isinstance(brdf, Lafortune):
        lobes: list = list(brdf.lobes)
    elif isinstance(brdf, Lambert):
        return None
    else:
        lobes = [None]
    frame = [space.active.index(i) for i in (2, 3, 4) if i in space.active]

    def seeds(rng: np.random.Generator, k: int, f: Callable) -> np.ndarray:
        out = []
        for lobe in lobes:
            g = _lobe_seeder(brdf, space, lobe)
            x = space.sample(16 * k, rng)

            # each row keeps its own light and view; only the frame's angles move
            x[:, frame] = pattern_search_rows(g, x, frame, rng)
            fx = f(x)
            out.append(x[np.argsort(fx)[-k:]])
        return np.concatenate(out)

    return seeds


# --------------------------------------------------------------------------- numeric bounds


def check_depth(z_min: float) -> float:
    """``z_min`` as a float, or a SamplingError unless it is a finite depth > 0."""
    try:
        z = float(z_min)
    except (TypeError, ValueError):
        raise SamplingError(f"z_min must be a number, not {z_min!r}") from None
    if not (math.isfinite(z) and z > 0):
        raise SamplingError(f"z_min must be a finite depth > 0 (the scene's nearest point to "
                            f"the qr plane), not {z_min!r}")
    return z


def search(brdf: BRDF, z_min: float, what: str = "q", views: ViewCone | None = None,
           z_max: float | None = None, seed: int | None = 0) -> tuple[SearchResult, dict]:
    """The certified maximum of one quantity and its arg-max configuration.

    ``what``: ``"q"`` / ``"r"`` (``|d2Phi/dq2|``, ``|d2Phi/dr2|`` at depth ``z_min``),
    ``"b0"`` (``rho N·L``), ``"b1"`` (``d^3 |grad_qr Phi|``), ``"u"`` / ``"v"`` (a
    directional field's ``|d2E/du2|``, ``|d2E/dv2|``, independent of depth). ``views``: ``None`` for any
    view in the hemisphere, else a ViewCone. ``z_max`` also searches depth in
    ``[z_min, z_max]`` (to show the maximum sits at ``z_min``). Returns the SearchResult
    and the arg-max as a dict of world vectors (``describe``).
    """
    if what not in ("q", "r", "b0", "b1", "u", "v"):
        raise SamplingError(f"search quantity must be q, r, b0, b1, u or v, not {what!r}")
    z = check_depth(z_min)
    if z_max is not None and not z_max > z:
        raise SamplingError(f"z_max must be > z_min = {z:g}, not {z_max!r}")
    rng = np.random.default_rng(seed)
    space = _Space(z, z_max, views, is_isotropic(brdf, rng))
    res = certified_max(_objective(brdf, space, what), space.sample, _peak_seeds(brdf, space),
                         rng)
    return res, space.describe(res.x, what, res.value)


@dataclass(frozen=True)
class B2Result:
    """Numeric B2 along q and r at ``z_min`` with the overall arg-max configuration."""

    B2: float
    B2_r: float
    argmax: dict
    iterations: int
    converged: bool
    z_min: float
    seconds: float
    argmax_q: dict
    argmax_r: dict


def b2_numeric(brdf: BRDF, z_min: float, views: ViewCone | None = None,
               seed: int | None = 0) -> B2Result:
    """``max |d2Phi/dq2|`` and ``max |d2Phi/dr2|`` over lit, visible configurations."""
    t0 = time.perf_counter()
    rq, aq = search(brdf, z_min, "q", views, seed=seed)
    rr, ar = search(brdf, z_min, "r", views, seed=None if seed is None else seed + 1)
    arg = aq if rq.value >= rr.value else ar
    return B2Result(rq.value, rr.value, arg, rq.iterations + rr.iterations,
                    rq.converged and rr.converged, float(z_min), time.perf_counter() - t0,
                    aq, ar)


def b2_directional(brdf: BRDF, views: ViewCone | None = None, seed: int | None = 0) -> B2Result:
    """``max |d2E/du2|`` and ``max |d2E/dv2|`` of a directional field's samples
    ``E = rho N·w`` over its grid coordinates ``(u, v)`` (``rif.core.directional``), over
    lit, visible configurations; depth-free (``z_min`` is reported as 1)."""
    t0 = time.perf_counter()
    ru, au = search(brdf, 1.0, "u", views, seed=seed)
    rv, av = search(brdf, 1.0, "v", views, seed=None if seed is None else seed + 1)
    arg = au if ru.value >= rv.value else av
    return B2Result(ru.value, rv.value, arg, ru.iterations + rv.iterations,
                    ru.converged and rv.converged, 1.0, time.perf_counter() - t0, au, av)
