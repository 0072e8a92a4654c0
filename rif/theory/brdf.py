"""BRDF models with values and analytic first and second derivatives (paper Sec. 4.1, 4.3).

Frame and arguments (docs/design.md §1): ``l`` and ``v`` are ``(..., 3)`` arrays in the local
frame ``(t, b, n)`` (tangent, bitangent, normal); ``l`` points towards the light, ``v``
towards the camera. ``grad`` and ``hess`` are derivatives with respect to the three
components of ``l`` taken as independent variables: each formula below is evaluated as
written for any 3-vector ``l``, nothing is renormalised unless the formula says so.
Along any curve on the unit sphere the chain rule therefore gives the exact total
derivative, whichever extension off the sphere a model uses.

Numerics, common to every model:

- Work is done in float64; results come back in the inputs' floating dtype (float32 in,
  float32 out; integers give float64). Leading dimensions broadcast.
- No horizon clamping: the caller sets the exposure to 0 where ``N·L <= 0`` or
  ``N·V <= 0``. The only clamps are the models' own ``max(0, .)`` (Lafortune and
  Blinn-Phong lobes, Oren-Nayar's azimuth term) and the guards listed per model.
- Powers ``x**k``, ``k x**(k-1)``, ``k(k-1) x**(k-2)`` are ``exp((k-m) log x)`` on
  ``x > 0`` and exactly 0 for ``x <= 0``: no negative base meets a fractional power.
  For ``1 < k < 2`` the true second derivative ``k(k-1) x**(k-2)`` is unbounded as
  ``x -> 0+``; ``hess`` evaluates it at ``max(x, HESS_X_MIN)`` (exact for
  ``x >= 1e-12``, finite below). At ``x = 0`` itself the derivatives are the one-sided
  values from the zero side (0).
- A value whose true magnitude exceeds the output dtype's range saturates at that
  dtype's largest finite number (a Lafortune lobe term in float64 at
  ``max / (lobes + 1)``, so that sums stay finite): nothing returns inf or NaN.
  Representable values are not lost to intermediate overflow (Lafortune products go
  through the log domain when they could overflow). Underflow to 0 is silent.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import MISSING, dataclass, fields
from typing import Any, ClassVar

import numpy as np

from rif.errors import InputError
from rif.numbers import parse_number

__all__ = [
    "BRDF", "GLOSSY", "HESS_X_MIN", "BRDFError", "BlinnPhong", "Lafortune", "Lambert",
    "OrenNayar", "Ward", "brdf_from_dict", "parse_brdf",
]

HESS_X_MIN = 1e-12  # floor of the lobe base in k(k-1) x**(k-2) when 1 < k < 2 (see above)
WARD_Z_MIN = 1e-6  # Ward's specular lobe is 0 where l_z or v_z is below this
ON_COS_MIN = 1e-6  # floor of max(cos theta_l, cos theta_v) in Oren-Nayar's tan(beta)
_R_MIN = 1e-100  # a vector shorter than this has no direction (its terms are 0)
_LOG_MAX = math.log(np.finfo(np.float64).max)
_EZ = np.array([0.0, 0.0, 1.0])
_I3 = np.eye(3)

Arrays = tuple[np.ndarray, np.ndarray, np.ndarray]


class BRDFError(InputError):
    """A BRDF specification or parameter that cannot be used; the message says why."""


# --------------------------------------------------------------------------- numerics


def _prepare(l: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.dtype]:
    """Broadcast ``l`` and ``v`` to one ``(..., 3)`` float64 shape; return the output dtype."""
    l, v = np.asarray(l), np.asarray(v)
    if l.shape[-1:] != (3,) or v.shape[-1:] != (3,):
        raise ValueError(f"l and v must have shape (..., 3), not {l.shape} and {v.shape}")
    dtype = np.result_type(l, v)
    if not np.issubdtype(dtype, np.floating):
        dtype = np.dtype(np.float64)
    shape = (*np.broadcast_shapes(l.shape[:-1], v.shape[:-1]), 3)
    l64 = np.broadcast_to(l.astype(np.float64, copy=False), shape)
    v64 = np.broadcast_to(v.astype(np.float64, copy=False), shape)
    return l64, v64, dtype


def _cast(a: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """``a`` (float64) in ``dtype``, saturated at the dtype's largest finite value."""
    if dtype != np.float64:
        big = float(np.finfo(dtype).max)
        a = np.clip(a, -big, big).astype(dtype)
    return np.asarray(a)


