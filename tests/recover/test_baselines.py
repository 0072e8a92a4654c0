"""PTM and HSH baselines: exact recovery, orthonormality, Lambertian error bound,
training-light reconstruction, stiff data, centre vs per-pixel directions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.polynomial import legendre

import rif
from rif.recover.baselines import MODELS, RIDGE, TERMS, BaselineError, fit, hsh_basis, ptm_basis
from rif.core.lights import DirectionalLight, PointLight

from tests.helpers import fresh_rng

# float32 holds the samples and the coefficients (2^-24 = 6e-8 relative each); on the
# recovery test's 7x7 grid spanning +-1.5 z (lights up to ~65 deg off axis) the design
# matrices have cond(B) <= 20 (HSH3; PTM ~10, HSH2 ~4), so the error is at most about
# 20 x 6e-8 = 1.2e-6 and in practice (rounding errors average) below 3e-7 (measured).
RECOVERY_RTOL = 1e-6
# Evaluating sums K float32-rounded terms, each up to ~3x the largest value: 10x the above.
EVALUATE_RTOL = 1e-5
# Gauss-Legendre in cos(theta) and equispaced azimuths integrate these products exactly
# (polynomials of degree <= 4 in cos(theta), trigonometric degree <= 4 in phi): rounding only.
ORTHO_TOL = 1e-12
# Closed forms vs the textbook definition: float64 rounding of a few operations.
BASIS_ATOL = 1e-12
F32 = 2.0**-24  # float32 unit roundoff
Z0 = -0.5  # camera centre z


def _scene(rng, z_obj, *, half=0.1, px=10, nq=7, span=1.0, jitter=0.0):
    """Camera, grid and per-pixel surface points at z = z_obj +- jitter.

    The object's half-extent is ``half`` at any distance (the field of view follows);
    the lights span ``+-span * z_obj`` in q and r (directions up to ~55 deg off -z).
    """
    fov = math.degrees(2 * math.atan(half / (z_obj - Z0)))
    cam = rif.Camera.looking_down_z(px, px, fov, Z0)
    rays = cam.rays()
    z = z_obj + jitter * rng.uniform(-1, 1, (px, px))
    depth = (z - Z0) / rays[..., 2]
    points = cam.C + depth[..., None] * rays
    step = 2 * span * z_obj / (nq - 1)
    grid = rif.LightGrid(-span * z_obj, step, nq, -span * z_obj, step, nq)
    return cam, grid, depth, points


def _local(vec):
    """World -> PTM/HSH frame, written out: u = x, v = -y, w = -z."""
    return np.stack([vec[..., 0], -vec[..., 1], -vec[..., 2]], axis=-1)


def _directions(points, lights):
    """Unit local directions (..., L, 3) and squared distances (..., L) from points to lights."""
    vec = lights - points[..., None, :]
    d2 = np.sum(vec * vec, axis=-1)
    return _local(vec / np.sqrt(d2)[..., None]), d2


def _field(cam, grid, depth, phi, origins=None):
    """Field whose sample is ``phi(local dirs (H, W, L, 3)) / d^2`` (phi gives (H, W, L, C)).

    Directions and distances are taken from ``origins`` (H, W, 3), default each pixel's
    surface point; a broadcast centre makes data that follows centre mode's assumption.
    """
    points = cam.C + depth[..., None] * cam.rays()
    dirs, d2 = _directions(points if origins is None else origins, grid.positions().reshape(-1, 3))
    e = phi(dirs) / d2[..., None]  # (H, W, L, C)
    samples = np.moveaxis(e, 2, 0).reshape(grid.nr, grid.nq, *e.shape[:2], e.shape[-1])
    return rif.Field(samples.astype(np.float32), grid, cam, i_max=float(samples.max()),
                     depth=depth.astype(np.float32))


def _hsh_reference(dirs, order):
    """HSH from the definition (Gautron et al. 2004): K P_l^|m|(2 cos theta - 1) trig(m phi)."""
    theta = np.arccos(np.clip(dirs[..., 2], -1, 1))
    phi = np.arctan2(dirs[..., 1], dirs[..., 0])
    t = 2 * np.cos(theta) - 1
    out = []
    for l in range(order):
        for m in range(-l, l + 1):
            a = abs(m)
            # associated Legendre without the Condon-Shortley phase
            p = legendre.Legendre.basis(l).deriv(a)(t) * (1 - t * t) ** (a / 2)
            ratio = math.factorial(l - a) / math.factorial(l + a)
            k = math.sqrt((2 * l + 1) / (2 * math.pi) * ratio)
            trig = 1.0 if m == 0 else math.sqrt(2) * (np.cos(m * phi) if m > 0 else np.sin(a * phi))
            out.append(k * p * trig)
    return np.stack(out, axis=-1)


def _ptm_reference(dirs):
    u, v = dirs[..., 0], dirs[..., 1]
    return np.stack([u * u, v * v, u * v, u, v, np.ones_like(u)], axis=-1)


def _reference_basis(model, dirs):
    return _ptm_reference(dirs) if model.startswith("ptm") else _hsh_reference(dirs, int(model[3:]))


def _lambert(normals, rho):
    """phi for E d^2 = rho max(0, N.l): normals (H, W, 3) local, rho (H, W, C)."""
    def phi(d):
        cos = np.maximum(0, np.einsum("hwi,hwli->hwl", normals, d))
        return rho[:, :, None, :] * cos[..., None]
    return phi


def test_hsh_closed_forms_match_the_definition():
    rng = fresh_rng("hsh-definition")
    d = rng.normal(size=(500, 3))
    d[:, 2] = np.abs(d[:, 2])
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    for order in (2, 3):
        got, expect = hsh_basis(d, order), _hsh_reference(d, order)
        np.testing.assert_allclose(got, expect, rtol=0, atol=BASIS_ATOL)
    np.testing.assert_allclose(ptm_basis(d), _ptm_reference(d), rtol=0, atol=BASIS_ATOL)


def test_hsh_is_orthonormal_over_the_hemisphere():
    x, wx = np.polynomial.legendre.leggauss(16)
    x, wx = (x + 1) / 2, wx / 2  # Gauss-Legendre on cos(theta) in [0, 1]
    n_phi = 32
    phi = 2 * np.pi * np.arange(n_phi) / n_phi
    xx, pp = np.meshgrid(x, phi, indexing="ij")
    s = np.sqrt(1 - xx * xx)
    dirs = np.stack([s * np.cos(pp), s * np.sin(pp), xx], axis=-1)
    weight = (wx[:, None] * np.full(n_phi, 2 * np.pi / n_phi))[..., None]  # d omega = d cos d phi
    for order in (2, 3):
        b = hsh_basis(dirs, order)
        gram = np.einsum("xpk,xpj->kj", b * weight, b)
        err = np.abs(gram - np.eye(order * order)).max()
        assert err < ORTHO_TOL, f"order {order}: |G - I| = {err:.3g}"


def _expected(model, true, chroma, origins, light):
    """The generating model's value under a novel light, float64 (H, W, C)."""
    h, w = origins.shape[:2]
    if isinstance(light, DirectionalLight):
        dirs = np.broadcast_to(_local(np.asarray(light.direction)), (h, w, 1, 3))
        scale = np.ones((h, w, 1))
    else:
        dirs, d2 = _directions(origins, np.asarray([light.position]))
        scale = 1 / d2
    v = np.einsum("hwck,hwlk->hwc", true, _reference_basis(model, dirs)) * scale
    return (v * chroma if model == "ptm-lrgb" else v) * light.intensity


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("mode", ["per-pixel", "centre"])
def test_fit_recovers_data_made_from_its_own_basis(model, mode):
    """Samples made from the model's own basis (with 1/d^2 from the same points) are
    recovered; novel point lights at any z and directional lights evaluate to it."""
    rng = fresh_rng(f"recover-{model}-{mode}")
    cam, grid, depth, points = _scene(rng, 0.6, jitter=0.2, span=1.5)
    k, h, w = TERMS[model], *depth.shape
    lrgb = model == "ptm-lrgb"
    true = rng.uniform(-1, 1, (h, w, 1 if lrgb else 3, k))
    true[..., -1 if model.startswith("ptm") else 0] += 3.0  # a positive constant term
    chroma = rng.uniform(0.2, 2.0, (h, w, 3))
    chroma /= chroma.mean(axis=-1, keepdims=True)
    centre = points.reshape(-1, 3).mean(axis=0)
    origins = points if mode == "per-pixel" else np.broadcast_to(centre, points.shape)

    def phi(dirs):
        v = np.einsum("hwck,hwlk->hwlc", true, _reference_basis(model, dirs))
        return v * chroma[:, :, None, :] if lrgb else v

    field = _field(cam, grid, depth, phi, origins)
    got = fit(field, model, direction_mode=mode, centre=centre)
    coef = got.coefficients[..., None, :] if lrgb else got.coefficients
    rel = np.abs(coef - true).max() / np.abs(true).max()
    print(f"{model} {mode}: relative coefficient error {rel:.3g}")
    assert rel < RECOVERY_RTOL, f"{model} {mode}: relative coefficient error {rel:.3g}"
    if lrgb:
        crel = np.abs(got.chroma - chroma).max()
        assert crel < EVALUATE_RTOL, f"chroma error {crel:.3g}"
    lights = [PointLight((0.1, -0.2, -0.9)), PointLight((-0.3, 0.2, 0.3), [1, 2, 0.5]),
              PointLight((0.5, 0.4, 0.0)), DirectionalLight((0.2, -0.3, -1.0), 0.7)]
    for light in lights:
        expect = _expected(model, true, chroma, origins, light)
        err = np.abs(got.evaluate([light]) - expect).max() / np.abs(expect).max()
        assert err < EVALUATE_RTOL, f"{model} {mode} {light!r}: relative error {err:.3g}"


