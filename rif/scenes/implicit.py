"""Implicit shapes: height fields (array or procedural relief) and Gaussian blobs.

Both are ray cast exactly with :func:`rif.scenes.shapes.first_crossing` (curvature-guarded
march + bisection to 1e-12 in ``t``); their normals are analytic.

Height field: ``z = z_base + scale * h(x - cx, y - cy)`` over a rectangle ``size = (w, h)``
or a disc of ``radius`` centred on ``(cx, cy)``. ``h`` is an :class:`ArrayRelief`
(a ``(ny, nx)`` array spanning the footprint's bounding rectangle corner to corner,
row ``j`` along ``y``, column ``i`` along ``x``, Catmull–Rom bicubic: C1, through the
samples) or a :class:`ProceduralRelief` (a sum of Gaussian bumps, smooth rings and
cosine waves). The outward normal faces the camera side: ``normalize(s h_x, s h_y, -1)``.

Blob: ``F(p) = sum_i w_i exp(-|p - c_i|^2 / s_i^2) - threshold``; the surface is ``F = 0``,
``F > 0`` inside, outward normal ``-grad F / |grad F|``. Merging balls leave smooth
concave necks, so a blob is the stand-in for a smooth non-convex object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from rif.scenes.shapes import ShapeError, first_crossing, slab, unit

MIN_STEP_FRACTION = 1e-4  # march step floor, as a fraction of the shape's smallest feature
BOX_PAD = 1e-9  # relative padding of bounding boxes: rays enter strictly outside the surface
# Catmull-Rom constants (max over t in [0, 1]), for bounds from sample differences:
CR_WEIGHTS = 1.25  # sum_k |w_k(t)| (at t = 1/2): value overshoot
CR_SLOPE = 1.5  # p'(t) = sum c_k(t) (first differences), sum |c_k| <= 1.5 (at t = 1/2)
CR_CURVE = 3.0  # p''(t) = (2 - 3t) D2_1 + (3t - 1) D2_2 (second differences): <= 3 (t = 0, 1)


def _catmull_rom(t: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Weights and their derivatives for the 4 samples around ``t`` in [0, 1]."""
    t2, t3 = t * t, t * t * t
    w = [0.5 * (-t + 2 * t2 - t3), 0.5 * (2 - 5 * t2 + 3 * t3),
         0.5 * (t + 4 * t2 - 3 * t3), 0.5 * (t3 - t2)]
    dw = [0.5 * (-1 + 4 * t - 3 * t2), 0.5 * (-10 * t + 9 * t2),
          0.5 * (1 + 8 * t - 9 * t2), 0.5 * (3 * t2 - 2 * t)]
    return w, dw