def _capexp(a: np.ndarray, cap: float = _LOG_MAX) -> np.ndarray:
    """``exp(min(a, cap))``: saturates instead of overflowing; ``a = -inf`` gives 0."""
    return np.exp(np.minimum(a, cap))


def _log_powers(x: np.ndarray, k: float, order: int) -> list[np.ndarray]:
    """Logs of ``x**k``, ``k x**(k-1)``, ``k(k-1) x**(k-2)`` (up to ``order``).

    ``-inf`` where ``x <= 0`` (the lobe is off) or where the coefficient is 0 (``k = 1``).
    The third uses ``max(x, HESS_X_MIN)`` when ``k < 2`` (module docstring).
    """
    pos = x > 0
    logx = np.log(np.where(pos, x, 1.0))
    out = []
    for m in range(order + 1):
        coef = math.prod(k - j for j in range(m))
        if coef <= 0:
            out.append(np.full(np.shape(x), -np.inf))
            continue
        lx = logx
        if m == 2 and k < 2:
            lx = np.log(np.where(pos, np.maximum(x, HESS_X_MIN), 1.0))
        out.append(np.where(pos, math.log(coef) + (k - m) * lx, -np.inf))
    return out


def _normalised_dot(p: np.ndarray, c: np.ndarray, order: int) -> Arrays:
    """``a = c·p/|p|`` with its gradient and Hessian in ``p`` (``c`` constant).

    ``grad = (c - a u)/r``, ``hess = -(c u^T + u c^T + a (I - 3 u u^T)) / r^2`` with
    ``r = |p|``, ``u = p/r``. All three are 0 where ``r <= _R_MIN`` (no direction).
    """
    r = np.sqrt(np.sum(p * p, axis=-1))
    ok = r > _R_MIN
    bad = None if ok.all() else ~ok
    rs = r if bad is None else np.where(ok, r, 1.0)
    u = p / rs[..., None]
    a = np.asarray(np.sum(u * c, axis=-1))
    if bad is not None:
        a[bad] = 0.0
    g = h = None
    if order >= 1:
        g = (c - a[..., None] * u) / rs[..., None]
        if bad is not None:
            g[bad] = 0.0
    if order >= 2:
        h = np.broadcast_to(c, u.shape)[..., :, None] * u[..., None, :]
        h += np.swapaxes(h, -1, -2).copy()
        h -= (3.0 * a[..., None, None] * u[..., :, None]) * u[..., None, :]
        h[..., [0, 1, 2], [0, 1, 2]] += a[..., None]
        h *= (-1.0 / (rs * rs))[..., None, None]
        if bad is not None:
            h[bad] = 0.0
    return a, g, h


def _lmax(a: np.ndarray) -> float:
    """Largest entry of ``a`` (``-inf`` for an empty array)."""
    return float(np.max(a, initial=-np.inf))


def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., :, None] * b[..., None, :]


# --------------------------------------------------------------------------- parameters


# The largest magnitude of any BRDF parameter: beyond it values, derivatives and the
# bound search's matrices overflow float64.
MAX_PARAMETER = 1e8  # exponents of 1e7 are used (a peak 0.03 degrees wide)
# The most Lafortune lobes a BRDF may have: the bound search's time grows with the lobe
# count (16 lobes: 13 s for `rif bound --zmin 1.8` on a shared 2-core machine; 300: minutes).
MAX_LOBES = 16


