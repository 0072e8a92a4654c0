"""The directional field's B2 (rif.theory.phi.b2_directional) against finite differences
of the sample E = rho(l, v) N·w in its grid coordinate u = w_x / -w_z, and the
directional spacing of rif.theory.sampling.directional_bound."""

import math

import numpy as np

from rif.theory.brdf import parse_brdf
from rif.theory.phi import b2_directional
from rif.theory.sampling import directional_bound, dq_2d, eps_from_tolerance

from tests.helpers import fresh_rng

H = 1e-4  # finite-difference step in u: truncation ~H^2 E'''' , rounding ~1e-16 / H^2
FD_SLACK = 1e-3  # relative: the FD estimate's own error near the maximum


def _frames(rng, n):
    """Random orthonormal frames (t, b, n) with the normal towards the lights (n_z < 0
    half the time it matters) and views in the normal's hemisphere."""
    normal = rng.normal(size=(n, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    t = np.cross(normal, rng.normal(size=(n, 3)))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(normal, t)
    view = rng.normal(size=(n, 3))
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    view *= np.sign(np.einsum("ij,ij->i", view, normal))[:, None]
    return t, b, normal, view


def _sample(brdf, frame, u, v):
    t, b, normal, view = frame
    w = np.stack([u, v, -np.ones_like(u)], axis=-1)
    w /= np.linalg.norm(w, axis=-1, keepdims=True)
    local = lambda x: np.stack([np.einsum("ij,ij->i", x, a) for a in (t, b, normal)], -1)  # noqa: E731
    lw, lv = local(w), local(view)
    return np.where(lw[:, 2] > 0, brdf.value(lw, lv) * lw[:, 2], 0.0), lw[:, 2]


def _fd_max(brdf, rng, n=200000):
    frame = _frames(rng, n)
    u, v = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)
    e0, c0 = _sample(brdf, frame, u, v)
    ep, cp = _sample(brdf, frame, u + H, v)
    em, cm = _sample(brdf, frame, u - H, v)
    smooth = (c0 > 0) & (cp > 0) & (cm > 0) & (np.einsum("ij,ij->i", frame[3], frame[2]) > 0)
    d2 = (ep - 2 * e0 + em) / H**2
    return float(np.abs(d2[smooth]).max())


def test_directional_b2_bounds_finite_differences():
    rng = fresh_rng("directional-b2")
    for spec in ("lambert:0.25", "glossy", "lafortune:-0.8,-0.8,0.9,6+d:0.1"):
        brdf = parse_brdf(spec)
        r = b2_directional(brdf)
        fd = _fd_max(brdf, rng)
        print(f"{spec}: search {r.B2:.6g}, finite differences {fd:.6g}")
        assert r.converged
        assert fd <= r.B2 * (1 + FD_SLACK), f"{spec}: FD max {fd:.6g} above the search {r.B2:.6g}"
        # at the search's own arg-max, finite differences give the value it reports
        a = r.argmax
        n, t = np.array([a["normal"]]), np.array([a["tangent"]])
        frame = (t, np.cross(n, t), n, np.array([a["view"]]))
        (u, v), ax = a["offset_over_z"], "uv".index(a["axis"])
        step = np.array([H, 0.0]) if ax == 0 else np.array([0.0, H])
        e = [_sample(brdf, frame, np.array([u + k * step[0]]), np.array([v + k * step[1]]))[0][0]
             for k in (-1, 0, 1)]
        at_max = abs(e[0] - 2 * e[1] + e[2]) / H**2
        assert math.isclose(at_max, a["value"], rel_tol=FD_SLACK), (
            f"{spec}: FD at the arg-max {at_max:.6g}, the search says {a['value']:.6g}")


def test_lambert_directional_b2_is_rho():
    """E = rho cos(w, N): along u at the normal's own direction, d2E/du2 = -rho, the max."""
    r = b2_directional(parse_brdf("lambert:0.25"))
    assert math.isclose(r.B2, 0.25, rel_tol=1e-6) and math.isclose(r.B2_r, 0.25, rel_tol=1e-6)


def test_directional_bound_spacing():
    brdf = parse_brdf("glossy")
    out = directional_bound(brdf, tolerance=16, i_max=2.0)
    eps = eps_from_tolerance(16, 2.0)
    assert math.isclose(out["du_2d"], dq_2d(eps, out["B2_u"], out["B2_v"]))
    assert math.isclose(out["dtheta_paper"], math.sqrt(8 * eps / out["B2_tilde"]))
    assert out["du_2d"] < out["du_paper"]