@dataclass(frozen=True, eq=False)
class ArrayRelief:
    """A sampled relief ``data`` float64 ``(ny, nx)`` over ``[-w/2, w/2] x [-h/2, h/2]``
    (``extent = (w, h)``), interpolated with Catmull–Rom bicubics (edges replicated)."""

    data: np.ndarray
    extent: tuple[float, float]

    def __post_init__(self) -> None:
        a = np.asarray(self.data)
        if a.dtype.kind not in "iuf" or a.dtype.kind == "b":
            raise ShapeError(f"a height map must hold numbers, not {a.dtype}")
        a = a.astype(np.float64)
        if a.ndim != 2 or min(a.shape) < 2 or not np.all(np.isfinite(a)):
            raise ShapeError(f"a height map must be a finite 2-D array of at least 2x2, "
                             f"not {a.shape}")
        object.__setattr__(self, "data", a)

    @property
    def spacing(self) -> tuple[float, float]:
        ny, nx = self.data.shape
        return self.extent[0] / (nx - 1), self.extent[1] / (ny - 1)

    @property
    def feature(self) -> float:
        return min(self.spacing)

    def bounds(self) -> tuple[float, float]:
        """Bounds of the interpolant: ``|h - m| <= CR_WEIGHTS^2 * max |p - m|``."""
        lo, hi = float(self.data.min()), float(self.data.max())
        m, half = (lo + hi) / 2, (hi - lo) / 2 * CR_WEIGHTS**2
        return m - half, m + half

    def curvature_bound(self) -> float:
        """An upper bound of ``|u^T H u|`` over unit ``u`` (H the Hessian of the interpolant):
        ``max(|h_xx|, |h_yy|) + |h_xy|`` from second and mixed differences of the
        edge-replicated samples times the Catmull-Rom constants (piecewise; C1 across cells)."""
        dx, dy = self.spacing
        p = np.pad(self.data, 2, mode="edge")
        hxx = CR_WEIGHTS * CR_CURVE * np.abs(np.diff(p, 2, axis=1)).max() / dx**2
        hyy = CR_WEIGHTS * CR_CURVE * np.abs(np.diff(p, 2, axis=0)).max() / dy**2
        hxy = CR_SLOPE**2 * np.abs(np.diff(np.diff(p, axis=0), axis=1)).max() / (dx * dy)
        return float(max(hxx, hyy) + hxy)

    def eval(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(h, dh/dx, dh/dy)`` at local points, each shaped like ``x``."""
        ny, nx = self.data.shape
        dx, dy = self.spacing
        fx = np.clip((x + self.extent[0] / 2) / dx, 0, nx - 1)
        fy = np.clip((y + self.extent[1] / 2) / dy, 0, ny - 1)
        ix = np.minimum(np.floor(fx).astype(np.int64), nx - 2)
        iy = np.minimum(np.floor(fy).astype(np.int64), ny - 2)
        wx, dwx = _catmull_rom(fx - ix)
        wy, dwy = _catmull_rom(fy - iy)
        h = np.zeros_like(fx)
        hx = np.zeros_like(fx)
        hy = np.zeros_like(fx)
        for b in range(4):
            rows = np.clip(iy + b - 1, 0, ny - 1)
            for a in range(4):
                p = self.data[rows, np.clip(ix + a - 1, 0, nx - 1)]
                h += wy[b] * wx[a] * p
                hx += wy[b] * dwx[a] * p
                hy += dwy[b] * wx[a] * p
        return h, hx / dx, hy / dy


@dataclass(frozen=True, eq=False)
class ProceduralRelief:
    """A sum of analytic terms in local coordinates. Each term is a dict:

    - ``{type="gauss", center=[x, y], sigma=s, amp=a}``: ``a exp(-rho^2 / s^2)``;
    - ``{type="ring", center=[x, y], radius=r0, width=w, amp=a}``: ``a exp(-u^2)`` with
      ``u = (rho^2 - r0^2) / (2 r0 w)`` (a ring of half-width about ``w``, smooth at the centre);
    - ``{type="waves", k=[kx, ky], amp=a, phase=p}``: ``a cos(kx x + ky y + p)``.
    """

    terms: tuple[dict, ...]

    def __post_init__(self) -> None:
        if not self.terms:
            raise ShapeError("a procedural relief needs at least one term")
        for i, t in enumerate(self.terms):
            kind = t.get("type")
            if kind not in _TERM_KEYS:
                raise ShapeError(f"relief[{i}].type must be one of {sorted(_TERM_KEYS)}, "
                                 f"not {kind!r}")
            for key in _TERM_KEYS[kind]:
                if key not in t:
                    raise ShapeError(f"relief[{i}] ({kind}) needs '{key}'")
            for key in ("sigma", "radius", "width"):
                if key in t and not t[key] > 0:
                    raise ShapeError(f"relief[{i}].{key} must be > 0, not {t[key]!r}")

    @property
    def feature(self) -> float:
        sizes = []
        for t in self.terms:
            if t["type"] == "gauss":
                sizes.append(t["sigma"])
            elif t["type"] == "ring":
                sizes.append(t["width"])
            else:
                sizes.append(2 * math.pi / max(math.hypot(*t["k"]), 1e-300))
        return min(sizes)

    def bounds(self) -> tuple[float, float]:
        lo = hi = 0.0
        for t in self.terms:
            a = t["amp"]
            if t["type"] == "waves":
                lo, hi = lo - abs(a), hi + abs(a)
            else:
                lo, hi = lo + min(0.0, a), hi + max(0.0, a)
        return lo, hi

    def curvature_bound(self) -> float:
        """An upper bound of the second derivative of ``h`` along any unit direction."""
        total = 0.0
        for t in self.terms:
            a = abs(t["amp"])
            if t["type"] == "gauss":
                total += a * 2 / t["sigma"] ** 2  # |d2/dx2 exp(-x^2/s^2)| <= 2/s^2 (at 0)
            elif t["type"] == "waves":
                total += a * (t["k"][0] ** 2 + t["k"][1] ** 2)
            else:
                total += a * _ring_curvature(t["radius"], t["width"])
        return total

    def eval(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        h = np.zeros_like(x, dtype=np.float64)
        hx = np.zeros_like(h)
        hy = np.zeros_like(h)
        for t in self.terms:
            a = t["amp"]
            if t["type"] == "waves":
                kx, ky = t["k"]
                ph = kx * x + ky * y + t.get("phase", 0.0)
                h += a * np.cos(ph)
                hx -= a * kx * np.sin(ph)
                hy -= a * ky * np.sin(ph)
                continue
            rx, ry = x - t["center"][0], y - t["center"][1]
            rho2 = rx * rx + ry * ry
            if t["type"] == "gauss":
                s2 = t["sigma"] ** 2
                g = a * np.exp(-rho2 / s2)
                h += g
                hx -= 2 * g * rx / s2
                hy -= 2 * g * ry / s2
            else:
                r0, w = t["radius"], t["width"]
                u = (rho2 - r0 * r0) / (2 * r0 * w)
                g = a * np.exp(-u * u)
                h += g
                hx -= 2 * g * u * rx / (r0 * w)
                hy -= 2 * g * u * ry / (r0 * w)
        return h, hx, hy


_TERM_KEYS = {"gauss": ("center", "sigma", "amp"), "ring": ("center", "radius", "width", "amp"),
              "waves": ("k", "amp")}


def _ring_curvature(r0: float, w: float) -> float:
    """Bound of ``|h''| / |a|`` along any line for the ring term ``phi(q)``, ``q = rho^2``:
    ``h'' = phi''(q) (2 r.u)^2 + 2 phi'(q) <= 4 q |phi''| + 2 |phi'|``, maximised over
    ``q`` by dense sampling of ``u = c (q - r0^2)``, ``c = 1 / (2 r0 w)``, plus 1 %."""
    c = 1.0 / (2 * r0 * w)
    u = np.linspace(-c * r0 * r0, 8.0, 200_001)
    q = r0 * r0 + u / c
    e = np.exp(-u * u)
    return float(np.max(4 * q * c * c * np.abs(4 * u * u - 2) * e + 4 * np.abs(u) * c * e)) * 1.01


@dataclass(frozen=True, eq=False)
class HeightField:
    """``z = z_base + scale * relief(x - cx, y - cy)`` over a rectangle or a disc.

    ``material2`` (optional) replaces ``material`` where ``relief >= level2`` (before
    ``scale``), so a relief can carry two materials (raised motif vs. field).
    """

    relief: ArrayRelief | ProceduralRelief
    z_base: float
    material: int
    center: tuple[float, float] = (0.0, 0.0)
    size: tuple[float, float] | None = None
    radius: float | None = None
    scale: float = 1.0
    material2: int | None = None
    level2: float = 0.5
    tangent: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))

    def __post_init__(self) -> None:
        if (self.size is None) == (self.radius is None):
            raise ShapeError("a height field needs exactly one of size = [w, h] or radius")
        if self.size is not None and (len(self.size) != 2 or not all(v > 0 for v in self.size)):
            raise ShapeError(f"size must be two numbers > 0, not {self.size!r}")
        if self.radius is not None and not self.radius > 0:
            raise ShapeError(f"radius must be > 0, not {self.radius!r}")
        if not (math.isfinite(self.z_base) and math.isfinite(self.scale)):
            raise ShapeError(f"z_base and scale must be finite, not {self.z_base}, {self.scale}")
        object.__setattr__(self, "tangent", unit(self.tangent, "tangent"))

    @property
    def half_extent(self) -> tuple[float, float]:
        if self.size is not None:
            return self.size[0] / 2, self.size[1] / 2
        return self.radius, self.radius

    def z_range(self) -> tuple[float, float]:
        """Bounds of the surface's ``z`` (from the relief's bounds; not tight)."""
        lo, hi = (self.scale * b for b in self.relief.bounds())
        return self.z_base + min(lo, hi), self.z_base + max(lo, hi)

    def surface(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(z, dz/dx, dz/dy)`` of the surface at world ``(x, y)``."""
        h, hx, hy = self.relief.eval(x - self.center[0], y - self.center[1])
        return self.z_base + self.scale * h, self.scale * hx, self.scale * hy

    def intersect(self, origins, dirs, t_min: float = 0.0, t_max: float = np.inf):
        d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
        o = np.broadcast_to(np.asarray(origins, dtype=np.float64), d.shape)
        n = len(d)
        t_out, nrm, mat = np.full(n, np.inf), np.zeros((n, 3)), np.full(n, -1, np.int16)
        zlo, zhi = self.z_range()
        pad = BOX_PAD * (1 + max(abs(zlo), abs(zhi)))
        hx, hy = self.half_extent
        cx, cy = self.center
        lo = np.array([cx - hx, cy - hy, zlo - pad])
        t0, t1 = slab(o, d, lo, np.array([cx + hx, cy + hy, zhi + pad]))
        if self.radius is not None:
            c0, c1 = _cylinder(o, d, cx, cy, self.radius)
            t0, t1 = np.maximum(t0, c0), np.minimum(t1, c1)
        t0, t1 = np.maximum(t0, t_min), np.minimum(t1, t_max)
        curv = abs(self.scale) * self.relief.curvature_bound() * (d[:, 0] ** 2 + d[:, 1] ** 2)

        def f(idx, t):
            dd = d[idx]
            p = o[idx] + t[:, None] * dd
            z, zx, zy = self.surface(p[:, 0], p[:, 1])
            return p[:, 2] - z, dd[:, 2] - zx * dd[:, 0] - zy * dd[:, 1]

        t = first_crossing(f, t0, t1, curv, MIN_STEP_FRACTION * self.relief.feature)
        hit = np.isfinite(t)
        p = o[hit] + t[hit, None] * d[hit]
        _, zx, zy = self.surface(p[:, 0], p[:, 1])
        g = np.stack([zx, zy, -np.ones_like(zx)], axis=1)
        t_out[hit] = t[hit]
        nrm[hit] = g / np.linalg.norm(g, axis=1, keepdims=True)
        mat[hit] = self.material
        if self.material2 is not None:
            h = self.relief.eval(p[:, 0] - cx, p[:, 1] - cy)[0]
            mat[np.nonzero(hit)[0][h >= self.level2]] = self.material2
        return t_out, nrm, mat