def _num(model: str, what: str, value: Any, lo: float | None = None, strict: bool = False,
         hi: float | None = None) -> float:
    """``value`` as a finite float within bounds, or a BRDFError naming it."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise BRDFError(f"{model}: {what} must be a number, not {value!r}")
    x = float(value)
    if not abs(x) <= MAX_PARAMETER:
        raise BRDFError(f"{model}: {what} must be finite and within [-{MAX_PARAMETER:g}, "
                        f"{MAX_PARAMETER:g}], not {value!r}")
    if lo is not None and (x <= lo if strict else x < lo):
        raise BRDFError(f"{model}: {what} must be {'>' if strict else '>='} {lo:g}, not {x!r}")
    if hi is not None and x > hi:
        raise BRDFError(f"{model}: {what} must be <= {hi:g}, not {x!r}")
    return x


def _fmt(x: float) -> str:
    return repr(float(x))  # shortest string that reads back to the same float


# --------------------------------------------------------------------------- base class


class BRDF(ABC):
    """A BRDF ``rho(l, v)`` with analytic derivatives in ``l``; see the module docstring.

    Concrete models are frozen dataclasses; ``name`` is the model's key in spec strings
    and dictionaries.
    """

    name: ClassVar[str] = ""

    def value(self, l: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``rho``, shape ``(...)``, in the inputs' floating dtype."""
        return self._run(l, v, 0)[0]

    def grad(self, l: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``d rho / d l``, shape ``(..., 3)``."""
        return self._run(l, v, 1)[1]

    def hess(self, l: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``d2 rho / d l2``, shape ``(..., 3, 3)``, symmetric."""
        return self._run(l, v, 2)[2]

    def value_grad_hess(self, l: np.ndarray, v: np.ndarray) -> Arrays:
        """``(value, grad, hess)`` computed with shared work."""
        return tuple(self._run(l, v, 2))

    def _run(self, l: np.ndarray, v: np.ndarray, order: int) -> list[np.ndarray]:
        l64, v64, dtype = _prepare(l, v)
        with np.errstate(under="ignore"):
            out = self._eval(l64, v64, order)
            return [_cast(a, dtype) for a in out]

    @abstractmethod
    def _eval(self, l: np.ndarray, v: np.ndarray, order: int) -> list[np.ndarray]:
        """float64 ``[value, grad, hess][:order + 1]`` for broadcast ``(..., 3)`` inputs."""

    def to_dict(self) -> dict:
        """``{"model": name, **params}``; ``brdf_from_dict`` maps it back."""
        d: dict[str, Any] = {"model": self.name}
        for f in fields(self):  # type: ignore[arg-type]
            x = getattr(self, f.name)
            d[f.name] = [list(lobe) for lobe in x] if f.name == "lobes" else x
        return d

    @abstractmethod
    def spec(self) -> str:
        """The spec string that ``parse_brdf`` maps back to this BRDF."""


def _zeros(l: np.ndarray, order: int, base: np.ndarray) -> list[np.ndarray]:
    out = [base]
    if order >= 1:
        out.append(np.zeros(l.shape))
    if order >= 2:
        out.append(np.zeros((*l.shape, 3)))
    return out


# --------------------------------------------------------------------------- models


@dataclass(frozen=True)
class Lambert(BRDF):
    """A constant BRDF value ``rho`` (not the albedo: ``rho <= 1/pi`` conserves energy)."""

    name: ClassVar[str] = "lambert"
    rho: float = 1.0 / math.pi

    def __post_init__(self) -> None:
        object.__setattr__(self, "rho", _num(self.name, "rho", self.rho, lo=0.0))

    def _eval(self, l, v, order):
        return _zeros(l, order, np.full(l.shape[:-1], self.rho))

    def spec(self) -> str:
        return f"lambert:{_fmt(self.rho)}"


@dataclass(frozen=True)
class Lafortune(BRDF):
    """``rho = diffuse + sum_i max(0, Cx lx vx + Cy ly vy + Cz lz vz) ** k``.

    ``lobes`` is a tuple of ``(Cx, Cy, Cz, k)`` with ``k >= 1``; ``diffuse >= 0`` is a BRDF
    value added everywhere. Per lobe, with ``c = (Cx vx, Cy vy, Cz vz)`` and ``x = c·l``:
    ``grad = k x**(k-1) c``, ``hess = k(k-1) x**(k-2) c c^T`` (x > 0; 0 for x <= 0).
    """

    name: ClassVar[str] = "lafortune"
    lobes: tuple[tuple[float, float, float, float], ...]
    diffuse: float = 0.0

    def __post_init__(self) -> None:
        lobes = self.lobes
        if isinstance(lobes, str | bytes) or not isinstance(lobes, Sequence) or not lobes:
            raise BRDFError(f"lafortune: lobes must be a non-empty list of [CX, CY, CZ, K], "
                            f"not {lobes!r}")
        if len(lobes) > MAX_LOBES:
            raise BRDFError(f"lafortune: at most {MAX_LOBES} lobes are supported (the bound search's "
                            f"time grows with every lobe), not {len(lobes)}")
        out = []
        for i, lobe in enumerate(lobes):
            if isinstance(lobe, str | bytes) or not isinstance(lobe, Sequence) or len(lobe) != 4:
                raise BRDFError(f"lafortune: lobe {i} must be [CX, CY, CZ, K], not {lobe!r}")
            names = ("CX", "CY", "CZ", "exponent K")
            cs = [_num(self.name, f"lobe {i} {w}", x, lo=1.0 if w[0] == "e" else None)
                  for w, x in zip(names, lobe, strict=True)]
            out.append(tuple(cs))
        object.__setattr__(self, "lobes", tuple(out))
        object.__setattr__(self, "diffuse", _num(self.name, "diffuse", self.diffuse, lo=0.0))

    def _eval(self, l, v, order):
        cap = _LOG_MAX - math.log(len(self.lobes) + 1)  # the sum of capped terms stays finite
        out = [np.full(l.shape[:-1], self.diffuse), *_zeros(l, order, None)[1:]]
        for cx, cy, cz, k in self.lobes:
            c = v * np.array([cx, cy, cz])
            logp = _log_powers(np.sum(c * l, axis=-1), k, order)
            out[0] = out[0] + _capexp(logp[0], cap)
            if order == 0:
                continue
            # fast path when no product can overflow; else each entry in the log domain
            logc_max = math.log(max(float(np.max(np.abs(c), initial=0.0)), 1.0))
            fast = [_lmax(logp[j]) + j * logc_max < cap for j in range(1, order + 1)]
            if not all(fast):
                sign = np.sign(c)
                logc = np.log(np.where(c != 0, np.abs(c), 1.0))
                logc = np.where(c != 0, logc, -np.inf)
            if fast[0]:
                out[1] = out[1] + np.exp(logp[1])[..., None] * c
            else:
                out[1] = out[1] + sign * _capexp(logp[1][..., None] + logc, cap)
            if order >= 2 and fast[1]:
                out[2] = out[2] + np.exp(logp[2])[..., None, None] * _outer(c, c)
            elif order >= 2:
                la = logp[2][..., None, None] + logc[..., :, None] + logc[..., None, :]
                out[2] = out[2] + _outer(sign, sign) * _capexp(la, cap)
        return out

    def spec(self) -> str:
        d = f"+d:{_fmt(self.diffuse)}" if self.diffuse else ""
        if self.lobes == GLOSSY.lobes:
            return "glossy" + d
        return "lafortune:" + ";".join(",".join(_fmt(x) for x in lobe) for lobe in self.lobes) + d


@dataclass(frozen=True)
class BlinnPhong(BRDF):
    """``rho = diffuse + ks * max(0, h_z) ** n`` with ``h = (l + v) / |l + v|``.

    No normalisation factor: ``ks`` is the lobe's peak value (at ``h = n``). For an
    energy-normalised lobe fold it in, e.g. ``ks = ks' (n + 2) / (2 pi)``. Reciprocal.
    Where ``|l + v| <= 1e-100`` (``l = -v``) ``h`` has no direction and the lobe is 0.
    """

    name: ClassVar[str] = "blinn"
    ks: float
    n: float
    diffuse: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "ks", _num(self.name, "ks", self.ks, lo=0.0))
        object.__setattr__(self, "n", _num(self.name, "exponent n", self.n, lo=1.0))
        object.__setattr__(self, "diffuse", _num(self.name, "diffuse", self.diffuse, lo=0.0))

    def _eval(self, l, v, order):
        hz, g, h = _normalised_dot(l + v, _EZ, order)
        p = [_capexp(x) for x in _log_powers(hz, self.n, order)]
        out = [self.diffuse + self.ks * p[0]]
        if order >= 1:
            out.append(self.ks * p[1][..., None] * g)
        if order >= 2:
            out.append(self.ks * (p[2][..., None, None] * _outer(g, g) + p[1][..., None, None] * h))
        return out

    def spec(self) -> str:
        d = f"+d:{_fmt(self.diffuse)}" if self.diffuse else ""
        return f"blinn:{_fmt(self.ks)},{_fmt(self.n)}{d}"


