"""Analytic shapes and exact ray casting for the scene G-buffer (docs/design.md §1 frame).

Every shape answers ``intersect(origins, dirs, t_min, t_max) -> (t, normal, material)``
for a batch of rays: ``origins`` float64 ``(N, 3)`` or ``(3,)``, ``dirs`` unit float64
``(N, 3)``; ``t`` float64 ``(N,)`` is the ray parameter of the nearest hit in
``(t_min, t_max]`` (``inf`` for a miss), ``normal`` float64 ``(N, 3)`` the unit outward
normal there (zeros for a miss), ``material`` int16 ``(N,)`` the scene material index
(-1 for a miss). Shapes are one-sided: the normal is the declared outward one, and a
ray that reaches the back side still hits it (the renderer clamps ``N·V <= 0`` to 0).

Implicit shapes (height fields, blobs) are solved by a guarded march (:func:`first_crossing`):
steps from a bound ``M`` on the second derivative along the ray that provably never pass
a root, a floor ``min_step`` so grazing rays progress, then bisection of the bracketing
step to ``1e-12`` in ``t``. A root can only be missed where a ray dips into the surface by
less than ``M * min_step**2 / 8`` (a sliver about 1e-8 of the feature size, at silhouettes).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rif.numbers import parse_number
from rif.errors import InputError

T_TOL = 1e-12  # bisection stops when the bracket is below this (times max(1, t))
MAX_MARCH_STEPS = 200_000  # a hard cap; the min_step floor bounds real marches far below it
MAX_SPAN_STEPS = 2e7  # spans beyond this many floor steps are refused up front (first_crossing)


class ShapeError(InputError):
    """A shape whose parameters cannot describe a surface; the message names the parameter."""


def unit(v, name: str) -> np.ndarray:
    """``v`` as a unit float64 3-vector, or a ShapeError naming ``name``."""
    a = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
    if not (math.isfinite(n) and n > 0):
        raise ShapeError(f"{name} must be a finite non-zero 3-vector, not {v!r}")
    return a / n


def _rays(origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    o = np.broadcast_to(np.asarray(origins, dtype=np.float64), d.shape)
    return o, d


def _result(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.full(n, np.inf), np.zeros((n, 3)), np.full(n, -1, np.int16)


def slab(o: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Entry and exit parameters ``(t0, t1)`` of rays through the box ``[lo, hi]``;
    ``t0 > t1`` where a ray misses. ``(N,)`` each."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        ta = (lo - o) * inv
        tb = (hi - o) * inv
    # A ray parallel to a slab (inv = inf) is inside it for all t or for none.
    par = d == 0
    inside = (o >= lo) & (o <= hi)
    ta = np.where(par, np.where(inside, -np.inf, np.inf), ta)
    tb = np.where(par, np.where(inside, np.inf, -np.inf), tb)
    t0 = np.minimum(ta, tb).max(axis=1)
    t1 = np.maximum(ta, tb).min(axis=1)
    return t0, t1


def first_crossing(
    f: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    t0: np.ndarray,
    t1: np.ndarray,
    curvature: np.ndarray,
    min_step: float,
) -> np.ndarray:
    """The first sign change of ``f`` along each ray in ``[t0, t1]``.

    Parameters
    ----------
    f : ``f(idx, t)`` -> ``(value, d value / dt)``, float64 ``(K,)`` each, on rays ``idx``
        at parameters ``t``.
    t0, t1 : float64 ``(N,)`` search interval per ray (empty where ``t0 > t1``).
    curvature : float64 ``(N,)`` an upper bound ``M`` of ``|d2f/dt2|`` along each ray.
    min_step : the floor of the march step (see the module docstring).

    Returns
    -------
    float64 ``(N,)``: the crossing parameter, bisected to ``T_TOL * max(1, t)``; ``inf``
    where ``f`` keeps its sign over the interval.

    Notes
    -----
    With ``g = s f < 0`` (``s`` orients each ray), ``g(t + h) <= g + g' h + M h^2 / 2``,
    which stays negative for ``h < 2|g| / (g' + sqrt(g'^2 + 2 M |g|))``: the march takes
    that step (Newton-like near a root, ``sqrt(2|g|/M)`` past a near miss), so it never
    passes a root, except by the ``min_step`` floor.
    """
    out = np.full(t0.shape, np.inf)
    idx = np.nonzero(t0 <= t1)[0]
    t, end, m = t0[idx], t1[idx], curvature[idx]
    # Steps adapt to the shape and are at least min_step; a span of more than MAX_SPAN_STEPS
    # floor steps (a shape vastly larger than its finest feature: presets need < 1e5) would
    # march for minutes, so it is refused before marching rather than left to hang.
    span = float(np.max(end - t, initial=0.0))
    if span / min_step > MAX_SPAN_STEPS:
        raise ShapeError(f"a shape spans {span:.3g} along a viewing ray but its finest feature is "
                         f"{min_step:.3g} ({span / min_step:.2g} of them, at most {MAX_SPAN_STEPS:.0e}): "
                         "bring the shape nearer its features' scale")
    g, dg = f(idx, t)
    s = np.where(g > 0, -1.0, 1.0)  # orient so that g < 0 before the crossing
    g, dg = g * s, dg * s
    at_start = g >= 0
    out[idx[at_start]] = t[at_start]
    keep = ~at_start
    idx, t, end, m, g, dg, s = (a[keep] for a in (idx, t, end, m, g, dg, s))
    found: list[tuple[np.ndarray, ...]] = []
    for _ in range(MAX_MARCH_STEPS):
        if idx.size == 0:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            safe = -2 * g / (dg + np.sqrt(dg * dg - 2 * m * g))
        t_new = np.minimum(t + np.maximum(np.nan_to_num(safe, nan=np.inf), min_step), end)
        g_new, dg_new = f(idx, t_new)
        g_new, dg_new = g_new * s, dg_new * s
        crossed = g_new >= 0
        found.append((idx[crossed], t[crossed], t_new[crossed], g[crossed], g_new[crossed],
                      s[crossed]))
        keep = ~crossed & (t_new < end)
        idx, t, end, m, g, dg, s = (a[keep] for a in (idx, t_new, end, m, g_new, dg_new, s))
    else:
        raise RuntimeError("ray march did not finish: a shape's curvature bound or step is wrong")
    if found:
        ids, a, b, ga, gb, ss = (np.concatenate(x) for x in zip(*found, strict=True))
        out[ids] = _bisect(f, ids, a, b, ga, gb, ss)
    return out


def _bisect(f, idx, a, b, ga, gb, s) -> np.ndarray:
    """Shrink brackets ``g(a) < 0 <= g(b)`` to ``T_TOL``, then interpolate linearly."""
    for _ in range(200):
        wide = (b - a) > T_TOL * np.maximum(1.0, np.abs(b))
        if not wide.any():
            break
        m = 0.5 * (a + b)
        gm = f(idx, m)[0] * s
        right = gm >= 0
        go_b = wide & right
        go_a = wide & ~right
        b = np.where(go_b, m, b)
        gb = np.where(go_b, gm, gb)
        a = np.where(go_a, m, a)
        ga = np.where(go_a, gm, ga)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(gb - ga > 0, -ga / (gb - ga), 0.5)
    return a + (b - a) * np.clip(w, 0.0, 1.0)


# --------------------------------------------------------------------------- plane
@dataclass(frozen=True, eq=False)
class Plane:
    """A plane through ``center`` with outward ``normal``; a ``size = (w, h)`` rectangle
    (axes ``u`` = ``tangent`` projected into the plane, ``v = n x u``), a disc of
    ``radius``, or unbounded when both are None."""

    center: np.ndarray
    normal: np.ndarray
    material: int
    size: tuple[float, float] | None = None
    radius: float | None = None
    tangent: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=np.float64)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ShapeError(f"center must be 3 finite numbers, not {self.center!r}")
        n = unit(self.normal, "normal")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "normal", n)
        tangent = project_tangent(n[None], unit(self.tangent, "tangent"))[0]
        object.__setattr__(self, "tangent", tangent)
        if self.size is not None and self.radius is not None:
            raise ShapeError("give a plane either size = [w, h] or radius, not both")
        if self.size is not None and (len(self.size) != 2 or not all(x > 0 for x in self.size)):
            raise ShapeError(f"size must be two numbers > 0, not {self.size!r}")
        if self.radius is not None and not self.radius > 0:
            raise ShapeError(f"radius must be > 0, not {self.radius!r}")

    @property
    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        return self.tangent, np.cross(self.normal, self.tangent)

    def z_range(self) -> tuple[float, float]:
        """The smallest and largest ``z`` of the surface (``-inf``/``inf`` if unbounded)."""
        u, v = self.axes
        if self.size is not None:
            ext = abs(u[2]) * self.size[0] / 2 + abs(v[2]) * self.size[1] / 2
        elif self.radius is not None:
            ext = self.radius * math.hypot(u[2], v[2])
        else:
            ext = 0.0 if abs(self.normal[2]) == 1.0 else math.inf
        return self.center[2] - ext, self.center[2] + ext

    def intersect(self, origins, dirs, t_min: float = 0.0, t_max: float = np.inf):
        o, d = _rays(origins, dirs)
        t, nrm, mat = _result(len(d))
        dn = d @ self.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = ((self.center - o) @ self.normal) / dn
        ok = (dn != 0) & (tt > t_min) & (tt <= t_max)
        rel = o + tt[:, None] * d - self.center
        u, v = self.axes
        if self.size is not None:
            ok &= (np.abs(rel @ u) <= self.size[0] / 2) & (np.abs(rel @ v) <= self.size[1] / 2)
        elif self.radius is not None:
            ok &= (rel @ u) ** 2 + (rel @ v) ** 2 <= self.radius**2
        t[ok] = tt[ok]
        nrm[ok] = self.normal
        mat[ok] = self.material
        return t, nrm, mat


# --------------------------------------------------------------------------- sphere
@dataclass(frozen=True, eq=False)
class Sphere:
    """A sphere of ``radius`` about ``center`` (outward normals)."""

    center: np.ndarray
    radius: float
    material: int
    tangent: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=np.float64)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ShapeError(f"center must be 3 finite numbers, not {self.center!r}")
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ShapeError(f"radius must be > 0, not {self.radius!r}")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "tangent", unit(self.tangent, "tangent"))

    def z_range(self) -> tuple[float, float]:
        return self.center[2] - self.radius, self.center[2] + self.radius

    def intersect(self, origins, dirs, t_min: float = 0.0, t_max: float = np.inf):
        o, d = _rays(origins, dirs)
        t, nrm, mat = _result(len(d))
        oc = o - self.center
        b = np.einsum("ij,ij->i", oc, d)
        # Distance of the chord from the centre, computed without b^2 - c cancellation.
        perp = oc - b[:, None] * d
        q2 = np.einsum("ij,ij->i", perp, perp)
        r = self.radius
        disc = (r - np.sqrt(q2)) * (r + np.sqrt(q2))
        ok = disc >= 0
        h = np.sqrt(np.where(ok, disc, 0.0))
        near, far = -b - h, -b + h
        tt = np.where(near > t_min, near, far)
        ok &= (tt > t_min) & (tt <= t_max)
        # One Newton step on |o + t d - c|^2 = r^2 polishes t to rounding.
        p = oc + tt[:, None] * d
        with np.errstate(invalid="ignore", divide="ignore"):
            dt = (np.einsum("ij,ij->i", p, p) - r * r) / (2 * np.einsum("ij,ij->i", p, d))
        tt = np.where(ok & np.isfinite(dt), tt - dt, tt)
        p = oc[ok] + tt[ok, None] * d[ok]
        t[ok] = tt[ok]
        nrm[ok] = p / np.linalg.norm(p, axis=1, keepdims=True)
        mat[ok] = self.material
        return t, nrm, mat


def project_tangent(normals: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Unit tangents ``(N, 3)``: ``direction`` projected onto each normal's plane, falling back
    to world ``y`` then ``x`` where ``direction`` is (almost) parallel to the normal."""
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    out = np.zeros_like(n)
    todo = np.ones(len(n), bool)
    for axis in (direction, np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])):
        t = axis - (n @ axis)[:, None] * n
        norm = np.linalg.norm(t, axis=1)
        good = todo & (norm > 1e-6)
        out[good] = t[good] / norm[good, None]
        todo &= ~good
    return out


