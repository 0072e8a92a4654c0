"""Directional fields (rif.core.directional, rif.core.relight): grid coordinates of
directions, the point-light query, relighting against float64 ground truth (directional
lights converge as O(du^2); point lights from exact depth within the interpolation
bound), sample reproduction, gains and policies."""

import numpy as np
import pytest

import rif
from rif.core.directional import coords_direction, direction_coords, grid_query, point_query
from rif.core.lights import DirectionalLight, LightError, PointLight
from rif.core.relight import relight
from rif.scenes.scene import gbuffer, load_scene
from rif.scenes.truth import exposure, synthesize
from rif.theory.phi import b2_directional

from tests.helpers import fresh_rng, random_field

EPS32 = 2.0**-24  # the samples are float32: each carries this relative rounding
# Eq. (1) in u: |err| <= du^2 B2_u / 8; halving du divides the smooth-region error by 4
# up to where each light falls in its cell (as for point fields, tests/core/test_convergence.py).
RATIO_RANGE = (3.0, 5.0)


def _directional(field: rif.Field) -> rif.Field:
    return rif.Field(field.samples, field.grid, field.camera, field.i_max, depth=field.depth,
                     mask=field.mask, light_kind="directional")


def test_direction_coords_are_where_the_ray_meets_z_minus_1_and_invert():
    rng = fresh_rng("direction-coords")
    w = rng.normal(size=(50, 3))
    w[:, 2] = -np.abs(w[:, 2]) - 1e-3
    uv = direction_coords(w)
    hit = w / -w[:, 2:3]  # the point of the ray along w on z = -1
    np.testing.assert_allclose(uv, hit[:, :2], rtol=1e-14)
    unit = w / np.linalg.norm(w, axis=1, keepdims=True)
    np.testing.assert_allclose(coords_direction(uv[:, 0], uv[:, 1]), unit, atol=1e-14)
    with pytest.raises(LightError):
        direction_coords([0.0, 0.0, 1.0])


def test_grid_query_by_kind():
    d, p, off = DirectionalLight((0.2, -0.1, -1.0)), PointLight((0.3, 0.4, 0.0)), PointLight((0, 0, -1))
    assert grid_query(p, "point") == (0.3, 0.4) and grid_query(off, "point") is None
    assert grid_query(d, "point") is None and grid_query(p, "directional") is None
    np.testing.assert_allclose(grid_query(d, "directional"), (0.2, -0.1), rtol=1e-14)


def test_point_query_reads_the_direction_of_l_minus_a_with_inverse_square_gain():
    rng = fresh_rng("point-query")
    points = rng.uniform(-1, 1, (6, 7, 3)) + np.array([0.0, 0.0, 2.0])
    light = PointLight((*rng.uniform(-1, 1, 2), float(rng.uniform(-1, 2.5))))
    uv, gain, lit = point_query(points, light)
    for idx in np.ndindex(points.shape[:2]):
        delta = np.asarray(light.position) - points[idx]
        assert lit[idx] == (delta[2] < 0)
        if lit[idx]:
            w = delta / np.linalg.norm(delta)
            np.testing.assert_allclose(uv[idx], [w[0] / -w[2], w[1] / -w[2]], rtol=1e-12)
            np.testing.assert_allclose(gain[idx], 1 / np.dot(delta, delta), rtol=1e-12)
        else:
            assert gain[idx] == 0


def test_directional_light_at_a_sample_reproduces_it_bit_exactly():
    rng = fresh_rng("directional-sample")
    field = _directional(random_field(rng))
    g = field.grid
    for i, j in ((0, 0), (g.nq - 1, g.nr - 1), (2, 1)):
        w = coords_direction(g.q[i], g.r[j])
        got = relight(field, [DirectionalLight(tuple(w))]).image
        np.testing.assert_array_equal(got, field.sample(i, j))


def test_constant_field_gives_the_gains_and_policies():
    """Samples all c: interpolation reads c anywhere, so the relit value is the gain:
    E_dir for directional lights, I / |AL|^2 for point lights, also clamped outside."""
    rng = fresh_rng("directional-gains")
    base = random_field(rng, c=1, depth=True)
    c = float(np.float32(0.37))  # exactly what the float32 samples hold
    field = _directional(rif.Field(np.full_like(base.samples, c), base.grid, base.camera, 1.0,
                                   depth=base.depth))
    far = DirectionalLight(tuple(coords_direction(base.grid.q_range[1] + 5, 0.0)), 2.0)
    got = relight(field, [far], dtype=np.float64)
    np.testing.assert_allclose(got.image, c * 2.0, rtol=1e-15)
    assert got.coverage.all()
    zero = relight(field, [far], policy="zero", dtype=np.float64)
    assert not zero.coverage.any() and not zero.image.any()
    light = PointLight((0.2, -0.3, -0.5), 1.5)
    A = field.camera.C + field.depth[..., None].astype(np.float64) * field.camera.rays()
    want = c * 1.5 / np.sum((np.asarray(light.position) - A) ** 2, axis=-1)
    got = relight(field, [light], dtype=np.float64)
    np.testing.assert_allclose(got.image[..., 0], want, rtol=1e-12)
    beyond = PointLight((0.0, 0.0, 5.0))  # beyond every surface point: lights none
    got = relight(field, [beyond], dtype=np.float64)
    assert not got.image.any() and not got.coverage.any()