@dataclass(frozen=True)
class Ward(BRDF):
    """Anisotropic Ward (1992) with ``h = l + v`` (the exponent is scale-invariant):

    ``rho = rho_d/pi + rho_s exp(-(hx^2/ax^2 + hy^2/ay^2)/hz^2) / (4 pi ax ay sqrt(lz vz))``.

    The specular term is exactly 0 (value, grad, hess) where ``lz < WARD_Z_MIN`` or
    ``vz < WARD_Z_MIN`` (1e-6; below the horizon the exposure is clamped anyway); above
    it is evaluated exactly and is finite. The diffuse term ``rho_d/pi`` holds everywhere.
    """

    name: ClassVar[str] = "ward"
    rho_d: float
    rho_s: float
    alpha_x: float
    alpha_y: float

    def __post_init__(self) -> None:
        for what in ("rho_d", "rho_s"):
            object.__setattr__(self, what, _num(self.name, what, getattr(self, what), lo=0.0))
        for what in ("alpha_x", "alpha_y"):
            x = _num(self.name, what, getattr(self, what), lo=0.0, strict=True)
            object.__setattr__(self, what, x)

    def _eval(self, l, v, order):
        lz, vz = l[..., 2], v[..., 2]
        ok = (lz >= WARD_Z_MIN) & (vz >= WARD_Z_MIN)
        lz, vz = np.where(ok, lz, 1.0), np.where(ok, vz, 1.0)
        sx, sy, sz = l[..., 0] + v[..., 0], l[..., 1] + v[..., 1], lz + vz
        ax2, ay2 = self.alpha_x**2, self.alpha_y**2
        q = sx * sx / ax2 + sy * sy / ay2
        k = self.rho_s / (4.0 * math.pi * self.alpha_x * self.alpha_y)
        spec = np.where(ok, k * np.exp(-q / (sz * sz)) / np.sqrt(lz * vz), 0.0)
        out = [self.rho_d / math.pi + spec]
        if order == 0:
            return out
        # log(spec) = const - q/sz^2 - log(lz)/2: its gradient gf and Hessian hf
        sz2 = sz * sz
        gf = np.stack([-2 * sx / (ax2 * sz2), -2 * sy / (ay2 * sz2),
                       2 * q / (sz2 * sz) - 0.5 / lz], axis=-1)
        out.append(spec[..., None] * gf)
        if order >= 2:
            hf = np.zeros((*l.shape, 3))
            hf[..., 0, 0] = -2 / (ax2 * sz2)
            hf[..., 1, 1] = -2 / (ay2 * sz2)
            hf[..., 0, 2] = hf[..., 2, 0] = 4 * sx / (ax2 * sz2 * sz)
            hf[..., 1, 2] = hf[..., 2, 1] = 4 * sy / (ay2 * sz2 * sz)
            hf[..., 2, 2] = -6 * q / (sz2 * sz2) + 0.5 / (lz * lz)
            out.append(spec[..., None, None] * (_outer(gf, gf) + hf))
        return out

    def spec(self) -> str:
        p = (self.rho_d, self.rho_s, self.alpha_x, self.alpha_y)
        return "ward:" + ",".join(_fmt(x) for x in p)


