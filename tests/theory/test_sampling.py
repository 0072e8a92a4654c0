"""The paper's sampling bounds (rif.theory.sampling, rif.theory.phi, rif.theory.offplane, rif.theory.optimize).

What is checked: Lambertian numeric = analytic to 1e-4; numeric <= analytic (Eq. (2),
Eq. (4), App. D) for Lafortune presets and random lobes; z_min attains the maximum; the
stiff lobe's peak is found (dense 1D brute-force slices through the arg-max); Eq. (7)
layers satisfy Appendix E; dtheta agrees with dq/z_min; a field at the 2D-safe spacing
relights within the tolerance (lambert-sphere, glossy-blob). Plus: finite-difference
checks of the derivatives, Eq. (7) against a bisection of Eq. (6), the layer-count cap.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rif.theory import phi as ph
from rif.theory import sampling as sm
from rif.theory.brdf import GLOSSY, BlinnPhong, Lafortune, Lambert, Ward
from rif.theory.offplane import OffPlaneError
from tests.helpers import fresh_rng

CERT = sm.REL_TOL  # a certified maximum is within 0.1% of the true one
LAMBERT_REL = 1e-4  # required: Lambertian numeric B2 = 3 rho0 / z^4 to 1e-4
ROUND = 1e-12  # relative slack for values computed twice along different float paths
RESIDUAL = 16 * 2.0**-53  # |x - x^3 - h| of Eq. (7) for x <= 0.58: a few roundings of ~0.5
CONE = sm.ViewCone((0.0, 0.0, -1.0), math.radians(25))  # the CLI's default view set


def _random_lafortune(rng: np.random.Generator, k_range=(2.0, 60.0), lobes=2) -> Lafortune:
    out = []
    for _ in range(lobes):
        c = rng.uniform(0.6, 1.15)
        cz = rng.uniform(0.5, 1.1)
        out.append((-c * rng.uniform(0.9, 1.0), -c, cz, rng.uniform(*k_range)))
    return Lafortune(tuple(out), diffuse=float(rng.uniform(0, 0.2)))


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


# --------------------------------------------------------------------------- derivatives

RATE = 400.0  # configurations kept: Phi's log-derivative (per unit angle) at most this
FD_H = 5e-5  # FD step / d: Richardson error ~ (FD_H RATE)^4 ~ 2e-7, rounding ~ 1e-12
FD_REL = 2e-6  # tolerance relative to the natural scales |Phi| (RATE/d)^m


def _random_configs(rng: np.random.Generator, n: int, brdf) -> dict:
    """Lit, visible configurations away from kinks (lobe clamp, horizon)."""
    A = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(0.5, 3, n)])
    light = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), np.zeros(n)])
    L = _unit(light - A)
    N = _unit(L + rng.normal(size=(n, 3)) * 0.6)
    T = _unit(np.cross(N, rng.normal(size=(n, 3))))
    V = _unit(N + rng.normal(size=(n, 3)) * 0.6)
    ok = (np.einsum("ij,ij->i", N, L) > 0.1) & (np.einsum("ij,ij->i", N, V) > 0.1)
    R = np.stack([T, np.cross(N, T), N], 1)
    ll, vl = np.einsum("nij,nj->ni", R, L), np.einsum("nij,nj->ni", R, V)
    if isinstance(brdf, Lafortune):  # each lobe clearly off, or on with k b / cosine <= RATE
        for cx, cy, cz, k in brdf.lobes:
            phi = np.einsum("ni,ni->n", ll * np.array([cx, cy, cz]), vl)
            ok &= (phi < -0.05) | (phi * RATE > k * max(abs(cx), abs(cy), abs(cz)))
    if isinstance(brdf, BlinnPhong):  # n |grad h_z| / h_z <= 2 n / (|l + v| h_z)
        s = ll + vl
        hz = s[:, 2] / np.linalg.norm(s, axis=1)
        ok &= (np.linalg.norm(s, axis=1) > 0.5) & (hz * 0.5 * RATE > 2 * brdf.n)
    return {"light": light[ok], "point": A[ok], "normal": N[ok], "tangent": T[ok], "view": V[ok]}


def _phi_value(brdf, c: dict, dq: np.ndarray, axis: int) -> np.ndarray:
    light = c["light"].copy()
    light[:, axis] += dq
    return ph.phi_derivatives(brdf, light, c["point"], c["normal"], c["tangent"], c["view"]).value


@pytest.mark.parametrize("model", ["lambert", "lafortune", "glossy", "blinn", "ward"])
def test_phi_derivatives_match_finite_differences(model):
    rng = fresh_rng(f"fd-{model}")
    brdf = {"lambert": Lambert(rng.uniform(0.05, 0.3)), "lafortune": _random_lafortune(rng),
            "glossy": GLOSSY, "blinn": BlinnPhong(1.0, rng.uniform(5, 40), 0.1),
            "ward": Ward(0.3, 0.2, rng.uniform(0.2, 0.4), rng.uniform(0.2, 0.4))}[model]
    c = _random_configs(rng, 2000, brdf)
    der = ph.phi_derivatives(brdf, c["light"], c["point"], c["normal"], c["tangent"], c["view"])
    assert len(c["point"]) >= 100 and der.valid.all()
    for axis, d1, d2 in ((0, der.d_q, der.d2_qq), (1, der.d_r, der.d2_rr)):
        h = FD_H * der.d
        f = {s: _phi_value(brdf, c, s * h, axis) for s in (-2, -1, 0, 1, 2)}
        # Richardson-extrapolated central differences (error O(h^4))
        fd1 = (8 * (f[1] - f[-1]) - (f[2] - f[-2])) / (12 * h)
        fd2 = (16 * (f[1] + f[-1]) - (f[2] + f[-2]) - 30 * f[0]) / (12 * h * h)
        scale1 = np.abs(der.value) * RATE / der.d + np.abs(fd1) + 1e-300
        scale2 = np.abs(der.value) * (RATE / der.d) ** 2 + np.abs(fd2) + 1e-300
        e1, e2 = np.abs(d1 - fd1) / scale1, np.abs(d2 - fd2) / scale2
        assert e1.max() < FD_REL, f"{model} axis {axis}: first derivative off by {e1.max():.2e}"
        assert e2.max() < FD_REL, f"{model} axis {axis}: second derivative off by {e2.max():.2e}"
        assert np.abs(d2).max() > 0  # a non-trivial reference


def test_search_space_is_a_rotation_and_matches_the_world_formula():
    rng = fresh_rng("space")
    brdf = _random_lafortune(rng, (3.0, 20.0))
    for views in (None, CONE):
        space = ph._Space(1.7, None, views, False)
        x = space.sample(500, rng)
        c = space.decode(x)
        R = c["R"]
        assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-12)
        assert np.allclose(np.linalg.det(R), 1.0, atol=1e-12)
        assert np.allclose(np.einsum("nij,nj->ni", R, c["L"]), c["l_loc"], atol=1e-12)
        assert np.allclose(np.einsum("nij,nj->ni", R, c["V"]), c["v_loc"], atol=1e-12)
        ok = c["ok"]
        light = np.column_stack([-c["L"][:, :2] / c["L"][:, 2:] * 1.7, np.zeros(len(x))])
        point = np.broadcast_to([0.0, 0.0, 1.7], light.shape)
        der = ph.phi_derivatives(brdf, light, point, R[:, 2], R[:, 0], c["V"])
        f = ph._objective(brdf, space, "q")(x)
        assert np.array_equal(der.valid, ok)
        np.testing.assert_allclose(f[ok], np.abs(der.d2_qq[ok]), rtol=1e-10, atol=1e-300)
        assert np.all(f[~ok] == -1)
        if views is not None:
            ang = np.arccos(np.clip(c["V"] @ np.array(views.axis), -1, 1))
            assert ang.max() <= views.half_angle + 1e-12


# --------------------------------------------------------------------------- numeric B2


def test_lambert_numeric_equals_analytic():
    rng = fresh_rng("lambert")
    rho, z = rng.uniform(0.05, 1 / math.pi), rng.uniform(0.5, 4.0)
    brdf = Lambert(rho)
    for views in (None, CONE):
        b2 = sm.b2_numeric(brdf, z, views, seed=int(rng.integers(1 << 30)))
        for v in (b2.B2, b2.B2_r):
            assert abs(v / (3 * rho / z**4) - 1) < LAMBERT_REL, (v, 3 * rho / z**4)
        assert b2.converged
        # the arg-max is the paper's: light at the foot, normal facing the plane
        assert np.hypot(*b2.argmax["offset_over_z"]) < 1e-3
        assert b2.argmax["normal"][2] < -0.999
    r0, _ = sm.search(brdf, z, "b0")
    r1, _ = sm.search(brdf, z, "b1")
    assert abs(r0.value / rho - 1) < LAMBERT_REL and abs(r1.value / (2 * rho) - 1) < LAMBERT_REL
    assert sm.b0_b1_analytic(brdf) == (rho, 2 * rho)


def test_numeric_never_above_analytic_for_lafortune():
    rng = fresh_rng("analytic")
    z = rng.uniform(1.0, 3.0)
    cases = [GLOSSY, _random_lafortune(rng), _random_lafortune(rng, (2.0, 8.0), lobes=1)]
    for brdf in cases:
        res, _ = sm.search(brdf, z, "q", None, seed=int(rng.integers(1 << 30)))
        eq4, eq2 = sm.b2_eq4(brdf, z), sm.b2_eq2(brdf, z)
        assert res.converged and 0 < res.value <= eq4 and res.value <= eq2, (
            brdf.spec(), res.value, eq2, eq4)
        b0, b1 = sm.b0_b1_analytic(brdf)
        r0, _ = sm.search(brdf, z, "b0")
        r1, _ = sm.search(brdf, z, "b1")
        assert r0.value <= b0 * (1 + ROUND) and r1.value <= b1 * (1 + ROUND), (
            brdf.spec(), r0.value, b0, r1.value, b1)
    # the reading of docs/design.md §4: Eq. (4) is loose by orders of magnitude for the Note 1 material
    glossy_b2 = sm.search(GLOSSY, z, "q", None)[0].value
    assert sm.b2_eq4(GLOSSY, z) > 100 * glossy_b2


def test_zmin_attains_the_maximum():
    rng = fresh_rng("zmin")
    z = rng.uniform(0.8, 2.5)
    brdf = _random_lafortune(rng, (5.0, 40.0), lobes=1)
    seed = int(rng.integers(1 << 30))
    near, _ = sm.search(brdf, z, "q", CONE, seed=seed)
    far, _ = sm.search(brdf, 1.3 * z, "q", CONE, seed=seed + 1)
    assert far.value < near.value
    # B2 ~ z^-4 exactly (offsets scale with z), so the ratio is 1.3^-4 within certification
    assert abs(far.value / near.value * 1.3**4 - 1) < 2 * CERT
    free, arg = sm.search(brdf, z, "q", CONE, z_max=2 * z, seed=seed + 2)
    assert abs(arg["z"] / z - 1) < 1e-6, f"the maximum over depth sits at {arg['z']}, not {z}"
    assert abs(free.value / near.value - 1) < 2 * CERT


@pytest.mark.parametrize("views", [None, CONE], ids=["any-view", "cone"])
def test_stiff_lobe_peak_is_found(views):
    rng = fresh_rng("stiff")
    k, c, cz = rng.uniform(200, 1000), rng.uniform(0.97, 1.01), rng.uniform(0.97, 1.01)
    brdf = Lafortune(((-c, -c, cz, k),))
    z = rng.uniform(1.0, 2.5)
    res, arg = sm.search(brdf, z, "q", views, seed=int(rng.integers(1 << 30)))
    assert res.converged
    space = ph._Space(z, None, views, True)
    f = ph._objective(brdf, space, "q")
    # dense brute-force slices through the arg-max along every parameter, whole range
    for j in range(res.x.size):
        xs = np.repeat(res.x[None], 40001, 0)
        xs[:, j] = res.x[j] + np.linspace(-math.pi, math.pi, 40001)
        top = f(xs).max()
        assert top <= res.value * (1 + ROUND), f"parameter {j}: slice max {top} > {res.value}"
    # and along q itself: the light moved over +-3 z in steps of 1e-4 z
    q = np.linspace(-3, 3, 60001) * z
    n = len(q)
    light = np.column_stack([arg["light"][0] + q, np.full(n, arg["light"][1]), np.zeros(n)])
    der = ph.phi_derivatives(brdf, light, arg["point"], arg["normal"], arg["tangent"], arg["view"])
    top = np.abs(np.where(der.valid, der.d2_qq, 0)).max()
    assert res.value * (1 - ROUND) <= top <= res.value * (1 + ROUND)
    # the lobe's peak at normal incidence (mirror view, light at the foot) is no higher
    at_peak = ph.phi_derivatives(brdf, [0, 0, 0.0], [0, 0, z], [0, 0, -1.0], [1.0, 0, 0],
                                [0, 0, -1.0])
    assert 0 < abs(at_peak.d2_qq) <= res.value


def test_extremely_stiff_lobe_needs_and_gets_the_peak_seeds():
    """k of 1e6..1e7 (a peak ~0.03 degrees wide): random samples never land on it; the
    seeds do. At normal incidence App. B's first term gives |Phi''| = (k + 3) / z^4."""
    rng = fresh_rng("extreme")
    k, c, z = 10 ** rng.uniform(6, 7), rng.uniform(0.9, 0.999), rng.uniform(1, 2)
    res, arg = sm.search(Lafortune(((-c, -c, 1.0, k),)), z, "q", None)
    assert abs(res.value / ((k + 3) / z**4) - 1) < CERT, (res.value, (k + 3) / z**4)
    assert arg["normal"][2] < -0.999


