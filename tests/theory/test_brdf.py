"""BRDF models: analytic derivatives against finite differences, known values, numerical
safety (large exponents, grazing and normal incidence), spec and dict round trips."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from rif.theory.brdf import (
    GLOSSY,
    HESS_X_MIN,
    BlinnPhong,
    BRDFError,
    Lafortune,
    Lambert,
    OrenNayar,
    Ward,
    brdf_from_dict,
    parse_brdf,
)
from rif.errors import InputError

from tests.helpers import fresh_rng

EPS64 = np.finfo(np.float64).eps
FD_H = 1e-5  # central-difference step in the components of l (near eps**(1/3) for float64)
# Rounding of one float64 evaluation, relative to max|f| on the stencil: powers up to
# k ~ 200 amplify eps by ~k (exp(k log x)), so 1e-13 covers them with room.
FD_ROUND_REL = 1e-13
# Lobe tails underflow into float64's subnormal range (< 2.2e-308, few significant digits)
# and then meet derivative factors up to ~1e8: below this only absolute agreement counts.
FD_ATOL = 1e-290
# Reciprocity: the formulas are symmetric in (l, v) but may round differently (Oren-Nayar
# normalises l and v separately): a few eps. Lafortune: see _lafortune_rounding.
RECIP_RTOL = 16 * EPS64
F32_RTOL = 2.0**-23  # one float32 rounding of the float64 result

FD_MODELS = [
    Lambert(0.25),
    GLOSSY,
    Lafortune(((-0.9, -0.6, 0.95, 1.5), (-1.2, -0.8, 1.1, 2.5), (0.4, 0.3, 0.8, 7.0)), 0.05),
    BlinnPhong(0.7, 35.0, 0.1),
    BlinnPhong(0.5, 1.5),
    Ward(0.4, 0.3, 0.15, 0.35),
    OrenNayar(0.7, 25.0),
]


@pytest.fixture
def rng() -> np.random.Generator:
    return fresh_rng("brdf")


def _hemisphere(rng: np.random.Generator, n: int, zmin: float) -> np.ndarray:
    """``n`` random unit vectors with ``z >= zmin``, float64 ``(n, 3)``."""
    out = np.empty((0, 3))
    while len(out) < n:
        x = rng.normal(size=(2 * n, 3))
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        x[:, 2] = np.abs(x[:, 2])
        out = np.concatenate([out, x[x[:, 2] >= zmin]])
    return out[:n]


def _pairs(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Light/view pairs: half random, half near the mirror direction (inside the lobes)."""
    v = _hemisphere(rng, n, 0.2)
    mirror = v * np.array([-1.0, -1.0, 1.0])
    near = mirror + 0.15 * rng.normal(size=(n, 3))
    near[:, 2] = np.maximum(near[:, 2], 0.15)
    near /= np.linalg.norm(near, axis=1, keepdims=True)
    l = np.where((np.arange(n) % 2 == 0)[:, None], near, _hemisphere(rng, n, 0.1))
    return l, v


def _away_from_kinks(brdf, l: np.ndarray, v: np.ndarray, margin: float = 1e-3) -> np.ndarray:
    """Mask of pairs at least ``margin`` away from every kink of the model."""
    ok = np.ones(len(l), bool)
    if isinstance(brdf, Lafortune):
        for cx, cy, cz, _ in brdf.lobes:
            ok &= np.abs(np.sum(l * v * np.array([cx, cy, cz]), axis=1)) > margin
    if isinstance(brdf, OrenNayar):
        ok &= np.abs(l[:, 0] * v[:, 0] + l[:, 1] * v[:, 1]) > margin
        ok &= np.abs(l[:, 2] - v[:, 2]) > margin
    return ok