@dataclass(frozen=True)
class OrenNayar(BRDF):
    """Oren-Nayar (1994) qualitative model; ``rho`` is the albedo, ``sigma`` in DEGREES.

    ``rho_ON = rho/pi (A + B max(0, cos(phi_l - phi_v)) sin(alpha) tan(beta))`` with
    ``A = 1 - 0.5 s^2/(s^2 + 0.33)``, ``B = 0.45 s^2/(s^2 + 0.09)`` (``s`` = sigma in
    radians). In components, with ``u = l/|l|`` and ``w = v/|v|`` (the model depends only
    on directions), ``max(0, cos dphi) sin(alpha) tan(beta) = max(0, ux wx + uy wy) / D``,
    ``D = max(uz, wz, ON_COS_MIN)``: no angles, defined at the normal. ``sigma = 0`` is
    ``Lambert(rho / pi)``. Kinks (derivatives are those of the piece the point is on):
    ``ux wx + uy wy = 0`` (azimuths 90 degrees apart, and ``l`` or ``v`` along the normal,
    where the zero side's derivative 0 is used), ``uz = wz`` (the l-dependent ``D = uz``
    piece is used), and ``D`` at its floor (both directions within 1e-6 of the horizon).
    """

    name: ClassVar[str] = "oren-nayar"
    rho: float
    sigma: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "rho", _num(self.name, "rho", self.rho, lo=0.0))
        sigma = _num(self.name, "sigma (degrees)", self.sigma, lo=0.0, hi=90.0)
        object.__setattr__(self, "sigma", sigma)

    @property
    def ab(self) -> tuple[float, float]:
        """The model's ``(A, B)``."""
        s2 = math.radians(self.sigma) ** 2
        return 1.0 - 0.5 * s2 / (s2 + 0.33), 0.45 * s2 / (s2 + 0.09)

    def _eval(self, l, v, order):
        a, b = self.ab
        vn = np.sqrt(np.sum(v * v, axis=-1, keepdims=True))
        w = v / np.where(vn > _R_MIN, vn, 1.0)
        p, gp, hp = _normalised_dot(l, w * np.array([1.0, 1.0, 0.0]), order)
        uz, gu, hu = _normalised_dot(l, _EZ, order)
        d = np.maximum(np.maximum(uz, w[..., 2]), ON_COS_MIN)
        on_l = (uz >= w[..., 2]) & (uz >= ON_COS_MIN)  # D = uz depends on l
        pos = p > 0
        t = np.where(pos, p, 0.0) / d
        s = self.rho / math.pi
        out = [s * (a + b * t)]
        if order >= 1:
            sel = on_l[..., None] * t[..., None]
            gt = (gp - sel * gu) / d[..., None]
            out.append(np.where(pos[..., None], s * b * gt, 0.0))
        if order >= 2:
            cross = _outer(gp, gu) + _outer(gu, gp) - 2 * t[..., None, None] * _outer(gu, gu)
            corr = on_l[..., None, None] * (cross / d[..., None, None] + t[..., None, None] * hu)
            ht = (hp - corr) / d[..., None, None]
            out.append(np.where(pos[..., None, None], s * b * ht, 0.0))
        return out

    def spec(self) -> str:
        return f"oren-nayar:{_fmt(self.rho)},{_fmt(self.sigma)}"