def test_eq2_coefficients_rederived_by_search():
    """App. A's coefficients: max over geometry of |coefficient| (z/d)^4, in 2D (the
    paper's frame) and 3D; EQ2_COEF and B1_COEF must not be below them."""
    rng = fresh_rng("eq2coef")
    from rif.theory.optimize import certified_max

    def coefs(x: np.ndarray, two_d: bool) -> tuple[dict, np.ndarray]:
        al, be = x[:, 0], (np.zeros(len(x)) if two_d else x[:, 1])
        L = np.stack([np.sin(al) * np.cos(be), np.sin(al) * np.sin(be), -np.cos(al)], -1)
        if two_d:  # M, N in the xz plane (the paper's Fig. 5)
            th = x[:, 1]
            N = np.stack([np.sin(th), 0 * th, np.cos(th)], -1)
            T = np.stack([np.cos(th), 0 * th, -np.sin(th)], -1)
        else:
            N = ph.spherical(x[:, 2], x[:, 3])[0]
            e1, e2 = ph.spherical(x[:, 2], x[:, 3])[1:]
            T = np.cos(x[:, 4])[:, None] * e1 + np.sin(x[:, 4])[:, None] * e2
        R = np.stack([T, np.cross(N, T), N], 1)
        c, l2, n1, w = L[:, 0], (N * L).sum(-1), N[:, 0], np.cos(al) ** 4
        a = R[:, :, 0] - c[:, None] * np.einsum("nij,nj->ni", R, L)
        bb = -2 * c[:, None] * R[:, :, 0] + (3 * c * c - 1)[:, None] * np.einsum("nij,nj->ni", R, L)
        out = {"rho": np.abs(3 * (-l2 - 2 * n1 * c + 5 * l2 * c * c) * w)}
        for i, si in enumerate("tbn"):
            out[si] = np.abs((l2 * bb[:, i] + 2 * a[:, i] * (n1 - 3 * l2 * c)) * w)
            out["B1" + si] = np.abs(l2 * a[:, i])
            for j, sj in enumerate("tbn"):
                if j >= i:
                    out[si + sj] = (1 if i == j else 2) * np.abs(a[:, i] * a[:, j] * l2 * w)
        out["B1rho"] = np.abs(n1 - 3 * l2 * c)
        return out, (l2 > 0) & (np.abs(al) < math.pi / 2)

    for two_d, dim in ((True, 2), (False, 5)):
        got = {}
        for key in coefs(np.zeros((1, dim)), two_d)[0]:
            def f(x, key=key, two_d=two_d):
                o, ok = coefs(x, two_d)
                return np.where(ok, o[key], -1.0)

            def sample(n, g, dim=dim):
                return g.uniform(-math.pi, math.pi, (n, dim))

            got[key] = certified_max(f, sample, None, rng).value
        for key, v in got.items():
            term = key[2:] if key.startswith("B1") else key
            if two_d and "b" in term:
                continue  # no bitangent in the paper's 2D frame
            bound = sm.B1_COEF[term] if key.startswith("B1") else sm.EQ2_COEF[term]
            where = "2D" if two_d else "3D"
            assert v <= bound * (1 + ROUND), f"{where} {key}: max {v} > coefficient {bound}"
        if two_d:  # the paper's printed values, where they are tight (3 digits)
            for key, paper in (("tt", 1.0), ("tn", 0.77), ("nn", 0.385), ("t", 2.046),
                               ("rho", 3.0), ("B1t", 1.0), ("B1n", 0.5), ("B1rho", 2.0)):
                assert abs(got[key] - paper) < 5e-4 * paper, (key, got[key], paper)