def _cylinder(o, d, cx, cy, r) -> tuple[np.ndarray, np.ndarray]:
    """Parameter interval of rays inside the infinite z-aligned cylinder of radius ``r``."""
    ox, oy = o[:, 0] - cx, o[:, 1] - cy
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = ox * d[:, 0] + oy * d[:, 1]
    c = ox * ox + oy * oy - r * r
    disc = b * b - a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.sqrt(np.maximum(disc, 0))
        t0 = np.where(a > 0, (-b - s) / a, np.where(c <= 0, -np.inf, np.inf))
        t1 = np.where(a > 0, (-b + s) / a, np.where(c <= 0, np.inf, -np.inf))
    miss = (a > 0) & (disc < 0)
    return np.where(miss, np.inf, t0), np.where(miss, -np.inf, t1)


# --------------------------------------------------------------------------- blob
@dataclass(frozen=True, eq=False)
class Blob:
    """Gaussian metaballs: ``balls`` float64 ``(B, 5)`` rows ``[cx, cy, cz, s, w]``."""

    balls: np.ndarray
    threshold: float
    material: int
    tangent: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))

    def __post_init__(self) -> None:
        b = np.asarray(self.balls, dtype=np.float64)
        if b.ndim != 2 or b.shape[1] != 5 or len(b) == 0 or not np.all(np.isfinite(b)):
            raise ShapeError(f"blob balls must be rows [cx, cy, cz, sigma, weight], "
                             f"not shape {b.shape}")
        if np.any(b[:, 3] <= 0):
            raise ShapeError(f"blob ball sigmas must be > 0, not {b[:, 3].tolist()}")
        if not self.threshold > 0:
            raise ShapeError(f"blob threshold must be > 0, not {self.threshold!r}")
        pos = b[:, 4] > 0
        if pos.sum() == 0 or not np.any(b[pos, 4] * pos.sum() > self.threshold):
            raise ShapeError("blob is empty: no ball's weight reaches the threshold")
        object.__setattr__(self, "balls", b)
        object.__setattr__(self, "tangent", unit(self.tangent, "tangent"))

    def shifted(self, dz: float) -> Blob:
        """The same blob moved by ``dz`` along ``z``."""
        b = self.balls.copy()
        b[:, 2] += dz
        out = replace(self, balls=b)
        if "_nearest" in self.__dict__:  # the nearest point moves with the blob
            out.__dict__["_nearest"] = self._nearest + np.array([0.0, 0.0, dz])
        return out

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """A box holding the surface: ``F >= 0`` needs some ``w_i g_i >= T / n_pos``."""
        b = self.balls[self.balls[:, 4] > 0]
        ratio = len(b) * b[:, 4] / self.threshold
        rad = np.where(ratio > 1, b[:, 3] * np.sqrt(np.log(np.maximum(ratio, 1))), 0.0)
        keep = rad > 0
        lo = (b[keep, :3] - rad[keep, None]).min(axis=0)
        hi = (b[keep, :3] + rad[keep, None]).max(axis=0)
        pad = BOX_PAD * (1 + np.abs(np.concatenate([lo, hi])).max())
        return lo - pad, hi + pad

    def value(self, p: np.ndarray) -> np.ndarray:
        """``F`` at points ``(..., 3)``."""
        r = p[..., None, :] - self.balls[:, :3]
        g = self.balls[:, 4] * np.exp(-np.sum(r * r, axis=-1) / self.balls[:, 3] ** 2)
        return g.sum(axis=-1) - self.threshold

    def gradient(self, p: np.ndarray) -> np.ndarray:
        """``grad F`` at points ``(..., 3)``."""
        s2 = self.balls[:, 3] ** 2
        r = p[..., None, :] - self.balls[:, :3]
        g = self.balls[:, 4] * np.exp(-np.sum(r * r, axis=-1) / s2)
        return np.sum((-2 * g / s2)[..., None] * r, axis=-2)

    def hessian(self, p: np.ndarray) -> np.ndarray:
        """Hessian of ``F`` at one point ``(3,)``: ``(3, 3)``."""
        s2 = self.balls[:, 3] ** 2
        r = p - self.balls[:, :3]
        g = self.balls[:, 4] * np.exp(-np.sum(r * r, axis=-1) / s2)
        outer = np.einsum("b,bi,bj->ij", 4 * g / s2**2, r, r)
        return outer - np.eye(3) * np.sum(2 * g / s2)

    @cached_property
    def _nearest(self) -> np.ndarray:
        return self.nearest_point()

    def z_range(self) -> tuple[float, float]:
        """``(z of the nearest point, top of the bounding box)``."""
        return float(self._nearest[2]), float(self.box()[1][2])

    def intersect(self, origins, dirs, t_min: float = 0.0, t_max: float = np.inf):
        d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
        o = np.broadcast_to(np.asarray(origins, dtype=np.float64), d.shape)
        n = len(d)
        t_out, nrm, mat = np.full(n, np.inf), np.zeros((n, 3)), np.full(n, -1, np.int16)
        lo, hi = self.box()
        t0, t1 = slab(o, d, lo, hi)
        t0, t1 = np.maximum(t0, t_min), np.minimum(t1, t_max)
        # |d2 g_i/dt2| <= 2/s^2 exp(-rho_i^2/s^2), rho_i the distance of ball i to the ray's line.
        oc = self.balls[None, :, :3] - o[:, None, :]
        along = np.einsum("nbk,nk->nb", oc, d)
        rho2 = np.maximum(np.einsum("nbk,nbk->nb", oc, oc) - along * along, 0.0)
        s2 = self.balls[:, 3] ** 2
        curv = np.sum(np.abs(self.balls[:, 4]) * 2 / s2 * np.exp(-rho2 / s2), axis=1)

        def f(idx, t):
            p = o[idx] + t[:, None] * d[idx]
            return self.value(p), np.einsum("ij,ij->i", self.gradient(p), d[idx])

        t = first_crossing(f, t0, t1, curv, MIN_STEP_FRACTION * float(self.balls[:, 3].min()))
        hit = np.isfinite(t)
        g = self.gradient(o[hit] + t[hit, None] * d[hit])
        t_out[hit] = t[hit]
        nrm[hit] = -g / np.linalg.norm(g, axis=1, keepdims=True)
        mat[hit] = self.material
        return t_out, nrm, mat

    def nearest_point(self, grid: int = 160) -> np.ndarray:
        """The surface point of smallest ``z``, float64 ``(3,)``, to rounding.

        Vertical rays on a ``grid x grid`` lattice find the start; Newton on
        ``(F, F_x, F_y) = 0`` (the point where the outward normal is ``-z``) polishes it.
        """
        lo, hi = self.box()
        xs, ys = np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid)
        xx, yy = np.meshgrid(xs, ys)
        o = np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, lo[2] - 1.0)], axis=1)
        t = self.intersect(o, np.array([0.0, 0.0, 1.0]) + np.zeros_like(o))[0]
        if not np.any(np.isfinite(t)):
            raise ShapeError("blob surface not found (is the threshold above every ball?)")
        k = int(np.argmin(t))
        p = o[k] + t[k] * np.array([0.0, 0.0, 1.0])
        start = p.copy()
        for _ in range(50):
            grad = self.gradient(p)
            hess = self.hessian(p)
            jac = np.stack([grad, hess[0], hess[1]])
            step = np.linalg.solve(jac, -np.array([self.value(p), grad[0], grad[1]]))
            p = p + step
            if np.abs(step).max() <= 1e-15 * (1 + np.abs(p).max()):
                break
        cell = max(xs[1] - xs[0], ys[1] - ys[0])
        if np.linalg.norm(p - start) > 4 * cell or self.gradient(p)[2] <= 0:
            raise ShapeError("blob nearest point: Newton left the starting cell; use a finer grid")
        return p
