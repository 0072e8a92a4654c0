"""NumPy reference relighting: bilinear interpolation, superposition, policies."""

import numpy as np
import pytest

import rif
from rif.core.lights import LightError, PointLight
from rif.core.relight import bilinear_weights, relight

from tests.helpers import fresh_rng, random_field


def test_exactly_at_a_sample_is_bit_exact():
    rng = fresh_rng("at-sample")
    field = random_field(rng)
    for _ in range(10):
        i, j = int(rng.integers(field.grid.nq)), int(rng.integers(field.grid.nr))
        light = PointLight((field.grid.q[i], field.grid.r[j], 0.0))
        out = relight(field, [light]).image
        assert np.array_equal(out, field.sample(i, j)), (i, j)


def test_bilinear_matches_float64_formula():
    rng = fresh_rng("bilinear")
    field = random_field(rng, c=1)
    g = field.grid
    s = field.samples.astype(np.float64)
    for _ in range(20):
        q = rng.uniform(*g.q_range)
        r = rng.uniform(*g.r_range)
        fi, fj = (q - g.q0) / g.dq, (r - g.r0) / g.dr
        i0, j0 = min(int(fi), g.nq - 2), min(int(fj), g.nr - 2)
        tq, tr = fi - i0, fj - j0
        expect = ((1 - tq) * (1 - tr) * s[j0, i0] + tq * (1 - tr) * s[j0, i0 + 1]
                  + (1 - tq) * tr * s[j0 + 1, i0] + tq * tr * s[j0 + 1, i0 + 1])
        got = relight(field, [PointLight((q, r, 0))], dtype=np.float64).image
        np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12)


def test_superposition_equals_sum_of_single_lights():
    rng = fresh_rng("superposition")
    field = random_field(rng)
    g = field.grid
    a = PointLight((rng.uniform(*g.q_range), rng.uniform(*g.r_range), 0), rng.uniform(0.1, 2, 3))
    b = PointLight((rng.uniform(*g.q_range), rng.uniform(*g.r_range), 0), rng.uniform(0.1, 2))
    both = relight(field, [a, b], dtype=np.float64).image
    summed = relight(field, [a], dtype=np.float64).image + relight(field, [b], dtype=np.float64).image
    np.testing.assert_allclose(both, summed, rtol=1e-13, atol=0)
    assert not np.allclose(both, relight(field, [a], dtype=np.float64).image)


def test_rgb_intensity_scales_channels():
    rng = fresh_rng("rgb")
    field = random_field(rng)
    q, r = field.grid.q[1] + 0.3 * field.grid.dq, field.grid.r[1]
    white = relight(field, [PointLight((q, r, 0))], dtype=np.float64).image
    coloured = relight(field, [PointLight((q, r, 0), [2.0, 0.5, 0.0])], dtype=np.float64).image
    np.testing.assert_allclose(coloured, white * [2.0, 0.5, 0.0], rtol=1e-14)


def test_policies_outside_the_grid():
    rng = fresh_rng("policy")
    field = random_field(rng)
    g = field.grid
    outside = PointLight((g.q_range[1] + 3 * g.dq, g.r0 - g.dr, 0))
    clamped = relight(field, [outside], policy="clamp")
    assert np.array_equal(clamped.image, field.sample(g.nq - 1, 0))
    assert clamped.coverage.all()
    zero = relight(field, [outside], policy="zero")
    assert not zero.image.any() and not zero.coverage.any()
    with pytest.raises(ValueError, match="policy"):
        bilinear_weights(g, 0, 0, "wrap")


def test_grid_edge_is_inside_and_exact():
    rng = fresh_rng("edge")
    field = random_field(rng)
    g = field.grid
    edge = PointLight((g.q_range[1], g.r_range[1], 0))
    out = relight(field, [edge], policy="zero")
    assert out.coverage.all()
    assert np.array_equal(out.image, field.sample(g.nq - 1, g.nr - 1))


def test_float32_close_to_float64():
    rng = fresh_rng("dtype")
    field = random_field(rng)
    g = field.grid
    lights = [PointLight((rng.uniform(*g.q_range), rng.uniform(*g.r_range), 0)) for _ in range(8)]
    a = relight(field, lights, dtype=np.float32).image
    b = relight(field, lights, dtype=np.float64).image
    # 8 lights x 4 samples of values < 1, float32 rounding ~ 6e-8 per add.
    assert np.max(np.abs(a - b)) < 32 * 2**-24 * 8
    assert a.dtype == np.float32 and b.dtype == np.float64


def test_off_plane_light_without_depth_is_refused():
    rng = fresh_rng("offplane")
    field = random_field(rng)
    with pytest.raises(LightError, match="depth"):
        relight(field, [PointLight((0, 0, -0.5))])


def _offplane_field(rng):
    field = random_field(rng, nq=9, nr=7, w=10, h=8, depth=True, mask=True)
    return field


def test_off_plane_converges_to_on_plane():
    rng = fresh_rng("offplane-continuity")
    field = _offplane_field(rng)
    g = field.grid
    q, r = rng.uniform(*g.q_range), rng.uniform(*g.r_range)
    on = relight(field, [PointLight((q, r, 0))], dtype=np.float64)
    previous = np.inf
    for z in (-1e-2, -1e-4, -1e-6, -1e-8):
        off = relight(field, [PointLight((q, r, z))], dtype=np.float64)
        m = on.coverage & off.coverage
        gap = np.max(np.abs(off.image[m] - on.image[m]))
        assert gap < previous or gap < 1e-12
        previous = gap
    assert previous < 1e-6  # the rate is linear in z: samples ~1 over dq ~0.1, |z| = 1e-8


