"""Depth recovery by layer search (paper Sec. 5.1)."""

from __future__ import annotations

import json
import os
import time
from dataclasses import replace

import numpy as np
import pytest

import rif
from app.cli import main
from rif.core.layers import LayerTable
from rif.recover.depth import (
    DepthError,
    candidate_depths,
    fit_scores,
    recover_depth,
    refine_points,
    uniform_layers,
)
from rif.io.fieldfile import read_field, write_field
from rif.io.images import read_image

from tests.helpers import fresh_rng

RHO = 1.0 / np.pi  # Lambertian albedo of the analytic scenes
# Required share of covered pixels whose recovered layer is the true one.
LAYER_ACCURACY = 0.95
# With 1-greylevel Gaussian noise (the brief's robustness target).
NOISY_LAYER_ACCURACY = 0.90
# float64 fit of exact float32 samples: b is recovered to float32 rounding of E.
FIT_RTOL = 1e-5


def lambert_field(cam: rif.Camera, grid: rif.LightGrid, a: np.ndarray, normals: np.ndarray,
                  hit: np.ndarray, rho: float = RHO, i_max: float | None = None) -> rif.Field:
    """The closed-form Lambertian field of surface points ``C + a V_hat`` with ``normals``."""
    A = cam.C + np.where(hit, a, 0.0)[..., None] * cam.rays()
    D = grid.positions()[:, :, None, None, :] - A[None, None]
    d2 = (D * D).sum(-1)
    ndl = (normals[None, None] * D).sum(-1) / np.sqrt(d2)
    E = np.where(hit, rho * np.maximum(ndl, 0.0) / d2, 0.0)[..., None].astype(np.float32)
    i_max = float(E.max()) if i_max is None else i_max
    depth = np.where(hit, a, np.inf).astype(np.float32)
    return rif.Field(E, grid, cam, i_max, depth=depth, mask=hit, meta={"scene": "analytic"})


def sphere_field(centre=(0.0, 0.0, 1.2), radius=0.5, w=48, h=36, n=9) -> rif.Field:
    cam = rif.Camera.looking_down_z(w, h, 40.0, -1.0)
    rays, S = cam.rays(), np.asarray(centre, float)
    oc = cam.C - S
    bq = np.einsum("hwi,i->hw", rays, oc)
    disc = bq ** 2 - (oc @ oc - radius ** 2)
    hit = disc > 0
    a = np.where(hit, -bq - np.sqrt(np.where(hit, disc, 0.0)), np.inf)
    normals = (cam.C + np.where(hit, a, 0.0)[..., None] * rays - S) / radius
    grid = rif.LightGrid(-1.0, 0.25, n, -1.0, 0.25, n)
    return lambert_field(cam, grid, a, normals, hit)


def plane_field(z_star: float, normal, w=32, h=24) -> rif.Field:
    cam = rif.Camera.looking_down_z(w, h, 40.0, -1.0)
    rays = cam.rays()
    nrm = np.asarray(normal, float) / np.linalg.norm(normal)
    # plane through (0, 0, z_star) with normal nrm: a = nrm.((0,0,z*) - C) / nrm.V
    a = (nrm @ (np.array([0.0, 0.0, z_star]) - cam.C)) / (rays @ nrm)
    grid = rif.LightGrid(-1.0, 0.25, 9, -1.0, 0.25, 9)
    return lambert_field(cam, grid, a, np.broadcast_to(nrm, rays.shape), np.ones((h, w), bool))


def true_layers(field: rif.Field, layers: LayerTable) -> np.ndarray:
    cos_phi = field.camera.rays()[..., 2]
    return layers.layer_of(field.camera.C[2] + field.depth.astype(np.float64) * cos_phi, cos_phi)


def layer_accuracy(field: rif.Field, result, layers: LayerTable) -> float:
    m = field.mask
    return float(np.mean(result.layer[m] == true_layers(field, layers)[m]))


def with_noise(field: rif.Field, rng: np.random.Generator, greylevels: float) -> rif.Field:
    sigma = greylevels / 255.0 * field.i_max
    noisy = field.samples + rng.normal(0.0, sigma, field.samples.shape).astype(np.float32)
    return rif.Field(np.maximum(noisy, 0.0), field.grid, field.camera, field.i_max,
                     depth=field.depth, mask=field.mask, meta=field.meta)