def test_inverse_square_and_directional_limit():
    rng = fresh_rng("inverse-square")
    cam, grid, depth, _ = _scene(rng, 0.6, jitter=0.2)
    field = _field(cam, grid, depth, lambda d: 0.5 + 0.3 * d[..., :1] + 0.2 * d[..., 2:] ** 2)
    centre = fit(field, "hsh3", direction_mode="centre")
    o = centre.centre
    w = np.array([0.2, 0.1, -1.0]) / np.linalg.norm([0.2, 0.1, -1.0])
    near = centre.evaluate(PointLight(tuple(o + 1.0 * w)))
    far = centre.evaluate(PointLight(tuple(o + 2.0 * w)))
    np.testing.assert_allclose(near, 4 * far, rtol=1e-12)  # same direction, 1/d^2 exactly
    directional = centre.evaluate(DirectionalLight(tuple(w)))
    np.testing.assert_allclose(near, directional, rtol=1e-12)  # at d = 1: model(w) * 1
    per_pixel = fit(field, "hsh3")
    d = 1e4
    limit = per_pixel.evaluate(PointLight(tuple(o + d * w))) * d * d
    # Per-pixel directions to a light at distance d differ from w by ~|A - o| / d = 3e-5.
    np.testing.assert_allclose(limit, per_pixel.evaluate(DirectionalLight(tuple(w))), rtol=1e-3)