def _central(f, l: np.ndarray, v: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of ``f`` along l's components (last axis) and max|f| on the stencil."""
    cols, fmax = [], np.zeros(len(l))
    for e in np.eye(3):
        fp, fm = f(l + h * e, v), f(l - h * e, v)
        cols.append((fp - fm) / (2 * h))
        axes = tuple(range(1, fp.ndim))
        fmax = np.maximum(fmax, np.maximum(np.abs(fp), np.abs(fm)).max(axis=axes))
    return np.stack(cols, axis=-1), fmax


def _check_fd(analytic: np.ndarray, f, l, v, what: str) -> float:
    """Assert ``analytic`` matches central differences of ``f``; return the worst err/tol.

    Tolerance from the step: the O(h^2) truncation error of D(h) is about
    |D(2h) - D(h)| / 3; we allow 3 |D(2h) - D(h)| (9x the estimate, for the O(h^4) rest)
    plus the rounding of the difference, FD_ROUND_REL * (max|f| + max|f'|) / h, plus FD_ATOL.
    """
    d1, fmax = _central(f, l, v, FD_H)
    d2, _ = _central(f, l, v, 2 * FD_H)
    shape = (-1,) + (1,) * (d1.ndim - 1)
    # near a stationary point f rounds like the terms that cancel in it, ~|f'| |l| (|l| = 1)
    amax = np.abs(analytic).reshape(len(l), -1).max(axis=1)
    tol = 3 * np.abs(d2 - d1) + (FD_ROUND_REL * (fmax + amax) / FD_H).reshape(shape) + FD_ATOL
    err = np.abs(analytic - d1)
    worst = np.unravel_index(np.argmax(err - tol), err.shape)
    assert np.all(err <= tol), (
        f"{what}: |analytic - FD| = {err[worst]:.3g} > tol {tol[worst]:.3g} at {worst}, "
        f"l = {l[worst[0]]}, v = {v[worst[0]]}, analytic {analytic[worst]:.6g}, FD {d1[worst]:.6g}"
    )
    return float(np.max(err / np.maximum(tol, 1e-300)))


@pytest.mark.parametrize("brdf", FD_MODELS, ids=lambda b: b.spec())
def test_grad_hess_match_finite_differences(brdf, rng):
    l, v = _pairs(rng, 400)
    keep = _away_from_kinks(brdf, l, v)
    l, v = l[keep], v[keep]
    val, g, h = brdf.value_grad_hess(l, v)
    rg = _check_fd(g, brdf.value, l, v, f"{brdf.spec()} grad")
    rh = _check_fd(h, brdf.grad, l, v, f"{brdf.spec()} hess")
    print(f"{brdf.spec()}: {len(l)} pairs, worst err/tol grad {rg:.3f}, hess {rh:.3f}")
    np.testing.assert_allclose(h, np.swapaxes(h, -1, -2), rtol=0, atol=1e-12 * np.abs(h).max())
    np.testing.assert_array_equal(val, brdf.value(l, v))
    np.testing.assert_array_equal(g, brdf.grad(l, v))
    np.testing.assert_array_equal(h, brdf.hess(l, v))
    if not isinstance(brdf, Lambert):
        assert np.abs(g).max() > 0 and np.abs(h).max() > 0, "derivatives never non-zero"


@pytest.mark.parametrize("brdf", FD_MODELS, ids=lambda b: b.spec())
def test_reciprocity(brdf, rng):
    l, v = _pairs(rng, 500)
    a, b = brdf.value(l, v), brdf.value(v, l)
    tol = _lafortune_rounding(brdf, l, v) if isinstance(brdf, Lafortune) else RECIP_RTOL * a
    worst = np.max(np.abs(a - b) / np.maximum(tol, 1e-300))
    assert np.all(np.abs(a - b) <= tol), f"worst |rho(l,v) - rho(v,l)| / tol = {worst:.3g}"
    assert np.ptp(a) > 0 or isinstance(brdf, Lambert)


def _lafortune_rounding(brdf: Lafortune, l: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bound on the rounding of each value: per lobe, the base x = sum of three products
    has relative error <= 4 eps sum|terms| / |x|, and exp(k log x) multiplies it by k and
    adds ~(k |log x| + 2) eps; twice that (two evaluations compared) with a 2x margin."""
    tol = np.zeros(len(l))
    for cx, cy, cz, k in brdf.lobes:
        terms = l * v * np.array([cx, cy, cz])
        x = terms.sum(axis=1)
        on = x > 0
        xs = np.where(on, x, 1.0)
        rel = k * 4 * EPS64 * np.abs(terms).sum(axis=1) / xs + (k * np.abs(np.log(xs)) + 2) * EPS64
        tol += np.where(on, 4 * rel * xs**k, 0.0)
    return tol + 4 * EPS64 * brdf.diffuse


def test_lambert_values():
    l = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [1.0, 0.0, 0.0]], np.float32)
    val, g, h = Lambert(0.2).value_grad_hess(l, l[::-1])
    assert val.dtype == np.float32 and val.shape == (3,)
    np.testing.assert_array_equal(val, np.float32(0.2))
    assert not g.any() and not h.any() and g.shape == (3, 3) and h.shape == (3, 3, 3)
    assert Lambert().rho == 1 / math.pi


def test_lafortune_hand_computed():
    # x = -0.5*0.48*(-0.6) + -0.8*0.36*0 + 0.9*0.8*0.8 = 0.144 + 0.576 = 0.72
    b = Lafortune(((-0.5, -0.8, 0.9, 3.0),), diffuse=0.1)
    l, v = np.array([0.48, 0.36, 0.8]), np.array([-0.6, 0.0, 0.8])
    val, g, h = b.value_grad_hess(l, v)
    c = np.array([0.3, 0.0, 0.72])  # (Cx vx, Cy vy, Cz vz)
    assert val.shape == () and g.shape == (3,) and h.shape == (3, 3)
    np.testing.assert_allclose(val, 0.1 + 0.373248, rtol=1e-14)  # 0.72**3
    np.testing.assert_allclose(g, 1.5552 * c, rtol=1e-14)  # 3 * 0.72**2
    np.testing.assert_allclose(h, 4.32 * np.outer(c, c), rtol=1e-14)  # 6 * 0.72


def test_glossy_peak():
    lobes = ((1.11999, 1.01942, 15.4571), (1.08378, 0.626672, 65.2179),
             (1.01529, 1.00108, 195.773))  # Note 1: (C_i1, C_i3, k_i)
    n = np.array([0.0, 0.0, 1.0])
    at_normal = sum(math.pow(c3, k) for _, c3, k in lobes)
    np.testing.assert_allclose(GLOSSY.value(n, n), at_normal, rtol=1e-13)
    # mirror pairs: x_i = C_i1 sin^2 + C_i3 cos^2, largest at grazing since C_i1 > C_i3
    t = np.radians(np.linspace(0.0, 90.0, 901))
    l = np.stack([np.sin(t), 0 * t, np.cos(t)], -1)
    vals = GLOSSY.value(l, l * [-1, 1, 1])
    grazing = sum(math.pow(c1, k) for c1, _, k in lobes)
    np.testing.assert_allclose(vals.max(), grazing, rtol=1e-12)
    print(f"GLOSSY: {at_normal:.4f} at normal incidence, peak {vals.max():.2f} at grazing")
    assert 2.0 < at_normal < 3.0 and 100.0 < grazing < 1000.0
    assert np.all(np.diff(vals) > 0)


def test_blinn_values():
    b = BlinnPhong(0.8, 12.0, diffuse=0.05)
    l = np.array([[0.6, 0.0, 0.8], [0.6, 0.0, 0.8]])
    v = np.array([[-0.6, 0.0, 0.8], [0.0, 0.0, 1.0]])
    hz = 1.8 / math.sqrt(0.36 + 3.24)  # h = (0.6, 0, 1.8) / |.|
    np.testing.assert_allclose(b.value(l, v), [0.85, 0.05 + 0.8 * hz**12], rtol=1e-14)


def test_ward_known_values(rng):
    w = Ward(0.3, 0.25, 0.12, 0.4)
    theta, phi = rng.uniform(0, 1.4, 50), rng.uniform(0, 2 * np.pi, 50)
    l = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
    peak = 0.3 / np.pi + 0.25 / (4 * np.pi * 0.12 * 0.4 * np.cos(theta))  # h along the normal
    np.testing.assert_allclose(w.value(l, l * [-1, -1, 1]), peak, rtol=1e-13)
    # off-peak: Ward's own form exp(-tan^2(delta) (cos^2 phi_h / ax^2 + sin^2 phi_h / ay^2))
    l, v = _pairs(rng, 50)
    h = l + v
    tan2 = (h[:, 0] ** 2 + h[:, 1] ** 2) / h[:, 2] ** 2
    ph = np.arctan2(h[:, 1], h[:, 0])
    ex = np.exp(-tan2 * (np.cos(ph) ** 2 / 0.12**2 + np.sin(ph) ** 2 / 0.4**2))
    ref = 0.3 / np.pi + 0.25 * ex / (4 * np.pi * 0.12 * 0.4 * np.sqrt(l[:, 2] * v[:, 2]))
    np.testing.assert_allclose(w.value(l, v), ref, rtol=1e-12)


def _oren_nayar_angles(rho: float, sigma_deg: float, l: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The 1994 formula written with angles, as a reference for the vector form."""
    s2 = math.radians(sigma_deg) ** 2
    a, b = 1 - 0.5 * s2 / (s2 + 0.33), 0.45 * s2 / (s2 + 0.09)
    ti, tr = np.arccos(l[:, 2]), np.arccos(v[:, 2])
    dphi = np.arctan2(l[:, 1], l[:, 0]) - np.arctan2(v[:, 1], v[:, 0])
    alpha, beta = np.maximum(ti, tr), np.minimum(ti, tr)
    return rho / np.pi * (a + b * np.maximum(0, np.cos(dphi)) * np.sin(alpha) * np.tan(beta))


def test_oren_nayar_values(rng):
    l, v = _pairs(rng, 200)
    on = OrenNayar(0.6, 30.0)
    np.testing.assert_allclose(on.value(l, v), _oren_nayar_angles(0.6, 30.0, l, v), rtol=1e-12)
    # sigma = 0 is Lambert(rho / pi), derivatives included
    val, g, h = OrenNayar(0.6, 0.0).value_grad_hess(l, v)
    np.testing.assert_allclose(val, Lambert(0.6 / np.pi).value(l, v), rtol=1e-15)
    assert not g.any() and not h.any()
    # along the normal: A rho / pi, derivatives 0 (the zero side of the P = 0 kink)
    n = np.array([0.0, 0.0, 1.0])
    s2 = math.radians(30.0) ** 2
    val, g, h = on.value_grad_hess(n, v)
    np.testing.assert_allclose(val, 0.6 / np.pi * (1 - 0.5 * s2 / (s2 + 0.33)), rtol=1e-15)
    assert not g.any() and not h.any()


def _large_k_inputs(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    l, v = _pairs(rng, 300)
    t = np.radians(np.linspace(0, 90, 31))
    ml = np.stack([np.sin(t), 0 * t, np.cos(t)], -1)  # mirror pairs up to exact grazing
    return np.concatenate([l, ml, ml]), np.concatenate([v, ml * [-1, 1, 1], ml[::-1]])


def _assert_rowwise_close(a, ref, rtol: float, atol: float, what: str) -> None:
    """|a - ref| <= rtol * max|ref| over each point's entries (+ atol): norm-wise relative."""
    ref = ref.astype(np.float64)
    scale = np.abs(ref).reshape(len(ref), -1).max(axis=1).reshape((-1,) + (1,) * (ref.ndim - 1))
    err, tol = np.abs(a - ref), rtol * scale + atol
    assert np.all(err <= tol), f"{what}: worst err/tol {np.max(err / tol):.3g}"


@pytest.mark.parametrize("k", [200.0, 500.0, 1000.0])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_lafortune_large_exponents(k, dtype, rng):
    lobes = ((-1.3, -1.3, 1.1, k), (4.0, -9.0, 3.0, k), (-0.7, -1.0, 1.0, 1.5))
    b = Lafortune(lobes)
    l, v = (a.astype(dtype) for a in _large_k_inputs(rng))
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        val, g, h = b.value_grad_hess(l, v)
    assert val.dtype == g.dtype == h.dtype == dtype
    assert np.all(np.isfinite(val)) and np.all(np.isfinite(g)) and np.all(np.isfinite(h))
    # reference in extended precision from the same (rounded) inputs
    L, V = l.astype(np.longdouble), v.astype(np.longdouble)
    ref = np.zeros(len(l), np.longdouble)
    ref_g = np.zeros((len(l), 3), np.longdouble)
    ref_h = np.zeros((len(l), 3, 3), np.longdouble)
    for cx, cy, cz, kk in lobes:
        c = V * np.array([cx, cy, cz], np.longdouble)
        x = np.sum(c * L, axis=1)
        xp = np.where(x > 0, x, 0)
        kk = np.longdouble(kk)
        ref += xp**kk
        ref_g += (kk * xp ** (kk - 1))[:, None] * c
        x2 = np.where(x > 0, np.maximum(x, HESS_X_MIN) if kk < 2 else x, 1)  # as documented
        h2 = np.where(x > 0, kk * (kk - 1) * x2 ** (kk - 2), 0)
        ref_h += h2[:, None, None] * c[:, :, None] * c[:, None, :]
    big = np.finfo(dtype).max
    fits = ref < big / 4
    print(f"k = {k:g} {np.dtype(dtype)}: {fits.sum()} representable, {(~fits).sum()} saturated")
    assert fits.sum() >= 30 and (k < 1000 or (~fits).sum() >= 10)
    rtol = F32_RTOL * 2 if dtype == np.float32 else k * 64 * EPS64  # exp(k log x) amplifies
    tiny = np.finfo(dtype).tiny  # results below the dtype's normal range underflow to 0
    np.testing.assert_allclose(val[fits], ref[fits].astype(np.float64), rtol=rtol, atol=tiny)
    gfit = np.all(np.abs(ref_g) < big / 4, axis=1) & fits
    _assert_rowwise_close(g[gfit], ref_g[gfit], rtol, tiny, "grad")
    hfit = np.all(np.abs(ref_h) < big / 4, axis=(1, 2)) & gfit
    _assert_rowwise_close(h[hfit], ref_h[hfit], rtol, tiny, "hess")
    # beyond the dtype's range: saturated, not inf
    assert np.all(val[~fits] >= big / 8)


@pytest.mark.parametrize("k", [1.5, 2.0, 37.3, 1000.0])
def test_lafortune_negative_base_is_exactly_zero(k):
    b = Lafortune(((-1.0, -1.0, 1.0, k),))  # x = lz^2 - lx^2 - ly^2 for l = v
    t = np.radians(np.linspace(46, 90, 45))
    l = np.stack([np.sin(t), 0 * t, np.cos(t)], -1)
    with np.errstate(all="raise"):
        val, g, h = b.value_grad_hess(l, l)
    assert not val.any() and not g.any() and not h.any()
    assert b.value(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0])) == 1.0  # x = 1


def test_lafortune_hess_below_two_is_finite():
    # 1 < k < 2: k(k-1) x**(k-2) is evaluated at max(x, HESS_X_MIN)
    b = Lafortune(((0.0, 0.0, 1.0, 1.5),))
    l = np.array([[0.0, 0.0, 1e-30], [0.0, 0.0, 1e-3]])
    v = np.array([0.0, 0.0, 1.0])
    h = b.hess(l, v)
    np.testing.assert_allclose(h[:, 2, 2], [0.75 * HESS_X_MIN**-0.5, 0.75 * 1e-3**-0.5], rtol=1e-13)


def test_documented_guards():
    z = np.array([0.0, 0.0, 1.0])
    # Ward: specular exactly 0 below WARD_Z_MIN = 1e-6, exact (and finite) at it
    w = Ward(0.3, 0.2, 0.1, 0.1)
    lo = np.array([[np.sqrt(1 - 5e-7**2), 0.0, 5e-7], [np.sqrt(1 - 1e-6**2), 0.0, 1e-6]])
    val, g, h = w.value_grad_hess(lo, z)
    assert val[0] == 0.3 / np.pi and not g[0].any() and not h[0].any()
    hz = 1 + 1e-6
    peak = 0.3 / np.pi + 0.2 * np.exp(-(lo[1, 0] / hz) ** 2 / 0.01) / (4 * np.pi * 0.01 * 1e-3)
    np.testing.assert_allclose(val[1], peak, rtol=1e-12)
    assert np.all(np.isfinite(g[1])) and np.all(np.isfinite(h[1]))
    # Blinn-Phong: l = -v has no half vector, the lobe is 0 there (diffuse stays)
    val, g, h = BlinnPhong(1.0, 10.0, 0.2).value_grad_hess(np.array([1.0, 0, 0]),
                                                           np.array([-1.0, 0, 0]))
    assert val == 0.2 and not g.any() and not h.any()
    # Oren-Nayar: both directions at the horizon, same azimuth: tan(beta) uses ON_COS_MIN
    on = OrenNayar(1.0, 20.0)
    a, b = on.ab
    x = np.array([1.0, 0, 0])
    np.testing.assert_allclose(on.value(x, x), (a + b / 1e-6) / np.pi, rtol=1e-12)


SPECIAL = np.array([
    [0, 0, 1], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0.6, -0.8, 0], [1, 0, 1e-7],
    [-1, 0, 1e-7], [0, 1, 1e-12], [0.3, 0.4, 1e-300], [1e-9, 0, 1], [0.6, 0, 0.8],
])
SPECIAL = SPECIAL / np.linalg.norm(SPECIAL, axis=1, keepdims=True)