# --------------------------------------------------------------------------- mesh
MT_CHUNK = 1 << 18  # rays x triangles per Möller–Trumbore block (a few MB per temporary)


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh: ``vertices`` float64 ``(V, 3)``, ``faces`` int ``(F, 3)``.

    ``normals`` float64 ``(Vn, 3)`` with ``normal_faces`` int ``(F, 3)`` give smooth
    normals (barycentric interpolation); without them each triangle's geometric normal
    ``(v1 - v0) x (v2 - v0)`` (counter-clockwise winding = outward) is used.
    """

    vertices: np.ndarray
    faces: np.ndarray
    material: int
    normals: np.ndarray | None = None
    normal_faces: np.ndarray | None = None
    tangent: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=np.float64)
        f = np.asarray(self.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3 or not np.all(np.isfinite(v)):
            raise ShapeError(f"mesh needs at least 3 finite vertices, not an array of shape "
                             f"{v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or f.min() < 0 or f.max() >= len(v):
            raise ShapeError(f"mesh faces must index its {len(v)} vertices")
        area = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
        if np.any(area == 0):
            raise ShapeError(f"mesh has {int(np.sum(area == 0))} degenerate (zero-area) triangles")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        object.__setattr__(self, "tangent", unit(self.tangent, "tangent"))
        if (self.normals is None) != (self.normal_faces is None):
            raise ShapeError("mesh normals and normal_faces go together")
        if self.normals is not None:
            n = np.asarray(self.normals, dtype=np.float64)
            nf = np.asarray(self.normal_faces, dtype=np.int64)
            if nf.shape != f.shape or nf.min() < 0 or nf.max() >= len(n):
                raise ShapeError("mesh normal indices must match the faces and index the normals")
            norm = np.linalg.norm(n, axis=1, keepdims=True)
            if np.any(norm == 0) or not np.all(np.isfinite(n)):
                raise ShapeError("mesh vertex normals must be finite and non-zero")
            object.__setattr__(self, "normals", n / norm)
            object.__setattr__(self, "normal_faces", nf)

    def z_range(self) -> tuple[float, float]:
        return float(self.vertices[:, 2].min()), float(self.vertices[:, 2].max())

    def intersect(self, origins, dirs, t_min: float = 0.0, t_max: float = np.inf):
        o, d = _rays(origins, dirs)
        t, nrm, mat = _result(len(d))
        t0, t1 = slab(o, d, self.vertices.min(axis=0), self.vertices.max(axis=0))
        cand = np.nonzero((t0 <= t1) & (t1 > t_min) & (t0 <= t_max))[0]
        if cand.size == 0:
            return t, nrm, mat
        v0, v1, v2 = (self.vertices[self.faces[:, k]] for k in range(3))
        e1, e2 = v1 - v0, v2 - v0
        best_t = np.full(cand.size, np.inf)
        best_f = np.zeros(cand.size, np.int64)
        step = max(1, MT_CHUNK // len(self.faces))
        for s in range(0, cand.size, step):
            rows = cand[s:s + step]
            tt = _moller_trumbore(o[rows], d[rows], v0, e1, e2, t_min, t_max)
            k = np.argmin(tt, axis=1)
            best_t[s:s + step] = tt[np.arange(len(rows)), k]
            best_f[s:s + step] = k
        hit = np.isfinite(best_t)
        rows, fid = cand[hit], best_f[hit]
        ng = np.cross(e1[fid], e2[fid])
        oo, dd = o[rows], d[rows]
        # Re-solve t on the chosen triangle's plane (more accurate than the MT quotient).
        tt = np.einsum("ij,ij->i", v0[fid] - oo, ng) / np.einsum("ij,ij->i", dd, ng)
        t[rows] = tt
        mat[rows] = self.material
        if self.normals is None:
            nrm[rows] = ng / np.linalg.norm(ng, axis=1, keepdims=True)
        else:
            p = oo + tt[:, None] * dd
            b1, b2 = _barycentric(p - v0[fid], e1[fid], e2[fid])
            nf = self.normal_faces[fid]
            vn = self.normals
            n = ((1 - b1 - b2)[:, None] * vn[nf[:, 0]] + b1[:, None] * vn[nf[:, 1]]
                 + b2[:, None] * vn[nf[:, 2]])
            nrm[rows] = n / np.linalg.norm(n, axis=1, keepdims=True)
        return t, nrm, mat


def _moller_trumbore(o, d, v0, e1, e2, t_min, t_max) -> np.ndarray:
    """Ray parameters ``(n, T)`` of n rays against T triangles (``inf`` where missed)."""
    pvec = np.cross(d[:, None, :], e2[None])
    det = np.einsum("tk,ntk->nt", e1, pvec)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        tvec = o[:, None, :] - v0[None]
        u = np.einsum("ntk,ntk->nt", tvec, pvec) * inv
        qvec = np.cross(tvec, e1[None])
        v = np.einsum("nk,ntk->nt", d, qvec) * inv
        t = np.einsum("tk,ntk->nt", e2, qvec) * inv
        ok = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > t_min) & (t <= t_max)
    return np.where(ok, t, np.inf)


def _barycentric(p, e1, e2) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric ``(b1, b2)`` of in-plane offsets ``p = b1 e1 + b2 e2`` (rows)."""
    d11 = np.einsum("ij,ij->i", e1, e1)
    d12 = np.einsum("ij,ij->i", e1, e2)
    d22 = np.einsum("ij,ij->i", e2, e2)
    p1 = np.einsum("ij,ij->i", p, e1)
    p2 = np.einsum("ij,ij->i", p, e2)
    den = d11 * d22 - d12 * d12
    return (d22 * p1 - d12 * p2) / den, (d11 * p2 - d12 * p1) / den