def test_lrgb_on_one_channel_equals_rgb_and_chroma_averages_one():
    rng = fresh_rng("lrgb")
    cam, grid, depth, _ = _scene(rng, 0.6, jitter=0.2)
    albedo = rng.uniform(0.1, 1, (*depth.shape, 3))
    grey = _field(cam, grid, depth, lambda d: np.maximum(0.2 - d[..., :1] + d[..., 2:], 0))
    rgb = fit(grey, "ptm-rgb")
    lrgb = fit(grey, "ptm-lrgb")
    light = PointLight((0.2, 0.1, -0.3))
    np.testing.assert_array_equal(lrgb.evaluate(light), rgb.evaluate(light))
    assert lrgb.storage_bytes("float16") == rgb.storage_bytes("float16") + 2 * depth.size
    colour = _field(cam, grid, depth, lambda d: albedo[:, :, None, :] * (0.3 + d[..., 2:]))
    c = fit(colour, "ptm-lrgb").chroma
    np.testing.assert_allclose(c.mean(axis=-1), 1.0, atol=1e-6)
    np.testing.assert_allclose(c, albedo / albedo.mean(axis=-1, keepdims=True), rtol=1e-5)


def test_evaluate_at_a_training_light_is_the_least_squares_reconstruction():
    rng = fresh_rng("training-light")
    cam, grid, depth, points = _scene(rng, 0.5, jitter=0.3, nq=5)

    def phi(d):  # smooth in l plus per-sample noise, so the fit is not exact
        return np.cos(3 * d[..., :3]) + rng.uniform(0, 1, (*d.shape[:-1], 3))

    field = _field(cam, grid, depth, phi)
    lights = grid.positions().reshape(-1, 3)
    for model in ("ptm-rgb", "hsh2", "hsh3"):
        got = fit(field, model)
        for _ in range(3):
            j, i = int(rng.integers(grid.nr)), int(rng.integers(grid.nq))
            n = j * grid.nq + i
            image = got.evaluate(PointLight(tuple(lights[n])))
            for y, x in rng.integers(0, depth.shape[0], (4, 2)):
                dirs, d2 = _directions(points[y, x], lights)
                b = _reference_basis(model, dirs)
                y_fit = field.samples[:, :, y, x].reshape(len(lights), -1) * d2[:, None]
                coef = np.linalg.lstsq(b, y_fit, rcond=None)[0]
                expect = (b @ coef)[n] / d2[n]
                # float32 coefficients: 2^-24 relative on each term of the dot product.
                tol = 4 * F32 * (np.abs(b[n]) @ np.abs(coef)) / d2[n]
                assert np.all(np.abs(image[y, x] - expect) <= tol), (model, y, x, j, i)