ALL_MODELS = [*FD_MODELS, Ward(0.0, 1.0, 0.01, 0.02), OrenNayar(0.9, 90.0),
              Lafortune(((-1.0, -1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 1.2)))]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("brdf", ALL_MODELS, ids=lambda b: b.spec())
def test_grazing_and_normal_finite(brdf, dtype, rng):
    n = len(SPECIAL)
    l = np.concatenate([np.repeat(SPECIAL, n, 0), _hemisphere(rng, 200, 0.0)]).astype(dtype)
    v = np.concatenate([np.tile(SPECIAL, (n, 1)), _hemisphere(rng, 200, 0.0)]).astype(dtype)
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        out = brdf.value_grad_hess(l, v)
    for a, shape in zip(out, [(len(l),), (len(l), 3), (len(l), 3, 3)], strict=True):
        assert a.dtype == dtype and a.shape == shape and np.all(np.isfinite(a))
    assert np.all(out[0] >= 0)


def test_broadcasting_and_dtypes(rng):
    l = _hemisphere(rng, 4, 0.1).reshape(4, 1, 3)
    v = _hemisphere(rng, 5, 0.1).reshape(1, 5, 3)
    lb, vb = np.broadcast_arrays(l, v)
    for b in FD_MODELS:
        val, g, h = b.value_grad_hess(l, v)
        assert val.shape == (4, 5) and g.shape == (4, 5, 3) and h.shape == (4, 5, 3, 3)
        np.testing.assert_array_equal(val, b.value(lb.reshape(-1, 3), vb.reshape(-1, 3))
                                      .reshape(4, 5))
        l32, v32 = l.astype(np.float32), v.astype(np.float32)
        f32 = b.value_grad_hess(l32, v32)
        ref = b.value_grad_hess(l32.astype(np.float64), v32.astype(np.float64))
        for r64, a32 in zip(ref, f32, strict=True):
            assert a32.dtype == np.float32
            np.testing.assert_allclose(a32, r64, rtol=F32_RTOL, atol=F32_RTOL * np.abs(r64).max())
        assert b.value(np.array([0, 0, 1]), np.array([0, 0, 1])).dtype == np.float64
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        GLOSSY.value(np.zeros((4, 2)), np.zeros(3))