GLOSSY = Lafortune(lobes=(
    (-1.11999, -1.11999, 1.01942, 15.4571),
    (-1.08378, -1.08378, 0.626672, 65.2179),
    (-1.01529, -1.01529, 1.00108, 195.773),
))
"""The paper's Note 1 material (450 nm), read as ``Cx = Cy = -C_i1``, ``Cz = C_i3``."""

_MODELS: dict[str, type[BRDF]] = {
    m.name: m for m in (Lambert, Lafortune, BlinnPhong, Ward, OrenNayar)
}
_SPEC_HELP = ("lambert:RHO, lafortune:CX,CY,CZ,K[;CX,CY,CZ,K...][+d:RHO], glossy[+d:RHO], "
              "blinn:KS,N[+d:RHO], ward:RHO_D,RHO_S,AX,AY, oren-nayar:RHO,SIGMA_DEG")


# --------------------------------------------------------------------------- parsing


def _floats(model: str, text: str, spec: str) -> list[float]:
    out = []
    for tok in text.split(","):
        try:
            out.append(parse_number(tok.strip(), "x"))
        except InputError:
            msg = f"{model}: cannot read {tok.strip()!r} as a number (plain decimals only) in {spec!r}"
            raise BRDFError(msg) from None
    return out


def _parse_lobes(body: str, spec: str) -> tuple:
    lobes = []
    if body.count(";") >= MAX_LOBES:
        raise BRDFError(f"lafortune: at most {MAX_LOBES} lobes are supported (the bound search's "
                        f"time grows with every lobe), not {body.count(';') + 1}")
    for group in body.split(";"):
        nums = _floats("lafortune", group, spec) if group.count(",") == 3 else None
        if nums is None:
            raise BRDFError(f"lafortune: expected CX,CY,CZ,K groups separated by ';', "
                            f"got {body.strip()!r}")
        lobes.append(tuple(nums))
    return tuple(lobes)