def _sqrt_minimax(s_lo, s_hi):
    """Error of the best straight line (in s) to sqrt(1 - s) on [s_lo, s_hi]: half the
    largest gap between the concave function and its chord (Chebyshev, 3 alternation points)."""
    s = np.linspace(s_lo, s_hi, 20001)
    f = np.sqrt(1 - s)
    chord = f[0] + (f[-1] - f[0]) * (s - s_lo) / max(s_hi - s_lo, 1e-300)
    return 0.5 * float(np.max(f - chord))


def test_ptm_approximates_a_lambertian_field_within_its_derived_bound():
    """E = rho max(0, N.l) / d^2. Where no light reaches the shadow edge, E d^2 =
    rho (Nu lu + Nv lv + Nw sqrt(1 - s)), s = lu^2 + lv^2, and PTM holds every term but the
    square root, which it can match with a line a + b s to the minimax error delta. So the
    least-squares fit at any light is within (1 + Lambda) rho |Nw| delta of E d^2, Lambda =
    max_row ||B_eval pinv(B_train)||_1 the Lebesgue constant of the per-pixel projection."""
    rng = fresh_rng("lambert-ptm")
    cam, grid, depth, points = _scene(rng, 0.5, jitter=0.1, px=12, nq=9, span=0.8)
    h, w = depth.shape
    tilt = rng.uniform(-0.9, 0.9, (h, w, 2))  # some tilts reach the shadow edge
    normals = np.concatenate([tilt, np.ones((h, w, 1))], axis=-1)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)  # local frame: facing the lights
    rho = rng.uniform(0.3, 1.0, (h, w, 3))
    field = _field(cam, grid, depth, _lambert(normals, rho))
    train = grid.positions().reshape(-1, 3)
    novel = np.stack([rng.uniform(*grid.q_range, 60), rng.uniform(*grid.r_range, 60),
                      rng.uniform(-0.3, 0.0, 60)], axis=-1)
    td, _ = _directions(points, train)
    nd, nd2 = _directions(points, novel)
    lit = np.ones((h, w), bool)
    for d in (td, nd):
        lit &= np.einsum("hwi,hwli->hwl", normals, d).min(-1) > 0
    assert 0.2 < lit.mean() < 0.95, f"the test needs both kinds of pixel, lit {lit.mean():.2f}"

    got = fit(field, "ptm-rgb")
    approx = np.stack([got.evaluate(PointLight(tuple(p))) for p in novel], axis=2)  # (H, W, L, C)
    truth = _lambert(normals, rho)(nd) / nd2[..., None]
    g = 255 / field.i_max
    err = np.abs(approx - truth).max(axis=-1) * g  # greylevels (H, W, L)

    bt, be = _ptm_reference(td), _ptm_reference(nd)
    lebesgue = np.abs(be @ np.linalg.pinv(bt)).sum(-1).max(-1)  # (H, W)
    s = np.concatenate([td, nd], axis=2)[..., :2]
    s = np.sum(s * s, axis=-1)
    delta = np.vectorize(_sqrt_minimax)(s.min(-1), s.max(-1))
    slack = 8 * F32 * rho.max(-1)  # float32 samples and coefficients
    bound = (1 + lebesgue) * (rho.max(-1) * normals[..., 2] * delta + slack)
    bound = bound[..., None] / nd2 * g
    ratio = (err / bound)[lit]
    # Shadow-edge pixels are reported, not bounded: the kink at N.l = 0 is outside the
    # derivation (measured: up to ~1.7% of their light/pixel pairs exceed the smooth bound).
    print(f"PTM Lambertian, lit pixels: max {err[lit].max():.3f} mean {err[lit].mean():.3f} "
          f"greylevels, bound {bound[lit].max():.3f}, worst err/bound {ratio.max():.3f}; "
          f"shadow-edge pixels: max {err[~lit].max():.2f} mean {err[~lit].mean():.3f}, "
          f"over the smooth bound {(err[~lit] > bound[~lit]).mean():.2%}")
    assert ratio.max() <= 1.0, f"PTM error above its derived bound by x{ratio.max():.3f}"