# --------------------------------------------------------------------------- specs, dicts


def _round_trip_models(rng: np.random.Generator) -> list:
    u = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    return [
        Lambert(), Lambert(u(0, 0.3)), GLOSSY, Lafortune(GLOSSY.lobes, u(0, 0.1)),
        Lafortune(((u(-2, 2), u(-2, 2), u(-2, 2), u(1, 900)),), u(0, 0.2)),
        Lafortune(((-1.0, -1.0, 1.0, 20.0), (u(-1, 1), 0.5, 1e-05, 2.0))),
        BlinnPhong(u(0, 2), u(1, 500)), BlinnPhong(0.5, 10.0, u(0, 0.2)),
        Ward(u(0, 1), u(0, 1), u(0.01, 1), u(0.01, 1)), OrenNayar(u(0, 1), u(0, 90)),
    ]


def test_spec_and_dict_round_trip(rng):
    for b in _round_trip_models(rng):
        s = b.spec()
        assert parse_brdf(s) == b, s
        d = json.loads(json.dumps(b.to_dict()))
        assert d["model"] == b.name and brdf_from_dict(d) == b, d
    assert GLOSSY.spec() == "glossy" and parse_brdf("glossy") == GLOSSY
    assert parse_brdf("glossy+d:0.1") == Lafortune(GLOSSY.lobes, 0.1)
    assert parse_brdf("lafortune:-1,-1,1,20+d:0.1") == Lafortune(((-1, -1, 1, 20),), 0.1)
    assert parse_brdf(" Ward: 0.1, 0.2,0.3 ,0.4 ") == Ward(0.1, 0.2, 0.3, 0.4)
    assert parse_brdf("oren-nayar:0.5,20").sigma == 20.0
    assert brdf_from_dict({"model": "glossy", "diffuse": 0.2}) == Lafortune(GLOSSY.lobes, 0.2)
    assert brdf_from_dict({"model": "blinn", "ks": 1, "n": 8}) == BlinnPhong(1.0, 8.0)
    assert issubclass(BRDFError, InputError)