def parse_brdf(spec: str) -> BRDF:
    """A BRDF from a CLI spec string.

    Forms: ``lambert[:RHO]`` (default ``1/pi``), ``lafortune:CX,CY,CZ,K[;...][+d:RHO]``,
    ``glossy[+d:RHO]``, ``blinn:KS,N[+d:RHO]``, ``ward:RHO_D,RHO_S,AX,AY``,
    ``oren-nayar:RHO,SIGMA_DEG``. A bad spec raises BRDFError with a one-line reason.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise BRDFError(f"empty BRDF spec {spec!r}: use one of {_SPEC_HELP}")
    main, plus_d, dtext = spec.strip().partition("+d:")
    head, colon, body = main.partition(":")
    model = head.strip().lower()
    if model not in (*_MODELS, "glossy"):
        raise BRDFError(f"unknown BRDF model {head.strip()!r} in {spec!r}: use one of {_SPEC_HELP}")
    diffuse = {}
    if plus_d:
        if model not in ("lafortune", "glossy", "blinn"):
            raise BRDFError(f"{model}: takes no '+d:' diffuse term, got {spec!r}")
        nums = _floats(model, dtext, spec)
        if len(nums) != 1:
            raise BRDFError(f"{model}: expected one number after '+d:', got {dtext.strip()!r}")
        diffuse["diffuse"] = nums[0]
    if model == "glossy":
        if colon:
            raise BRDFError(f"glossy takes no parameters (only '+d:RHO'), got {spec!r}")
        return Lafortune(GLOSSY.lobes, **diffuse)
    if model == "lambert" and not colon:
        return Lambert()
    if model == "lafortune":
        return Lafortune(_parse_lobes(body, spec), **diffuse)
    names = {"lambert": ("RHO",), "blinn": ("KS", "N"), "ward": ("RHO_D", "RHO_S", "AX", "AY"),
             "oren-nayar": ("RHO", "SIGMA_DEG")}[model]
    if body.count(",") != len(names) - 1:
        raise BRDFError(f"{model}: expected {','.join(names)}, got {body.strip()!r}")
    return _MODELS[model](*_floats(model, body, spec), **diffuse)


def brdf_from_dict(d: Mapping) -> BRDF:
    """A BRDF from a table such as ``to_dict()`` gives (or a TOML ``[material]`` table).

    ``{"model": "glossy"}`` (optionally with ``diffuse``) is the GLOSSY preset. Unknown
    models, missing, unknown or bad parameters raise BRDFError.
    """
    if not isinstance(d, Mapping):
        raise BRDFError(f"a BRDF must be a table with a 'model' key, not {d!r}")
    params = dict(d)
    model = params.pop("model", None)
    if model == "glossy":
        cls, params = Lafortune, {"lobes": GLOSSY.lobes, **params}
        if "lobes" in d:
            raise BRDFError("glossy: 'lobes' are fixed by the preset; use model = 'lafortune'")
    elif isinstance(model, str) and model in _MODELS:
        cls = _MODELS[model]
    else:
        raise BRDFError(f"unknown BRDF model {model!r}: use one of {', '.join(_MODELS)}, glossy")
    known = [f.name for f in fields(cls)]  # type: ignore[arg-type]
    extra = sorted(set(params) - set(known))
    if extra:
        raise BRDFError(f"{model}: unknown parameter(s) {', '.join(extra)}; "
                        f"expected {', '.join(known)}")
    missing = [f.name for f in fields(cls)  # type: ignore[arg-type]
               if f.name not in params and f.default is MISSING]
    if missing:
        raise BRDFError(f"{model}: missing parameter(s) {', '.join(missing)}")
    return cls(**params)
