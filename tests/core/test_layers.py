"""Depth layers for relighting (rif.core.layers): quantisation, tables, modes, and the
off-plane error they give against ground truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

import rif
from rif.core.layers import (
    MAX_LAYERS, LayeredDepth, LayerModeError, LayerTable, auto_table, layer_depth, material_bounds,
    parse_layers, pixel_geometry, quantise, representative_depth,
)
from rif.core.lights import DirectionalLight, PointLight
from rif.theory.offplane import A_INF, layer_next
from rif.core.relight import plane_query, relight, surface_points
from rif.scenes.scene import gbuffer, load_scene
from rif.scenes.truth import exposure, synthesize

from tests.helpers import fresh_rng, random_field

EQ7_ABS = 1e-12  # Eq. (7)'s closed form against its defining cubic, float64 (cos/arccos)
ROUNDTRIP_REL = 1e-12  # a_hat -> (z, a) -> a_hat in float64: a few roundings of O(1) values


def _lambert_sphere(spacing: float = 0.2):
    scene = load_scene("lambert-sphere").with_resolution(64, 48)
    grid = rif.LightGrid.covering(scene.grid.q_range, scene.grid.r_range, spacing)
    return scene, synthesize(scene, grid=grid, progress=False)


def _radiometric(field: rif.Field, table: LayerTable) -> tuple[np.ndarray, np.ndarray]:
    _, z, cos_phi, valid = pixel_geometry(field)
    return z * table.scale(cos_phi), valid


def test_parse_layers():
    assert parse_layers("auto") == "auto" and parse_layers(" EXACT ") == "exact"
    assert parse_layers("7") == 7 and parse_layers(3) == 3
    for bad in ("0", "-2", "many", str(MAX_LAYERS + 1), "2.5"):
        with pytest.raises(LayerModeError, match="--layers"):
            parse_layers(bad)


def test_auto_table_is_eq7_from_the_nearest_radiometric_depth():
    rng = fresh_rng("layers-auto-table")
    field = random_field(rng, nq=3, nr=3, w=20, h=15, c=1, depth=True, mask=True,
                         scale=float(rng.uniform(0.05, 0.5)))
    b0, b1 = float(rng.uniform(0.1, 1)), float(rng.uniform(0.5, 5))
    eps = float(rng.uniform(0.01, 0.1)) * field.i_max
    table = auto_table(field, b0, b1, eps)
    a_hat, valid = _radiometric(field, table)
    # the table starts at the nearest radiometric depth, kappa computed independently
    rays = field.camera.rays()
    z = field.camera.C[2] + np.asarray(field.depth, float) * rays[..., 2]
    c = rays[..., 2]
    kappa = np.sqrt(27 * eps / (4 * (3 * b0 * c + b1)) * c)
    assert table.boundaries[0] == pytest.approx(float((kappa * z)[valid].min()), rel=1e-12)
    start, rep = table.boundaries[:-1], table.representatives
    np.testing.assert_allclose(rep, start + start**3, rtol=1e-15)
    nxt = table.boundaries[1:]
    finite = np.isfinite(nxt)
    np.testing.assert_allclose((nxt - nxt**3)[finite], rep[finite], rtol=0, atol=EQ7_ABS)
    assert table.boundaries[-2] <= a_hat[valid].max() < table.boundaries[-1], "holds the farthest"
    if not finite[-1]:
        assert start[-1] > A_INF or not np.isfinite(layer_next(rep[-1])), "infinite only past a_inf"


def test_quantise_puts_every_pixel_in_its_layer_and_converts_back():
    rng = fresh_rng("layers-quantise")
    field = random_field(rng, nq=3, nr=3, w=24, h=16, c=1, depth=True, mask=True)
    for mode in ("auto", int(rng.integers(2, 9)), 300):
        layered = layer_depth(field, mode)
        table = layered.table
        a_hat, valid = _radiometric(field, table)
        k = layered.index
        assert k.dtype == (np.uint8 if table.count < 255 else np.uint16), (mode, k.dtype)
        assert np.array_equal(k != layered.no_layer, valid)
        kk = k[valid].astype(int)
        lo, hi = table.boundaries[kk], table.boundaries[kk + 1]
        inside = (a_hat[valid] >= lo) & (a_hat[valid] < hi)
        last = (kk == table.count - 1) & (a_hat[valid] >= lo)  # the table's end is inclusive
        assert np.all(inside | last), f"mode {mode}: a pixel outside its layer"
        if isinstance(mode, int):
            assert table.count == mode
            np.testing.assert_allclose(np.diff(table.boundaries), np.diff(table.boundaries)[0],
                                       rtol=1e-9)
        # the representative depth, converted back to a_hat, is the layer's representative
        rep = representative_depth(table, np.where(valid, k.astype(int), -1), field.camera)
        assert np.all(np.isinf(rep[~valid])) and np.all(np.isfinite(rep[valid]))
        rays = field.camera.rays()
        back = (field.camera.C[2] + rep * rays[..., 2]) * table.scale(rays[..., 2])
        np.testing.assert_allclose(back[valid], table.representatives[kk], rtol=ROUNDTRIP_REL)


def test_numpy_relight_takes_a_layered_depth_as_its_representative_depth():
    rng = fresh_rng("layers-array")
    field = random_field(rng, nq=4, nr=3, w=10, h=8, c=3, depth=True, mask=True)
    layered = layer_depth(field, 4)
    lights = [PointLight((0.1, -0.2, -0.7), [1, 0.5, 2]), DirectionalLight((0.2, 0.1, -1), 0.3)]
    a = relight(field, lights, dtype=np.float64, depth=layered)
    b = relight(field, lights, dtype=np.float64, depth=layered.representative_depth())
    exact = relight(field, lights, dtype=np.float64)
    assert np.array_equal(a.image, b.image) and np.array_equal(a.coverage, b.coverage)
    assert np.max(np.abs(a.image - exact.image)) > 0, "quantising the depth changed nothing"
    assert np.array_equal(a.coverage, exact.coverage)


def test_exact_mode_is_the_float_depth_itself():
    rng = fresh_rng("layers-exact")
    field = random_field(rng, nq=2, nr=2, w=6, h=5, c=1, depth=True)
    assert layer_depth(field, "exact") is field.depth
    other = field.depth * 1.5
    np.testing.assert_array_equal(layer_depth(field, "exact", depth=other), other)
    no_depth = random_field(rng, nq=2, nr=2, w=6, h=5, c=1)
    with pytest.raises(rif.errors.InputError, match="need depth"):
        layer_depth(no_depth, "auto")


def test_bounds_come_from_the_scene_the_brdf_or_lambert():
    _, field = _lambert_sphere(0.4)
    b0, b1, where = material_bounds(field)
    assert "lambert-sphere" in where
    assert (b0, b1) == pytest.approx((0.25, 0.5), rel=1e-6)  # Lambert: (rho, 2 rho), App. D
    b0, b1, where = material_bounds(field, brdf="lambert:0.1")
    assert (b0, b1) == pytest.approx((0.1, 0.2), rel=1e-6)
    anonymous = rif.Field(field.samples, field.grid, field.camera, field.i_max,
                          depth=field.depth, mask=field.mask)
    b0, b1, where = material_bounds(anonymous)
    assert "1/pi" in where and (b0, b1) == pytest.approx((1 / math.pi, 2 / math.pi), rel=1e-6)


def test_grazing_rays_cap_the_layer_count_with_a_clear_message():
    rng = fresh_rng("layers-grazing")
    field = random_field(rng, nq=2, nr=2, w=8, h=6, c=1, depth=True)
    # a camera 89.9 degrees off the plane's normal: cos phi ~ 2e-3 on every ray
    tilt = math.radians(89.9)
    R = np.array([[1, 0, 0], [0, math.cos(tilt), math.sin(tilt)],
                  [0, -math.sin(tilt), math.cos(tilt)]]).T
    K = field.camera.K.copy()
    K[0, 0] = K[1, 1] = 2000.0  # narrow field of view: every ray stays grazing
    cam = rif.Camera(K, R, np.array([0.0, 0.0, -0.01]), 8, 6)
    grazing = rif.Field(field.samples, field.grid, cam, field.i_max, depth=field.depth * 100)
    cos_phi = cam.rays()[..., 2]
    assert np.all(np.abs(cos_phi) < 5e-3)
    with pytest.raises(LayerModeError, match=r"cos phi.*--layers N.*exact"):
        layer_depth(grazing, "auto")
    few = layer_depth(grazing, 5)  # a given count still works, and converts back finitely
    assert few.count == 5 and np.all(np.isfinite(few.representative_depth()))


def test_depth_beyond_the_infinity_depth_takes_the_last_layer():
    _, field = _lambert_sphere(0.4)
    layered = layer_depth(field, "auto")
    table = layered.table
    # the last layer [a_n, inf) starts at the first a_n past the infinity depth
    assert not np.isfinite(table.boundaries[-1]) and table.boundaries[-2] > A_INF
    assert table.count == 1 or table.boundaries[-3] <= A_INF
    far = np.where(np.isfinite(field.depth), field.depth * 1e6, np.inf)
    beyond = quantise(field, table, depth=far)
    assert np.all(beyond.index[beyond.valid] == table.count - 1)
    rep = beyond.representative_depth()
    assert np.all(np.isfinite(rep[beyond.valid]))
    out = relight(field, [PointLight((0.3, -0.2, -0.9))], dtype=np.float64, depth=beyond)
    assert np.all(np.isfinite(out.image))


@pytest.mark.parametrize("light_z", [-0.9, -0.3, -2.5])
def test_layered_off_plane_error_against_ground_truth_on_lambert_sphere(light_z):
    """Lights behind the Lambertian sphere, z = -0.9 about -z_min/2 (the paper's worst
    distance). Exact depth: the relight equals E_interp(q*) t^2 and the truth E(q*) t^2,
    so on pixels whose four samples and q* are all lit (no shadow edge, docs/design.md §4)
    the error is within t^2 (dq^2 + dr^2) B2 / 8, B2 = 3 rho / z^4 (Lambert, exact). Auto
    layers add at most the tolerance (16 greylevels, Eq. (5) / App. E)."""
    scene, field = _lambert_sphere(0.2)
    light = PointLight((0.3, -0.2, light_z))
    truth = exposure(scene, gbuffer(scene), [light])[..., 0]
    points, valid = surface_points(field)
    qr, gain, lit = plane_query(points, light)
    z = np.where(valid, points[..., 2], 1.0)
    g = field.grid
    to_grey = 255 / field.i_max
    bound = gain * (g.dq**2 + g.dr**2) * 3 * 0.25 / (8 * z**4) * to_grey
    normal = gbuffer(scene).normal
    fi, fj = g.index(qr[..., 0], qr[..., 1])
    i0 = np.clip(np.floor(fi).astype(int), 0, g.nq - 2)
    j0 = np.clip(np.floor(fj).astype(int), 0, g.nr - 2)
    smooth = valid & lit
    for dj in (0, 1):
        for di in (0, 1):
            s = np.stack([g.q[i0 + di], g.r[j0 + dj], np.zeros_like(z)], axis=-1)
            smooth &= np.einsum("hwk,hwk->hw", normal, s - points) > 0
    assert smooth.sum() > 0.9 * valid.sum()
    exact = np.abs(relight(field, [light], dtype=np.float64).image[..., 0] - truth) * to_grey
    layered = layer_depth(field, "auto")
    quant = np.abs(relight(field, [light], dtype=np.float64, depth=layered).image[..., 0]
                   - truth) * to_grey
    print(f"[lambert-sphere z={light_z}] exact depth: max {exact[valid].max():.3f} greylevels "
          f"(smooth {exact[smooth].max():.3f}, bound {bound[smooth].max():.3f}); "
          f"{layered.count} auto layers: max {quant[valid].max():.3f}")
    assert np.all(exact[smooth] <= bound[smooth]), "exact depth beyond t^2 x interpolation bound"
    assert np.all(quant[smooth] <= 16.0 + bound[smooth]), "auto layers beyond the tolerance"
    assert quant[valid].max() > exact[valid].max(), "quantising the depth changed nothing"


def test_layered_depth_validates_its_parts():
    rng = fresh_rng("layers-validate")
    field = random_field(rng, nq=2, nr=2, w=6, h=5, c=1, depth=True)
    layered = layer_depth(field, 3)
    with pytest.raises(LayerModeError, match="uint8 or uint16"):
        LayeredDepth(layered.index.astype(np.int32), layered.table, field.camera)
    with pytest.raises(LayerModeError, match="beyond the table"):
        LayeredDepth(np.full((5, 6), 7, np.uint8), layered.table, field.camera)
    with pytest.raises(LayerModeError, match="shape"):
        LayeredDepth(layered.index[:4], layered.table, field.camera)