def test_fit_recovers_albedo_normal_with_shadowed_samples():
    rng = fresh_rng("fit")
    A = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(0.6, 1.2)])
    # tilted 55-70 degrees from -z: the horizon crosses the light square 0.2-0.9 from A
    theta, phi = np.radians(rng.uniform(55, 70)), rng.uniform(0, 2 * np.pi)
    n = np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), -np.cos(theta)])
    lights = np.concatenate([rng.uniform(-1.5, 1.5, (60, 2)), np.zeros((60, 1))], axis=1)
    D = lights - A
    d = np.linalg.norm(D, axis=1)
    E = (RHO * np.maximum(D @ n / d, 0) / d ** 2).astype(np.float32).astype(np.float64)
    shadowed = E == 0
    assert 3 < shadowed.sum() < 57, "the draw must mix lit and shadowed samples"
    X = (D / d[:, None] ** 3).T[:, None, :]  # (3, P=1, M)
    score, b = fit_scores(E[None], (E > 0)[None], X)
    np.testing.assert_allclose(b[0], RHO * n, rtol=FIT_RTOL, atol=FIT_RTOL * RHO)
    assert score[0] < (FIT_RTOL * E.max()) ** 2 * E.size
    # a plain fit of every sample (zeros included) is biased: the reason for the hinge
    naive = np.linalg.lstsq(X[:, 0].T, E, rcond=None)[0]
    assert np.linalg.norm(naive - RHO * n) > 10 * FIT_RTOL * RHO


def test_trim_ignores_a_highlight():
    rng = fresh_rng("trim")
    A = np.array([0.0, 0.0, 1.0])
    n = np.array([0.0, 0.0, -1.0])
    lights = np.concatenate([rng.uniform(-1, 1, (40, 2)), np.zeros((40, 1))], axis=1)
    D = lights - A
    d = np.linalg.norm(D, axis=1)
    E = RHO * (D @ n / d) / d ** 2
    E[rng.integers(40)] *= 4.0  # one glossy highlight
    X = (D / d[:, None] ** 3).T[:, None, :]  # (3, P=1, M)
    plain, b_plain = fit_scores(E[None], (E > 0)[None], X)
    trimmed, b_trim = fit_scores(E[None], (E > 0)[None], X, trim_k=np.array([2]))
    np.testing.assert_allclose(b_trim[0], RHO * n, atol=1e-9)
    assert trimmed[0] < 1e-18 < plain[0]
    assert np.linalg.norm(b_plain[0] - RHO * n) > 1e-3


def test_layers_table_and_refine_points():
    layers = uniform_layers(0.5, 2.0, 6)
    assert layers.count == 6
    np.testing.assert_allclose(layers.representatives, 0.625 + 0.25 * np.arange(6))
    z = np.array([0.49, 0.5, 0.74, 0.76, 1.99, 2.0])
    assert layers.layer_of(z, np.ones(6)).tolist() == [-1, 0, 0, 1, 5, -1]
    pts, idx = refine_points(layers, np.array([0, 3, 5]), 3)
    assert pts.shape == idx.shape == (3, 9)
    assert np.all(np.isnan(pts[0, :3])) and np.all(np.isnan(pts[2, 6:]))
    np.testing.assert_allclose(pts[1], 1.0 + 0.25 * (np.arange(9) + 0.5) / 3)
    assert idx[1].tolist() == [2, 2, 2, 3, 3, 3, 4, 4, 4]
    good = ~np.isnan(pts)
    assert np.array_equal(layers.layer_of(pts[good], np.ones(good.sum())), idx[good])
    with pytest.raises(DepthError, match="0 < z_min < z_max"):
        uniform_layers(2.0, 1.0, 4)
    with pytest.raises(DepthError, match="--zrange"):
        candidate_depths(sphere_field(w=8, h=6), 8)