MAX_OBJ_COORDINATE = 1e6  # scene units


def read_obj(path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Read an OBJ file: ``(vertices (V,3), faces (F,3), normals (Vn,3) | None,
    normal_faces (F,3) | None)``. Polygons are fan-triangulated; ``v``, ``v/vt``,
    ``v/vt/vn``, ``v//vn`` and negative (relative) indices are accepted."""
    verts, norms, faces, nfaces = [], [], [], []
    try:
        lines = open(path, encoding="utf-8").read().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ShapeError(f"cannot read mesh {path}: {exc}") from None
    for lineno, line in enumerate(lines, 1):
        parts = line.split("#", 1)[0].split()
        if not parts:
            continue
        try:
            if parts[0] in ("v", "vn"):
                xyz = [parse_number(x, "coordinate", -MAX_OBJ_COORDINATE, MAX_OBJ_COORDINATE)
                       for x in parts[1:4]]
                if len(xyz) != 3:
                    raise ValueError("needs x y z")
                (verts if parts[0] == "v" else norms).append(xyz)
            elif parts[0] == "f":
                refs = [p.split("/") for p in parts[1:]]
                vi = [_obj_index(r[0], len(verts)) for r in refs]
                ni = [_obj_index(r[2], len(norms)) if len(r) > 2 and r[2] else None for r in refs]
                for k in range(1, len(vi) - 1):
                    faces.append([vi[0], vi[k], vi[k + 1]])
                    nfaces.append([ni[0], ni[k], ni[k + 1]])
        except (ValueError, IndexError):  # NumberError is a ValueError too
            raise ShapeError(f"{path}:{lineno}: cannot read OBJ line {line.strip()[:60]!r} "
                             f"('v'/'vn' need 3 numbers in [-1e6, 1e6], 'f' valid indices)") from None
    if not faces:
        raise ShapeError(f"{path}: no faces (an OBJ mesh needs 'v' and 'f' lines)")
    v, f = np.array(verts, np.float64), np.array(faces, np.int64)
    if all(x is not None for row in nfaces for x in row):
        return v, f, np.array(norms, np.float64), np.array(nfaces, np.int64)
    return v, f, None, None


def _obj_index(token: str, count: int) -> int:
    i = int(token)
    return i - 1 if i > 0 else count + i