def test_point_light_on_a_directional_field_needs_depth():
    rng = fresh_rng("directional-no-depth")
    field = _directional(random_field(rng))
    relight(field, [DirectionalLight((0.0, 0.1, -1.0))])  # no depth needed
    with pytest.raises(LightError, match="depth"):
        relight(field, [PointLight((0.0, 0.0, 0.0))])


def _lit_by_corners(scene, gbuf, grid, w):
    """Pixels lit by the direction w and the four samples of its cell."""
    fi, fj = grid.index(*direction_coords(w))
    i0, j0 = min(int(fi), grid.nq - 2), min(int(fj), grid.nr - 2)
    lit = gbuf.coverage & (exposure(scene, gbuf, [DirectionalLight(tuple(w))])[..., 0] > 0)
    for dj in (0, 1):
        for di in (0, 1):
            s = coords_direction(grid.q[i0 + di], grid.r[j0 + dj])
            lit &= exposure(scene, gbuf, [DirectionalLight(tuple(s))])[..., 0] > 0
    return lit


def test_directional_lights_converge_as_du_squared():
    rng = fresh_rng("directional-convergence")
    scene = load_scene("lambert-sphere").with_resolution(40, 30)
    gbuf = gbuffer(scene)
    coarse = rif.LightGrid(-0.8, 0.2, 9, -0.8, 0.2, 9)
    fine = rif.LightGrid(-0.8, 0.1, 17, -0.8, 0.1, 17)
    fields = {g.dq: synthesize(scene, grid=g, gbuf=gbuf, progress=False, light_kind="directional")
              for g in (coarse, fine)}
    worst = {g.dq: 0.0 for g in (coarse, fine)}
    for _ in range(150):
        w = coords_direction(rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8))
        light = DirectionalLight(tuple(w))
        truth = exposure(scene, gbuf, [light])
        mask = _lit_by_corners(scene, gbuf, coarse, w) & _lit_by_corners(scene, gbuf, fine, w)
        for du, field in fields.items():
            err = np.abs(relight(field, [light], dtype=np.float64).image - truth)[..., 0]
            worst[du] = max(worst[du], float(err[mask].max(initial=0.0)))
    ratio = worst[0.2] / worst[0.1]
    print(f"max error du=0.2: {worst[0.2]:.3e}, du=0.1: {worst[0.1]:.3e}, ratio {ratio:.3f}")
    assert worst[0.1] > 0
    assert RATIO_RANGE[0] <= ratio <= RATIO_RANGE[1], f"ratio {ratio:.3f} not in {RATIO_RANGE}"


def test_point_lights_from_exact_depth_match_truth_within_the_interpolation_bound():
    """|err| <= I / |AL|^2 (du^2 B2_u + dv^2 B2_v) / 8 where the cell is lit (N·w is
    linear in (u, v), so four lit corners light the whole cell), B2 the certified
    max of |d2E/du2| of the material over every view, plus the float32 sample rounding."""
    rng = fresh_rng("directional-point-truth")
    scene = load_scene("lambert-sphere").with_resolution(40, 30)
    gbuf = gbuffer(scene)
    grid = rif.LightGrid(-1.2, 0.15, 17, -1.2, 0.15, 17)
    field = synthesize(scene, grid=grid, gbuf=gbuf, progress=False, light_kind="directional")
    b2 = b2_directional(scene.materials[0].brdf)
    assert b2.converged
    depth = np.where(gbuf.coverage, gbuf.depth, np.inf)  # float64, exact
    A = scene.camera.C + np.where(gbuf.coverage, gbuf.depth, 0)[..., None] * scene.camera.rays()
    normal = gbuf.normal
    checked, worst = 0, 0.0
    for _ in range(40):
        power = float(rng.uniform(0.5, 2))
        light = PointLight((*rng.uniform(-1.0, 1.0, 2), float(rng.uniform(-2.0, 0.0))), power)
        uv, gain, lit = point_query(A, light)
        fi, fj = grid.index(uv[..., 0], uv[..., 1])
        inside = (fi >= 0) & (fi < grid.nq - 1) & (fj >= 0) & (fj < grid.nr - 1)
        i0 = np.clip(fi, 0, grid.nq - 2).astype(int)
        j0 = np.clip(fj, 0, grid.nr - 2).astype(int)
        smooth = gbuf.coverage & lit & inside
        for dj in (0, 1):
            for di in (0, 1):
                corner = coords_direction(grid.q[i0 + di], grid.r[j0 + dj])
                smooth &= np.einsum("hwk,hwk->hw", normal, corner) > 0
        truth = exposure(scene, gbuf, [light])[..., 0]
        got = relight(field, [light], dtype=np.float64, depth=depth).image[..., 0]
        bound = power * gain * ((grid.dq**2 * b2.B2 + grid.dr**2 * b2.B2_r) / 8
                                + 2 * EPS32 * field.samples.max())
        err = np.abs(got - truth)
        assert np.all(err[smooth] <= bound[smooth]), (
            f"{light!r}: max error/bound {np.max(err[smooth] / bound[smooth]):.3f}")
        checked += int(smooth.sum())
        worst = max(worst, float(np.max(err[smooth] / bound[smooth], initial=0)))
    print(f"{checked} pixels checked, max error / bound {worst:.3f}")
    assert checked > 1000 and worst > 0.05  # the bound is met, not vacuous