def test_analytic_sphere_layers():
    field = sphere_field()
    layers = uniform_layers(0.5, 2.0, 24)
    result = recover_depth(field, layers)
    acc = layer_accuracy(field, result, layers)
    err = np.abs(result.depth[field.mask] - field.depth[field.mask])
    thickness = 1.5 / 24 / field.camera.rays()[..., 2].min()
    print(f"analytic sphere: layer accuracy {acc:.4f}, median |da| {np.median(err):.4g}, "
          f"layer thickness along the ray <= {thickness:.4g}")
    assert acc >= LAYER_ACCURACY
    assert np.all(np.isinf(result.depth[~field.mask])) and np.all(result.layer[~field.mask] == -1)
    assert np.all(result.confidence[~field.mask] == 0)
    # a colour field (albedo per channel) is searched on its channel mean: same layers
    colour = replace(field, samples=field.samples * np.float32([0.3, 0.6, 0.9]))
    acc_rgb = layer_accuracy(colour, recover_depth(colour, layers), layers)
    print(f"colour version: layer accuracy {acc_rgb:.4f}")
    assert acc_rgb >= LAYER_ACCURACY


def test_plane_at_known_depth():
    rng = fresh_rng("plane")
    layers = uniform_layers(0.4, 2.0, 16)
    k = int(rng.integers(2, 14))
    lo, hi = layers.boundaries[k], layers.boundaries[k + 1]
    z_star = float(lo + rng.uniform(0.25, 0.75) * (hi - lo))  # inside layer k, off its edges
    tilt = rng.normal(0.0, 0.15, 2)
    field = plane_field(z_star, (tilt[0], tilt[1], -1.0))
    result = recover_depth(field, layers)
    truth = true_layers(field, layers)
    inside = truth >= 0  # a tilted plane may leave the table's z range at the corners
    acc = float(np.mean(result.layer[inside] == truth[inside]))
    centre = result.layer[field.shape[0] // 2, field.shape[1] // 2]
    print(f"plane z*={z_star:.4f} (layer {k}), tilt {tilt}: layer accuracy {acc:.4f} over "
          f"{inside.sum()} px in the table; centre pixel layer {centre}")
    assert acc >= LAYER_ACCURACY
    assert centre == truth[field.shape[0] // 2, field.shape[1] // 2]
    assert np.all(np.isin(result.layer[~inside], [0, layers.count - 1]))  # the nearest end


@pytest.fixture(scope="module")
def lambert_sphere():
    """``lambert-sphere`` at 48x36 with a 9x9 light grid (spacing 0.5 over its [-2, 2]^2),
    and 16 layers over [1.8, 4.2], the sphere's z range (2, 4) with a margin."""
    from rif.scenes.scene import load_scene
    from rif.scenes.truth import synthesize

    scene = load_scene("lambert-sphere").with_resolution(48, 36)
    scene = scene.with_grid(rif.LightGrid.covering(scene.grid.q_range, scene.grid.r_range, 0.5))
    return synthesize(scene, progress=False), uniform_layers(1.8, 4.2, 16)


def test_lambert_sphere_layers(lambert_sphere):
    field, layers = lambert_sphere
    t0 = time.perf_counter()
    result = recover_depth(field, layers)
    seconds = time.perf_counter() - t0
    acc = layer_accuracy(field, result, layers)
    err = np.abs(result.depth[field.mask] - field.depth[field.mask])
    print(f"lambert-sphere 48x36, 81 lights, 16 layers: layer accuracy {acc:.4f}, "
          f"median |da| {np.median(err):.4g}, max {err.max():.4g}, {seconds:.2f} s")
    assert acc >= LAYER_ACCURACY
    assert np.all(result.determined[field.mask])


def test_representative_depth_is_in_its_layer(lambert_sphere):
    field, layers = lambert_sphere
    result = recover_depth(field, layers, subdivide=1)
    rep = result.representative_depth(field.camera)
    m = field.mask
    cos_phi = field.camera.rays()[..., 2]
    z_rep = field.camera.C[2] + rep.astype(np.float64) * cos_phi
    assert np.array_equal(layers.layer_of(z_rep, cos_phi)[m], result.layer[m])
    np.testing.assert_allclose(rep[m], result.depth[m], rtol=1e-6)  # subdivide=1: reps
    assert np.all(np.isinf(rep[~m]))


def test_trim_handles_highlights(lambert_sphere):
    """A Blinn lobe on a Lambertian base (lambert-sphere's geometry): trimmed least
    squares recovers the layers the plain fit loses to the highlights."""
    from rif.theory.brdf import parse_brdf
    from rif.scenes.scene import Material, load_scene
    from rif.scenes.truth import synthesize

    _, layers = lambert_sphere
    scene = load_scene("lambert-sphere").with_resolution(48, 36)
    scene = replace(scene.with_grid(rif.LightGrid.covering((-2, 2), (-2, 2), 0.4)),
                    materials=(Material("shiny", parse_brdf("blinn:0.3,50+d:0.25"), np.ones(3)),))
    field = synthesize(scene, progress=False)
    plain = recover_depth(field, layers)
    trimmed = recover_depth(field, layers, trim=0.2)
    truth = true_layers(field, layers)[field.mask]
    acc_plain, acc_trim = (float(np.mean(r.layer[field.mask] == truth)) for r in (plain, trimmed))
    near_trim = float(np.mean(np.abs(trimmed.layer[field.mask].astype(int) - truth) <= 1))
    print(f"blinn sphere: exact layer plain {acc_plain:.3f}, trim 0.2 {acc_trim:.3f}; "
          f"within one layer (trim) {near_trim:.3f}")
    assert acc_trim > acc_plain + 0.1  # measured 0.94 vs 0.68
    assert near_trim >= LAYER_ACCURACY


@pytest.mark.parametrize("tolerance", [16.0, 1.0])
def test_lambert_sphere_auto_layers(lambert_sphere, tolerance):
    """The paper's layers (Eq. 6/7) for an unknown BRDF (Lambertian, rho = 1/pi), at the
    default 16 greylevels and at 1 (a table ~16x finer)."""
    from rif.theory.offplane import radiometric_depth
    from rif.theory.sampling import eps_from_tolerance

    field, _ = lambert_sphere
    layers = candidate_depths(field, "auto", (1.8, 4.2), tolerance=tolerance)
    eps = eps_from_tolerance(tolerance, field.i_max)
    for c in (0.9, 0.97, 1.0):
        assert layers.scale(np.array(c)) == pytest.approx(
            radiometric_depth(1.0, eps, 1 / np.pi, 2 / np.pi, c), rel=1e-12)
    truth = true_layers(field, layers)[field.mask]
    assert len(np.unique(truth)) >= 3, "the test needs the sphere to span several layers"
    result = recover_depth(field, layers)
    acc = layer_accuracy(field, result, layers)
    print(f"lambert-sphere, auto layers ({layers.count}, {layers.source}): "
          f"true layers {np.unique(truth).tolist()}, accuracy {acc:.4f}")
    assert acc >= LAYER_ACCURACY


def test_noise_robustness(lambert_sphere):
    """1-greylevel Gaussian noise (sigma = I_max / 255), clipped at 0 like a sensor."""
    rng = fresh_rng("noise")
    clean, layers = lambert_sphere
    field = with_noise(clean, rng, 1.0)
    result = recover_depth(field, layers, shadow_greylevels=3.0)
    acc = layer_accuracy(field, result, layers)
    err = np.abs(result.depth[field.mask] - field.depth[field.mask])
    print(f"lambert-sphere, 1-greylevel noise at I_max {field.i_max}: layer accuracy "
          f"{acc:.4f}, median |da| {np.median(err):.4g}")
    assert acc >= NOISY_LAYER_ACCURACY


def test_confidence_lower_in_shadow():
    rng = fresh_rng("shadow")
    field = with_noise(sphere_field(), rng, 1.0)
    result = recover_depth(field, uniform_layers(0.5, 2.0, 24), shadow_greylevels=3.0)
    lit_share = (field.samples[..., 0] > 3.0 / 255 * field.i_max).mean(axis=(0, 1))
    m = field.mask
    shadowed, lit = m & (lit_share < 0.5), m & (lit_share > 0.9)
    assert shadowed.sum() > 20 and lit.sum() > 20
    c_sh, c_lit = result.confidence[shadowed].mean(), result.confidence[lit].mean()
    print(f"confidence: mostly shadowed {c_sh:.3f} ({shadowed.sum()} px), "
          f"mostly lit {c_lit:.3f} ({lit.sum()} px)")
    assert c_sh < c_lit


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_round_trip(tmp_path, capsys):
    field = sphere_field(w=24, h=18, n=7)
    src = tmp_path / "in.exr"
    write_field(src, rif.Field(field.samples, field.grid, field.camera, field.i_max,
                               mask=field.mask, meta={"scene": "analytic"}))
    out, conf = tmp_path / "out.exr", tmp_path / "conf.exr"
    code, stdout, _ = _run(["depth", str(src), "-o", str(out), "--layers", "16",
                            "--zrange", "0.5,2", "--confidence", str(conf), "--json"], capsys)
    assert code == 0
    assert code == 0
    figures = json.loads(stdout)
    assert figures["layers"] == 16 and figures["covered"] == int(field.mask.sum())
    back = read_field(out)
    assert back.depth is not None and np.array_equal(back.mask, field.mask)
    assert np.all(np.isfinite(back.depth[field.mask])) and np.all(np.isinf(back.depth[~field.mask]))
    np.testing.assert_array_equal(back.samples, field.samples)
    assert back.meta["depth_recovery"]["layers"]["count"] == 16
    assert 0 < back.meta["depth_confidence"]["confidence_mean"] <= 1
    image, _ = read_image(conf)
    assert image.shape == (18, 24, 1) and 0 <= image.min() and image.max() <= 1
    # the recovered field again: its depth now serves as the reference
    code, stdout, _ = _run(["depth", str(out), "-o", str(tmp_path / "again.exr"),
                            "--layers", "16", "--zrange", "0.5,2", "--json"], capsys)
    assert code == 0 and json.loads(stdout)["reference"]["layer_agreement"] == 1.0
    # auto layers (Eq. 6/7) up to infinity, human-readable output
    code, stdout, _ = _run(["depth", str(src), "-o", str(tmp_path / "auto.exr"),
                            "--zrange", "0.5,inf", "--tolerance", "4"], capsys)
    assert code == 0 and "Eq. (6)/(7)" in stdout
    assert read_field(tmp_path / "auto.exr").meta["depth_recovery"]["layers"]["space"] == \
        "radiometric"


def test_cli_bad_input_leaves_output(tmp_path, capsys):
    out = tmp_path / "out.exr"
    out.write_bytes(b"keep me")
    bad = tmp_path / "bad.exr"
    bad.write_bytes(b"not an exr")
    cases = [
        [str(bad), "-o", str(out), "--zrange", "0.5,2"],
        [str(tmp_path / "missing.exr"), "-o", str(out)],
        [str(bad), "-o", str(out), "--layers", "zero"],
        [str(bad), "-o", str(out), "--zrange", "2,1"],
        [str(bad), "-o", str(tmp_path / "out.png"), "--zrange", "0.5,2"],
    ]
    for argv in cases:
        code, _, err = _run(["depth", *argv], capsys)
        assert code == 2, (argv, err)
        assert err.count("\n") == 1 and "error" in err
        assert out.read_bytes() == b"keep me"
    # a valid field without a recorded depth range and no --zrange
    src = tmp_path / "in.exr"
    small = sphere_field(w=8, h=6, n=3)
    write_field(src, rif.Field(small.samples, small.grid, small.camera, small.i_max))
    code, _, err = _run(["depth", str(src), "-o", str(out), "--layers", "8"], capsys)
    assert code == 2 and "--zrange" in err and out.read_bytes() == b"keep me"
    for bad_option in (["--trim", "0.7"], ["--subdivide", "0"], ["--shadow", "-1"]):
        code, _, err = _run(["depth", str(src), "-o", str(out), "--layers", "8",
                             "--zrange", "0.5,2", *bad_option], capsys)
        assert code == 2 and bad_option[0][2:] in err, (bad_option, err)
        assert out.read_bytes() == b"keep me"
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".")]