def test_stiff_lobe_and_pixels_with_no_light_above_the_horizon_stay_finite():
    rng = fresh_rng("stiff")
    cam, grid, depth, _ = _scene(rng, 0.6, jitter=0.2)
    depth = depth.copy()
    dead = rng.random(depth.shape) < 0.2
    depth[dead] = rng.uniform(0.05, 0.45, dead.sum())  # A_z < 0: behind the light plane
    lobe = _local(np.array([0.1, 0.2, -1.0]) / np.linalg.norm([0.1, 0.2, -1.0]))

    def phi(d):  # a Phong-like lobe with exponent 1000 (values from 1 down to ~1e-200)
        return np.exp(1000 * (np.einsum("hwli,i->hwl", d, lobe) - 1))[..., None] * [1.0, 0.5, 0.1]

    field = _field(cam, grid, depth, phi)
    points_z = (cam.C + depth[..., None] * cam.rays())[..., 2]
    assert np.array_equal(points_z <= 0, dead)
    lights = [PointLight((0.05, 0.1, 0.0)), DirectionalLight((0.0, 0.0, -1.0))]
    for model in MODELS:
        for mode in ("per-pixel", "centre"):
            got = fit(field, model, direction_mode=mode)
            assert np.all(np.isfinite(got.coefficients)), (model, mode)
            image = got.evaluate(lights)
            assert np.all(np.isfinite(image)), (model, mode)
            assert image.max() > 0, (model, mode)
            if mode == "per-pixel":
                assert np.all(got.coefficients[dead] == 0), model
                assert np.all(image[dead] == 0), model
    assert RIDGE < F32  # the ridge stays below float32 resolution of a well-posed fit