BAD_SPECS = [
    ("lafortune:1,2", "lafortune: expected CX,CY,CZ,K groups separated by ';', got '1,2'"),
    ("lafortune:1,2,3,4;", "expected CX,CY,CZ,K groups"),
    ("lafortune:1,1,1,0.5", "exponent K must be >= 1, not 0.5"),
    ("lafortune:-1,-1,1,x", "cannot read 'x' as a number"),
    ("lafortune:-1,-1,1,9+d:-0.1", "diffuse must be >= 0, not -0.1"),
    ("lafortune:-1,-1,1,9+d:0.1,2", "expected one number after '+d:'"),
    ("phong:1,2", "unknown BRDF model 'phong'"),
    ("", "empty BRDF spec"),
    ("lambert:-1", "lambert: rho must be >= 0, not -1.0"),
    ("lambert:nan", "cannot read 'nan' as a number"),
    ("lambert:0.2+d:0.1", "lambert: takes no '+d:' diffuse term"),
    ("glossy:1", "glossy takes no parameters"),
    ("blinn:1", "blinn: expected KS,N, got '1'"),
    ("ward", "ward: expected RHO_D,RHO_S,AX,AY, got ''"),
    ("lafortune", "lafortune: expected CX,CY,CZ,K groups separated by ';', got ''"),
    ("blinn:1,0.5", "exponent n must be >= 1"),
    ("ward:0.1,0.2,0,0.1", "ward: alpha_x must be > 0, not 0.0"),
    ("ward:0.1,0.2,0.3", "ward: expected RHO_D,RHO_S,AX,AY"),
    ("oren-nayar:0.5", "oren-nayar: expected RHO,SIGMA_DEG, got '0.5'"),
    ("oren-nayar:0.5,120", "sigma (degrees) must be <= 90"),
]