def test_far_point_light_approaches_directional():
    rng = fresh_rng("offplane-directional")
    field = _offplane_field(rng)
    w = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), -1.0])
    w /= np.linalg.norm(w)
    sun = rif.DirectionalLight(tuple(w), 0.7)
    ref = relight(field, [sun], dtype=np.float64, policy="clamp")
    centre = field.camera.C + 1.5 * np.array([0, 0, 1.0])
    errors = []
    for dist in (1e2, 1e4, 1e6):
        pos = centre + dist * w
        far = relight(field, [PointLight(tuple(pos), 0.7 * dist**2)], dtype=np.float64)
        m = ref.coverage & far.coverage
        errors.append(np.max(np.abs(far.image[m] - ref.image[m])))
    assert errors[-1] < 1e-4 * max(1.0, ref.image.max()) and errors[-1] < errors[0]


def test_off_plane_query_hits_the_plane_and_attenuates():
    """q* lies on the line A->L at z = 0, and the factor is (|Aq*|/|AL|)^2."""
    from rif.core.relight import plane_query, surface_points

    rng = fresh_rng("offplane-geometry")
    field = _offplane_field(rng)
    points, valid = surface_points(field)
    light = PointLight((0.3, -0.2, -0.7))
    qr, factor, lit = plane_query(points, light)
    L = np.array(light.position)
    qstar = np.concatenate([qr, np.zeros((*qr.shape[:-1], 1))], axis=-1)
    cross = np.cross(qstar - points, L - points)
    assert np.max(np.abs(cross[valid])) < 1e-12
    expect = (np.linalg.norm(qstar - points, axis=-1) / np.linalg.norm(L - points, axis=-1)) ** 2
    np.testing.assert_allclose(factor[valid], expect[valid], rtol=1e-12)
    assert lit[valid].all()


def test_light_beyond_the_surface_is_unlit_not_nan():
    rng = fresh_rng("offplane-far-side")
    field = _offplane_field(rng)
    for z in (0.5, 1.0, 1.7, 2.5, 1e9):  # depths are in [1, 2]
        out = relight(field, [PointLight((0.1, 0.1, z))], dtype=np.float64)
        assert np.all(np.isfinite(out.image))
        points = field.camera.C + np.nan_to_num(field.depth, posinf=0)[..., None] * field.camera.rays()
        beyond = points[..., 2] <= z
        assert not out.image[beyond].any() and not out.coverage[beyond].any()


def test_light_touching_the_surface_stays_finite():
    rng = fresh_rng("offplane-touch")
    field = _offplane_field(rng)
    from rif.core.relight import surface_points

    points, valid = surface_points(field)
    y, x = np.argwhere(valid)[0]
    a = points[y, x]
    for eps in (1e-3, 1e-9, 1e-15):
        out = relight(field, [PointLight((a[0], a[1], a[2] - eps))], dtype=np.float64)
        assert np.all(np.isfinite(out.image))
    with pytest.raises(LightError, match="need depth"):
        relight(random_field(rng), [rif.DirectionalLight((0, 0, -1))])


def _corner_distance2(field, points):
    """Largest squared distance from each surface point to a grid corner: bounds |A q_c|^2."""
    (qa, qb), (ra, rb) = field.grid.q_range, field.grid.r_range
    corners = np.array([[q, r, 0.0] for q in (qa, qb) for r in (ra, rb)])
    return np.max(np.sum((points[..., None, :] - corners) ** 2, axis=-1), axis=-1)


def test_clamped_queries_take_their_gain_from_the_clamped_point():
    """Under clamp a q* far outside the grid reads the edge sample with gain
    |A q_c|^2 / |A L|^2 (or |A q_c|^2): bounded, where t^2 itself blows up."""
    from rif.core.relight import surface_points

    rng = fresh_rng("clamp-gain")
    field = _offplane_field(rng)
    points, valid = surface_points(field)
    top = field.samples.max() * _corner_distance2(field, points)
    grazing = rif.DirectionalLight((1.0, 0.3, -1e-200))
    out = relight(field, [grazing], dtype=np.float64)
    assert np.all(np.isfinite(out.image)) and out.coverage[valid].all()
    assert np.all(out.image[valid].max(axis=-1) <= top[valid] * (1 + 1e-12))
    near = PointLight((0.2, -0.1, float(points[..., 2][valid].min()) - 1e-3))
    out = relight(field, [near], dtype=np.float64)
    al2 = np.sum((np.array(near.position) - points) ** 2, axis=-1)
    bound = field.samples.max() * _corner_distance2(field, points) / al2
    assert np.all(out.image[valid].max(axis=-1) <= bound[valid] * (1 + 1e-12))
    assert np.max(out.image) < 1e3 * field.samples.max()  # t^2 alone reaches ~1e6 here
    zero = relight(field, [grazing], dtype=np.float64, policy="zero")
    assert not zero.image.any() and not zero.coverage.any()