# --------------------------------------------------------------------------- spacing


def test_bilinear_error_at_the_2d_safe_spacing_is_within_eps():
    """Phi interpolated bilinearly from the four lights around a novel light, at the 2D-safe
    spacing, errs by at most eps wherever the cell is lit (the smooth region)."""
    rng = fresh_rng("bilinear")
    z = rng.uniform(1.2, 2.5)
    brdf = GLOSSY
    eps = sm.eps_from_tolerance(16, 1.0)
    b2 = sm.b2_numeric(brdf, z, CONE, seed=int(rng.integers(1 << 30)))
    dq = sm.dq_2d(eps, b2.B2, b2.B2_r)
    arg = b2.argmax
    n = 20000
    # cells near the arg-max light (where the error is largest) and anywhere, deeper points too
    near = rng.uniform(-2, 2, (n, 2)) * dq + np.array(arg["light"][:2])
    lo = np.floor(near / dq) * dq
    u = (near - lo) / dq
    point = np.broadcast_to(arg["point"], (n, 3))
    tilt = _unit(np.array(arg["normal"]) + rng.normal(size=(n, 3)) * 0.02)
    tan = _unit(np.cross(tilt, np.cross(arg["tangent"], tilt)))
    view = np.broadcast_to(arg["view"], (n, 3))

    def phi(qr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        light = np.column_stack([qr, np.zeros(n)])
        d = ph.phi_derivatives(brdf, light, point, tilt, tan, view)
        return d.value, d.valid

    corners = [phi(lo + np.array(o) * dq) for o in ((0, 0), (1, 0), (0, 1), (1, 1))]
    truth, ok = phi(near)
    interp = ((1 - u[:, 0]) * (1 - u[:, 1]) * corners[0][0] + u[:, 0] * (1 - u[:, 1])
              * corners[1][0] + (1 - u[:, 0]) * u[:, 1] * corners[2][0]
              + u[:, 0] * u[:, 1] * corners[3][0])
    for _, v in corners:
        ok &= v
    err = np.abs(interp - truth)[ok]
    assert ok.sum() > n // 2
    assert err.max() <= eps, f"bilinear error {err.max():.4g} > eps {eps:.4g} at dq {dq:.4g}"
    assert err.max() > 0.1 * eps  # the test probes near the worst case, not a flat region
    # the paper's 1D spacing is sqrt 2 larger when B2_q = B2_r (a cone about -z)
    assert sm.dq_paper(eps, max(b2.B2, b2.B2_r)) == pytest.approx(dq * math.sqrt(2), rel=CERT)


def test_dtheta_equals_dq_over_zmin_as_zmin_grows():
    """Sec. 7: with the point light's intensity matching the directional irradiance at
    z_min (I_l = c2 z_min^2), dq / z_min -> dtheta; each z searched independently."""
    rng = fresh_rng("dtheta")
    brdf = _random_lafortune(rng, (3.0, 12.0), lobes=1)
    eps, c2 = sm.eps_from_tolerance(16, 1.0), rng.uniform(0.5, 2.0)
    ref, _ = sm.search(brdf, 1.0, "q", CONE)
    dth = sm.dtheta(eps, ref.value, 1.0, c2)
    for z in (2.0, 8.0, 32.0):
        r, _ = sm.search(brdf, z, "q", CONE, seed=int(rng.integers(1 << 30)))
        dq = math.sqrt(8 * eps / (c2 * z * z * r.value))  # Eq. (3) with c1 = I_l = c2 z^2
        assert abs(dq / z / dth - 1) < CERT, (z, dq / z, dth)
        assert sm.dtheta(eps, r.value, z, c2) == pytest.approx(dth, rel=CERT)


def test_spacing_for_and_views():
    rng = fresh_rng("spacing")
    rho, z = rng.uniform(0.1, 0.3), rng.uniform(1, 3)
    eps = sm.eps_from_tolerance(16, 0.5)
    exact = math.sqrt(8 * eps / (6 * rho / z**4))
    got = sm.spacing_for([Lambert(rho), Lambert(rho / 2)], z, 16, 0.5)
    assert got == pytest.approx(exact, rel=LAMBERT_REL)
    assert sm.spacing_for([Lambert(rho)], z, 16, 0.5, mode="paper") == pytest.approx(
        exact * math.sqrt(2), rel=LAMBERT_REL)
    assert sm.spacing_for([Lambert(rho)], z, 16, 0.5, scales=[2.0]) == pytest.approx(
        exact / math.sqrt(2), rel=LAMBERT_REL)
    with pytest.raises(sm.SamplingError, match="did not converge"):
        sm.spacing_for([BlinnPhong(1.0, 50.0)], z, 16, 0.5)  # unbounded at grazing l = -v
    with pytest.raises(sm.SamplingError):
        sm.spacing_for([Lambert(rho)], -1.0, 16, 0.5)
    dirs = _unit(rng.normal(size=(200, 3)) * 0.2 + [0, 0, -1])
    cone = sm.ViewCone.from_directions(dirs)
    assert np.arccos(dirs @ np.array(cone.axis)).max() <= cone.half_angle
    assert sm.ViewCone.from_directions(_unit(rng.normal(size=(200, 3)))) is None


# --------------------------------------------------------------------------- off-plane


def test_eq7_layers_satisfy_appendix_e():
    rng = fresh_rng("appE")
    for a0 in rng.uniform(0.01, 0.5, 6):
        start, rep = sm.depth_layers(a0)
        end = np.append(start[1:], np.inf)
        assert start[0] == a0 and np.all(np.diff(start) > 0)
        ends = np.where(np.isfinite(end), end, start + 10.0)
        a = start[:, None] + (ends - start)[:, None] * rng.random((1, 64))
        h = rep[:, None]
        assert np.all(a - a**3 <= h + 1e-15) and np.all(h <= a + a**3 + 1e-15)
        # a layer ends (finitely) exactly when it starts at or below the infinity depth
        assert np.all(start[:-1] <= sm.A_INF) and start[-1] > sm.A_INF


def test_infinity_depth_and_the_arccos_edge():
    rng = fresh_rng("ainf")
    assert sm.A_INF == pytest.approx(0.3441, abs=1e-4)
    h_max = 2 / (3 * math.sqrt(3))
    assert abs(sm.A_INF + sm.A_INF**3 - h_max) < 1e-15
    assert float(sm.layer_next(h_max)) == pytest.approx(1 / math.sqrt(3), rel=1e-12)
    edge = sm.layer_next(np.array([h_max * (1 + 1e-16), np.nextafter(h_max, 1), 0.0]))
    assert not np.any(np.isnan(edge)) and edge[2] == 0.0
    assert np.isinf(sm.layer_next(h_max * 1.001))
    h = rng.uniform(0, h_max, 1000)
    x = sm.layer_next(h)
    assert np.all((0 <= x) & (x <= 1 / math.sqrt(3) + 1e-15))
    assert np.abs(x - x**3 - h).max() < RESIDUAL
    assert len(sm.depth_layers(sm.A_INF)[0]) == 2
    assert len(sm.depth_layers(sm.A_INF * 1.0001)[0]) == 1


def test_eq7_matches_bisection_of_eq6_and_the_exponent_is_one_half():
    rng = fresh_rng("eq6")
    eps = sm.eps_from_tolerance(16, rng.uniform(0.5, 2))
    b0, b1 = rng.uniform(1, 9), rng.uniform(5, 50)
    c, z0, modified = rng.uniform(0.3, 1.0), -rng.uniform(0, 1), bool(rng.integers(2))
    k = sm.depth_k(eps, b0, b1, c, modified)
    z_start = rng.uniform(0.03, 0.1) / math.sqrt(k * c)  # radiometric start 0.03..0.1
    start, _ = sm.depth_layers(float(sm.radiometric_depth(z_start, eps, b0, b1, c, modified)))
    checked = 0
    for i in range(len(start) - 1):
        _, a = sm.geometric_depth(start[i], eps, b0, b1, c, modified, z0)
        nxt = sm.depth_layers_bisect(float(a), k, c, z0, 1)
        if len(nxt) < 2 or 1 - 3 * start[i + 1] ** 2 < 1e-2:
            continue  # conditioning of the double root near 1/sqrt(3): both methods lose digits
        got = float(sm.radiometric_depth(nxt[1] * c + z0, eps, b0, b1, c, modified))
        assert abs(got - start[i + 1]) <= 1e-12, (i, got, start[i + 1])
        checked += 1
    assert checked >= len(start) // 2
    # the printed exponent 1/3 gives different layers from the first step on
    a_third = (k * c) ** (1 / 3) * z_start  # the printed exponent
    wrong = float(sm.layer_next(a_third + a_third**3))
    _, a1 = sm.geometric_depth(start[0], eps, b0, b1, c, modified, z0)
    true1 = sm.depth_layers_bisect(float(a1), k, c, z0, 1)
    step_wrong, step_true = wrong / a_third * z_start - z_start, true1[-1] * c + z0 - z_start
    # to first order the ratio is (K |cos phi|)^(-1/3), over 1.2 here (K |cos phi| < 0.55)
    assert step_wrong / step_true > 1.1, (step_wrong, step_true, k * c)


def test_layer_spacing_is_the_depth_error_bound():
    """Eq. (5) and the layers agree: a layer's representative lies Eq. (5)'s |da| beyond
    its start, along the ray; the modified bound is 3x."""
    rng = fresh_rng("eq5")
    eps, b0, b1, c = sm.eps_from_tolerance(16, 1.0), rng.uniform(1, 10), rng.uniform(5, 50), \
        rng.uniform(0.2, 1.0)
    start, rep = sm.depth_layers(float(sm.radiometric_depth(rng.uniform(1, 3), eps, b0, b1, c)))
    z_s, a_s = sm.geometric_depth(start, eps, b0, b1, c, z0=-0.5)
    _, a_r = sm.geometric_depth(rep, eps, b0, b1, c, z0=-0.5)
    np.testing.assert_allclose(a_r - a_s, sm.depth_error_bound(z_s, eps, b0, b1, c), rtol=1e-9)
    assert sm.depth_error_bound(2.0, eps, b0, b1, c, modified=True) == pytest.approx(
        3 * sm.depth_error_bound(2.0, eps, b0, b1, c), rel=1e-15)
    assert sm.depth_error_bound(2.0, eps, b0, b1, -c) == sm.depth_error_bound(2.0, eps, b0, b1, c)


def test_layer_count_cap():
    with pytest.raises(sm.DepthLayerError, match="max_layers"):
        sm.depth_layers(1e-3, max_layers=1000)  # about 1/(4 a0^2) = 250000 layers
    for bad in (0.0, -0.1, math.nan):
        with pytest.raises(sm.DepthLayerError):
            sm.depth_layers(bad)
    with pytest.raises(OffPlaneError, match="cos phi"):
        sm.depth_error_bound(1.0, 0.1, 1.0, 2.0, cos_phi=0.0)
    assert len(sm.depth_layers(0.05)[0]) == pytest.approx(1 / (4 * 0.05**2), rel=0.05)
    # cos phi << 1 (oblique rays): the radiometric depth vanishes and the cap says so
    a0 = float(sm.radiometric_depth(2.0, 0.06, 5.0, 40.0, cos_phi=1e-7))
    with pytest.raises(sm.DepthLayerError, match="cos phi"):
        sm.depth_layers(a0)


# --------------------------------------------------------------------------- scenes


def _scene_field_check(name: str, rng: np.random.Generator) -> float:
    from rif.core.field import LightGrid
    from rif.core.relight import bilinear_weights, relight
    from rif.core.lights import PointLight
    from rif.scenes.scene import gbuffer, load_scene
    from rif.scenes.truth import exposure, synthesize

    scene = load_scene(name)
    scene = scene.with_resolution(scene.camera.width // 4, scene.camera.height // 4)
    gb = gbuffer(scene)
    dq, _ = sm.scene_spacing(scene, gb, tolerance=16.0)
    # a sub-grid around the centre: the bound is per cell, so a part of the plane suffices
    grid = LightGrid.covering((-0.6, 0.6), (-0.6, 0.6), dq)
    assert grid.dq <= dq and grid.dr <= dq
    field = synthesize(scene, grid=grid, gbuf=gb, progress=False)
    eps_g = 16.0
    worst = 0.0
    cov = gb.coverage
    pos, nrm = gb.position[cov], gb.normal[cov]
    for _ in range(50):
        q, r = rng.uniform(-0.6, 0.6, 2)
        light = PointLight((q, r, 0.0))
        truth = exposure(scene, gb, [light])[cov]
        relit = relight(field, [light]).image[cov]
        i0, j0, _, _, _ = bilinear_weights(grid, q, r)
        # the smooth region: pixels lit by all four cell corners and the novel light alike
        cell = [(grid.q[i0 + a], grid.r[j0 + b]) for a in (0, 1) for b in (0, 1)] + [(q, r)]
        lit = np.stack([np.einsum("ij,ij->i", nrm, np.array([x, y, 0.0]) - pos) > 0
                        for x, y in cell])
        smooth = lit.all(axis=0) | (~lit).all(axis=0)
        err = np.abs(relit - truth)[smooth].max() * 255 / scene.i_max
        worst = max(worst, float(err))
    assert worst <= eps_g, f"{name}: error {worst:.3g} greylevels > {eps_g} at dq {dq:.4g}"
    return worst


@pytest.mark.parametrize("name", ["lambert-sphere", "glossy-blob"])
def test_field_at_2d_safe_spacing_relights_within_tolerance(name):
    rng = fresh_rng(f"scene-{name}")
    worst = _scene_field_check(name, rng)
    print(f"{name}: worst error {worst:.3f} greylevels over 50 lights")