def _mode_gap(rng, z_obj):
    """Greylevels between per-pixel and centre fits (and each against truth), Lambertian."""
    cam, grid, depth, points = _scene(rng, z_obj, half=0.1, jitter=0.1, px=10, nq=7, span=0.8)
    h, w = depth.shape
    normals = np.concatenate([rng.uniform(-0.3, 0.3, (h, w, 2)), np.ones((h, w, 1))], axis=-1)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    rho = np.full((h, w, 1), 0.8)
    field = _field(cam, grid, depth, _lambert(normals, rho))
    per, cen = fit(field, "ptm-rgb"), fit(field, "ptm-rgb", direction_mode="centre")
    qr = rng.uniform(-0.5 * z_obj, 0.5 * z_obj, (8, 2))
    lights = [PointLight((x, y, -z_obj * 0.5)) for x, y in qr]
    g = 255 / field.i_max
    gap = max(np.abs(per.evaluate(x) - cen.evaluate(x)).max() for x in lights) * g
    nd, nd2 = _directions(points, np.array([x.position for x in lights]))
    truth = _lambert(normals, rho)(nd) / nd2[..., None]
    err = [np.abs(np.stack([f.evaluate(x) for x in lights], 2) - truth).max() * g
           for f in (per, cen)]
    return gap, err


def test_centre_and_per_pixel_directions_differ_close_and_agree_far():
    """Object half-extent 0.1 (depth +-0.1) at distance z: centre directions are off by
    up to ~0.1 / z rad and distances by the same fraction. Measured (PTM, Lambertian, 8
    lights at z = -z/2): near (z = 0.3) the fits part by 9-17 greylevels and the centre
    fit's error is 4-6x the per-pixel one; far (z = 100) they part by 0.06 greylevels."""
    rng = fresh_rng("centre-vs-pixel")
    near_gap, near_err = _mode_gap(rng, 0.3)
    far_gap, far_err = _mode_gap(rng, 100.0)
    print(f"near z=0.3: gap {near_gap:.2f} gl, error per-pixel {near_err[0]:.2f} "
          f"centre {near_err[1]:.2f}; far z=100: gap {far_gap:.4f} gl, error per-pixel "
          f"{far_err[0]:.4f} centre {far_err[1]:.4f}")
    assert near_gap > 5.0, f"near object: the modes should differ, gap {near_gap:.3g} greylevels"
    assert near_err[1] > 3 * near_err[0], "near object: centre directions should be the worse"
    assert far_gap < 0.25, f"far object: modes should agree, gap {far_gap:.3g} greylevels"


def test_bad_input_is_refused():
    rng = fresh_rng("bad-input")
    cam, grid, depth, _ = _scene(rng, 0.6)
    field = _field(cam, grid, depth, lambda d: d[..., 2:])
    no_depth = rif.Field(field.samples, grid, cam, field.i_max)
    with pytest.raises(BaselineError, match="per-pixel"):
        fit(no_depth, "ptm-rgb")
    with pytest.raises(BaselineError, match="centre"):
        fit(no_depth, "ptm-rgb", direction_mode="centre")
    with pytest.raises(BaselineError, match="z > 0"):
        fit(field, "hsh2", direction_mode="centre", centre=(0, 0, -1))
    with pytest.raises(BaselineError, match="model"):
        fit(field, "ptm")
    with pytest.raises(BaselineError, match="float16 or float32"):
        fit(field, "hsh2").storage_bytes("float64")
    via_axis = fit(no_depth, "hsh2", direction_mode="centre", centre_depth=1.1)
    np.testing.assert_allclose(via_axis.centre, [0, 0, 0.6])
    assert via_axis.storage_bytes("float16") * 2 == via_axis.storage_bytes("float32")