@pytest.mark.parametrize(("spec", "message"), BAD_SPECS)
def test_bad_specs(spec, message):
    with pytest.raises(BRDFError) as err:
        parse_brdf(spec)
    assert message in str(err.value) and "\n" not in str(err.value), str(err.value)


BAD_DICTS = [
    ({"model": "phong"}, "unknown BRDF model 'phong'"),
    ({"rho": 0.1}, "unknown BRDF model None"),
    ("lambert", "must be a table with a 'model' key"),
    ({"model": "ward", "rho_d": 0.1, "rho_s": 0.1, "alpha_x": 0.1}, "missing parameter(s) alpha_y"),
    ({"model": "lambert", "rho": 0.1, "albedo": 1}, "unknown parameter(s) albedo"),
    ({"model": "lambert", "rho": "0.1"}, "rho must be a number, not '0.1'"),
    ({"model": "blinn", "ks": True, "n": 3}, "ks must be a number"),
    ({"model": "lafortune", "lobes": [[1, 2, 3]]}, "lobe 0 must be [CX, CY, CZ, K]"),
    ({"model": "lafortune", "lobes": []}, "lobes must be a non-empty list"),
    ({"model": "glossy", "lobes": [[1, 1, 1, 2]]}, "'lobes' are fixed by the preset"),
]


@pytest.mark.parametrize(("table", "message"), BAD_DICTS)
def test_bad_dicts(table, message):
    with pytest.raises(BRDFError) as err:
        brdf_from_dict(table)
    assert message in str(err.value), str(err.value)
