"""NumPy relighting by each function's own contract, against independent float64
computations written out here: both grid edges under both policies, the clamped gain
of queries beyond each side of the grid, and the NumPy relighter (on and off the plane,
with its per-depth-map cache) against the formula of the module docstring.
"""

from __future__ import annotations

import numpy as np
import pytest

import rif
from rif.core.lights import DirectionalLight, PointLight
from rif.core.relight import SNAP, bilinear_weights, clamped_gain, relight, sample_weights

from tests.helpers import fresh_rng, random_field

F64 = 1e-12  # float64 results computed along two different paths (relative, values ~1)
OUT = 1e3 * SNAP  # a step off the grid far beyond the snap to a sample


def _bilinear(field, q, r):
    """Float64 bilinear value at (q, r) inside the grid: the four samples around it, weighted."""
    g = field.grid
    fi, fj = (q - g.q0) / g.dq, (r - g.r0) / g.dr
    i0, j0 = min(int(np.floor(fi)), g.nq - 2), min(int(np.floor(fj)), g.nr - 2)
    tq, tr = fi - i0, fj - j0
    s = field.samples.astype(np.float64)
    return ((1 - tq) * (1 - tr) * s[j0, i0] + tq * (1 - tr) * s[j0, i0 + 1]
            + (1 - tq) * tr * s[j0 + 1, i0] + tq * tr * s[j0 + 1, i0 + 1])


@pytest.mark.parametrize("policy", ["clamp", "zero"])
def test_every_grid_corner_and_edge_is_inside_and_exact(policy):
    field = random_field(fresh_rng(f"edges-{policy}"))
    g = field.grid
    (qa, qb), (ra, rb) = g.q_range, g.r_range
    for i, q in ((0, qa), (g.nq - 1, qb)):
        for j, r in ((0, ra), (g.nr - 1, rb)):
            out = relight(field, [PointLight((q, r, 0.0))], policy=policy)
            assert out.coverage.all(), (policy, i, j)
            assert np.array_equal(out.image, field.sample(i, j)), (policy, i, j)
    # on the lower and the upper q edge, halfway between two r samples
    for i, q in ((0, qa), (g.nq - 1, qb)):
        r = g.r[1] + 0.5 * g.dr
        out = relight(field, [PointLight((q, r, 0.0))], policy=policy, dtype=np.float64)
        expect = 0.5 * (field.sample(i, 1).astype(np.float64) + field.sample(i, 2))
        np.testing.assert_allclose(out.image, expect, rtol=F64, atol=0)
        assert out.coverage.all()


@pytest.mark.parametrize("side", ["q-low", "q-high", "r-low", "r-high"])
def test_just_outside_each_edge(side):
    field = random_field(fresh_rng(f"outside-{side}"))
    g = field.grid
    (qa, qb), (ra, rb) = g.q_range, g.r_range
    qm, rm = g.q[1], g.r[2]  # a sample row / column well inside the other axis
    q, r, i, j = {"q-low": (qa - OUT * g.dq, rm, 0, 2), "q-high": (qb + OUT * g.dq, rm, g.nq - 1, 2),
                  "r-low": (qm, ra - OUT * g.dr, 1, 0), "r-high": (qm, rb + OUT * g.dr, 1, g.nr - 1)}[side]
    *_, inside = bilinear_weights(g, q, r, "clamp")
    assert not inside
    clamped = relight(field, [PointLight((q, r, 0.0))], policy="clamp")
    assert clamped.coverage.all() and np.array_equal(clamped.image, field.sample(i, j))
    zero = relight(field, [PointLight((q, r, 0.0))], policy="zero")
    assert not zero.coverage.any() and not zero.image.any()
    weights, all_inside = sample_weights(field, [PointLight((q, r, 0.0))], "zero")
    assert not all_inside and not weights.any()


def test_zero_policy_keeps_inside_lights_and_drops_outside_ones():
    field = random_field(fresh_rng("zero-mix"))
    g = field.grid
    inside = PointLight((g.q[2], g.r[1], 0.0), 2.0)
    outside = PointLight((g.q0 - g.dq, g.r[1], 0.0))
    for lights in ([inside, outside], [outside, inside]):  # the order does not matter
        out = relight(field, lights, policy="zero", dtype=np.float64)
        np.testing.assert_allclose(out.image, 2.0 * field.sample(2, 1), rtol=F64)
        assert not out.coverage.any()
    # the default policy is clamp: the outside light reads the edge sample
    weights, all_inside = sample_weights(field, [outside])
    assert not all_inside and weights[1, 0].tolist() == [1.0] * weights.shape[-1]


def test_lights_sharing_a_cell_add_up():
    """Two lights in the same cell (every corner weighted twice) and one on the cell's
    far corner: the sum of the three bilinear values, float64."""
    rng = fresh_rng("one-cell")
    field = random_field(rng)
    g = field.grid
    i, j = int(rng.integers(g.nq - 1)), int(rng.integers(g.nr - 1))
    lights = [PointLight((g.q[i] + fq * g.dq, g.r[j] + fr * g.dr, 0.0), p)
              for fq, fr, p in ((0.3, 0.6, 1.5), (0.7, 0.2, 0.5), (1.0, 1.0, 2.0))]
    expect = sum(_bilinear(field, *x.position[:2]) * x.intensity for x in lights)
    out = relight(field, lights, dtype=np.float64)
    np.testing.assert_allclose(out.image, expect, rtol=F64)


def _points(rng, n=6):
    return np.stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n), rng.uniform(0.5, 2.0, n)], -1)


@pytest.mark.parametrize("side", ["below", "above"])
def test_clamped_gain_is_the_clamped_points_falloff_ratio(side):
    """q* beyond each side of the grid: gain |A q_c|^2 / |A L|^2, q_c the nearest grid corner."""
    rng = fresh_rng(f"clamped-gain-{side}")
    g = rif.LightGrid(-1.0, 0.5, 5, -0.8, 0.4, 5)  # q in [-1, 1], r in [-0.8, 0.8]
    points = _points(rng)
    light = PointLight((rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), -0.7))
    far = 5.0 if side == "above" else -5.0
    qr = np.stack([np.full(len(points), far), np.full(len(points), far)], -1)
    corner = np.array([1.0, 0.8, 0.0]) if side == "above" else np.array([-1.0, -0.8, 0.0])
    L = np.array(light.position)
    expect = [np.sum((corner - a) ** 2) / np.sum((L - a) ** 2) for a in points]
    np.testing.assert_allclose(clamped_gain(g, points, light, qr), expect, rtol=F64)
    # a directional light: |A q_c|^2 alone
    sun = DirectionalLight((0.1, 0.2, -1.0))
    np.testing.assert_allclose(clamped_gain(g, points, sun, qr), [np.sum((corner - a) ** 2) for a in points],
                               rtol=F64)


def test_clamped_gain_clamps_each_axis_on_its_own_and_is_the_query_gain_inside():
    rng = fresh_rng("clamped-gain-axes")
    g = rif.LightGrid(-1.0, 0.5, 5, -0.8, 0.4, 5)
    points = _points(rng)
    light = PointLight((0.1, -0.2, -0.4))
    L = np.array(light.position)
    inner = np.stack([rng.uniform(-0.9, 0.9, len(points)), rng.uniform(-0.7, 0.7, len(points))], -1)
    qr = inner.copy()
    qr[:3, 0] = [3.0, -3.0, np.inf]   # q beyond: clamped to 1, -1, 1; r kept
    qr[3:, 1] = [9.0, -9.0, -np.inf]  # r beyond: clamped to 0.8, -0.8, -0.8; q kept
    qc = inner.copy()
    qc[:3, 0] = [1.0, -1.0, 1.0]
    qc[3:, 1] = [0.8, -0.8, -0.8]
    expect = [(np.sum((c - a[:2]) ** 2) + a[2] ** 2) / np.sum((L - a) ** 2) for a, c in zip(points, qc, strict=True)]
    np.testing.assert_allclose(clamped_gain(g, points, light, qr), expect, rtol=F64)
    inside = [(np.sum((c - a[:2]) ** 2) + a[2] ** 2) / np.sum((L - a) ** 2) for a, c in zip(points, inner, strict=True)]
    np.testing.assert_allclose(clamped_gain(g, points, light, inner), inside, rtol=F64)


def test_clamped_gain_near_and_at_the_light():
    g = rif.LightGrid(-1.0, 0.5, 5, -0.8, 0.4, 5)
    light = PointLight((0.2, 0.1, 1.0))
    a = np.array([[0.2, 0.1, 1.0], [0.2, 0.1, 1.5], [0.5, 0.5, 1.25]])  # at it, 0.5 and 0.25+ away
    qr = np.array([[0.0, 0.0], [3.0, 0.0], [-0.5, -2.0]])
    qc = np.array([[0.0, 0.0], [1.0, 0.0], [-0.5, -0.8]])
    L = np.array(light.position)
    expect = [0.0] + [(np.sum((c - p[:2]) ** 2) + p[2] ** 2) / np.sum((L - p) ** 2)
                      for p, c in zip(a[1:], qc[1:], strict=True)]
    np.testing.assert_allclose(clamped_gain(g, a, light, qr), expect, rtol=F64, atol=0)


def test_plane_query_meets_the_plane_on_the_line_to_the_light():
    """q* = A + t (L - A), t = A_z / (A_z - L_z), factor t^2, lit where L_z < A_z (a light
    just behind the point's depth too); directional: q* = A + (-A_z / w_z) w, factor s^2."""
    from rif.core.relight import plane_query

    rng = fresh_rng("plane-query")
    points = _points(rng, 5)
    points[0, 2], points[1, 2] = 0.2, 0.9  # the light below sits 0.3 and 1.0 behind them
    light = PointLight((0.1, -0.2, -0.1))
    qr, factor, lit = plane_query(points, light)
    L = np.array(light.position)
    assert lit.all()
    for p, q, f in zip(points, qr, factor, strict=True):
        t = p[2] / (p[2] - L[2])
        np.testing.assert_allclose(q, (p + t * (L - p))[:2], rtol=F64)
        assert f == pytest.approx(t * t, rel=F64)
    front = PointLight((0.1, -0.2, 1.0))  # in front of some points, level with none
    _, _, lit = plane_query(points, front)
    assert np.array_equal(lit, points[:, 2] > 1.0)
    level = PointLight((0.0, 0.0, float(points[2, 2])))
    assert not plane_query(points, level)[2][2]
    sun = DirectionalLight((0.3, -0.1, -1.0))
    w = np.array(sun.direction)
    qr, factor, lit = plane_query(points, sun)
    s = -points[:, 2] / w[2]
    np.testing.assert_allclose(qr, (points + s[:, None] * w)[:, :2], rtol=F64)
    np.testing.assert_allclose(factor, s * s, rtol=F64)
    assert lit.all()


def _off_plane_pixel(field, depth, light, y, x):
    """The relit value of one pixel by the module docstring's formula, float64."""
    cam = field.camera
    ray = cam.R @ np.linalg.inv(cam.K) @ np.array([x, y, 1.0])
    A = cam.C + depth[y, x] * ray / np.linalg.norm(ray)
    L = np.array(light.position)
    t = A[2] / (A[2] - L[2])
    qs = A + t * (L - A)
    return _bilinear(field, qs[0], qs[1])[y, x] * t**2 * light.intensity


def test_numpy_relighter_off_plane_matches_the_formula_and_follows_the_depth_map():
    rng = fresh_rng("relighter-contract")
    field = random_field(rng, nq=9, nr=7, w=10, h=8, depth=True)
    g = field.grid
    # a light behind the plane, near the grid centre, so every query lands inside the grid
    light = PointLight((g.q0 + 4.2 * g.dq, g.r0 + 3.1 * g.dr, -0.05), 1.3)
    relighter = rif.NumpyRelighter(field, dtype=np.float64)
    pixels = [(int(rng.integers(8)), int(rng.integers(10))) for _ in range(6)]
    for depth in (np.asarray(field.depth, np.float64), np.asarray(field.depth, np.float64) * 1.5):
        out = relighter.relight([light], depth=depth)
        for y, x in pixels:
            np.testing.assert_allclose(out.image[y, x], _off_plane_pixel(field, depth, light, y, x), rtol=1e-9)
    # the field's own depth by default, on every call (the cached points stay right)
    fresh = rif.NumpyRelighter(field, dtype=np.float64)
    own = np.asarray(field.depth, np.float64)
    for _ in range(2):
        out = fresh.relight([light])
        for y, x in pixels:
            np.testing.assert_allclose(out.image[y, x], _off_plane_pixel(field, own, light, y, x), rtol=1e-9)
    on = PointLight((g.q[3] + 0.25 * g.dq, g.r[2] + 0.75 * g.dr, 0.0))
    np.testing.assert_allclose(relighter.relight([on]).image, _bilinear(field, *on.position[:2]), rtol=F64)
    assert relighter.relight([on]).image.dtype == np.float64
    assert rif.NumpyRelighter(field).relight([on]).image.dtype == np.float32


def test_a_light_within_the_snap_of_a_sample_reproduces_it_bit_exactly():
    rng = fresh_rng("snap")
    field = random_field(rng)
    g = field.grid
    for i, j in ((1, 1), (g.nq - 2, g.nr - 1), (2, 0)):
        for off in (-1e-12, 1e-12):  # far inside SNAP (1e-9 of a cell), either side
            light = PointLight((g.q[i] + off * g.dq, g.r[j] - off * g.dr, 0.0))
            out = relight(field, [light], dtype=np.float64).image
            assert np.array_equal(out, field.sample(i, j)), (i, j, off)
    # beyond the snap the weights are the plain fractions: close to, not equal to, the sample
    light = PointLight((g.q[1] + 1e-6 * g.dq, g.r[1], 0.0))
    out = relight(field, [light], dtype=np.float64).image
    np.testing.assert_allclose(out, _bilinear(field, *light.position[:2]), rtol=F64)
    assert not np.array_equal(out, field.sample(1, 1))


def test_depth_is_usable_where_finite_positive_and_covered():
    from rif.core.relight import depth_along_rays

    rng = fresh_rng("depth-validity")
    field = random_field(rng, w=6, h=4, depth=True)
    depth = np.asarray(field.depth, np.float64).copy()
    depth[0, :4] = [np.inf, np.nan, -1.0, 0.0]
    a, valid = depth_along_rays(field, depth)
    expect = np.ones((4, 6), bool)
    expect[0, :4] = False
    assert np.array_equal(valid, expect)
    assert a.dtype == np.float64 and np.all(a[~valid] == 0) and np.array_equal(a[valid], depth[valid])
    # the mask removes pixels; it never makes an unusable depth usable
    mask = np.ones((4, 6), bool)
    mask[2, 3] = False
    masked = rif.Field(field.samples, field.grid, field.camera, field.i_max, depth=field.depth, mask=mask)
    _, valid = depth_along_rays(masked, depth)
    assert np.array_equal(valid, expect & mask)
    # the field's own float32 depth comes back as float64
    a, valid = depth_along_rays(field)
    assert a.dtype == np.float64 and valid.all()
    np.testing.assert_array_equal(a, np.asarray(field.depth, np.float64))
    with pytest.raises(rif.core.lights.LightError, match="shape"):
        depth_along_rays(field, depth[:, :5])


@pytest.mark.parametrize("policy", ["clamp", "zero"])
def test_gather_bilinear_reads_per_pixel_queries(policy):
    from rif.core.relight import gather_bilinear

    rng = fresh_rng(f"gather-{policy}")
    field = random_field(rng, w=5, h=4)
    g = field.grid
    (qa, qb), (ra, rb) = g.q_range, g.r_range
    qr = np.stack([rng.uniform(qa, qb, (4, 5)), rng.uniform(ra, rb, (4, 5))], -1)
    qr[0, 0] = (qa - 2 * g.dq, g.r[1])  # left of the grid: clamps to column 0
    qr[1, 2] = (g.q[2], rb + 3 * g.dr)  # below it: clamps to the last row
    qr[3, 4] = (np.inf, np.nan)         # no query at all: outside
    with np.errstate(invalid="ignore"):  # the (inf, nan) query
        values, inside = gather_bilinear(field, qr, policy, np.float64)
    assert values.dtype == np.float64
    expect_inside = np.ones((4, 5), bool)
    expect_inside[0, 0] = expect_inside[1, 2] = expect_inside[3, 4] = False
    assert np.array_equal(inside, expect_inside)
    s = field.samples.astype(np.float64)
    for y in range(4):
        for x in range(5):
            if inside[y, x]:
                want = _bilinear(field, *qr[y, x])[y, x]
            elif policy == "zero":
                want = np.zeros(3)
            else:
                want = {(0, 0): s[1, 0, 0, 0], (1, 2): s[g.nr - 1, 2, 1, 2], (3, 4): None}[(y, x)]
            if want is not None:
                np.testing.assert_allclose(values[y, x], want, rtol=F64, atol=0, err_msg=str((y, x)))
    assert np.all(np.isfinite(values))


def test_rgb_light_across_several_blocks_of_the_weighted_sum():
    """An RGB light on an image of more than one block of BLOCK_VALUES, odd width: every
    channel keeps its own weight in every block."""
    from rif.core.relight import BLOCK_VALUES

    rng = fresh_rng("blocks")
    w, h = 97, 121  # 35211 values: three blocks, the last a partial one
    assert w * h * 3 > 2 * BLOCK_VALUES
    field = random_field(rng, nq=3, nr=3, w=w, h=h)
    g = field.grid
    light = PointLight((g.q[0] + 0.4 * g.dq, g.r[1] + 0.3 * g.dr, 0.0), [2.0, 0.5, 0.25])
    out = relight(field, [light], dtype=np.float64).image
    np.testing.assert_allclose(out, _bilinear(field, *light.position[:2]) * [2.0, 0.5, 0.25], rtol=F64)
    out32 = relight(field, [light]).image
    np.testing.assert_allclose(out32, out, rtol=8 * 2**-24, atol=0)  # a few float32 roundings


def _clamped_pixel(field, sun, y, x):
    """A directional light's value at one pixel whose q* lies beyond the grid, by hand:
    the bilinear value at q* clamped to the grid, times |A q_c|^2 (its falloff), times E."""
    cam = field.camera
    ray = cam.R @ np.linalg.inv(cam.K) @ np.array([x, y, 1.0])
    A = cam.C + float(field.depth[y, x]) * ray / np.linalg.norm(ray)
    w = np.array(sun.direction)
    qs = A + (-A[2] / w[2]) * w
    (qa, qb), (ra, rb) = field.grid.q_range, field.grid.r_range
    qc = np.array([min(max(qs[0], qa), qb), min(max(qs[1], ra), rb), 0.0])
    return _bilinear(field, qc[0], qc[1])[y, x] * np.sum((qc - A) ** 2) * sun.intensity


def test_clamp_reads_the_edge_with_the_edge_gain_and_zero_reads_nothing():
    rng = fresh_rng("clamp-exact")
    field = random_field(rng, nq=4, nr=4, w=6, h=5, depth=True)
    sun = DirectionalLight((1.0, 0.4, -0.3), 0.8)  # low sun: every q* far beyond the grid
    out = relight(field, [sun], dtype=np.float64)
    assert out.coverage.all()
    for y, x in ((0, 0), (2, 3), (4, 5)):
        np.testing.assert_allclose(out.image[y, x], _clamped_pixel(field, sun, y, x), rtol=1e-9)
    zero = relight(field, [sun], dtype=np.float64, policy="zero")
    assert not zero.coverage.any() and not zero.image.any()


def test_coverage_is_the_and_of_mask_depth_and_every_light():
    rng = fresh_rng("coverage")
    field = random_field(rng, nq=9, nr=7, w=10, h=8, depth=True, mask=True)
    g = field.grid
    seen = field.mask & np.isfinite(field.depth)
    inside_on = PointLight((g.q[4], g.r[3], 0.0))
    outside_on = PointLight((g.q0 - g.dq, g.r[3], 0.0))
    near = PointLight((g.q0 + 4.2 * g.dq, g.r0 + 3.1 * g.dr, -0.05))  # q* inside for every pixel
    far = PointLight((g.q0 - 50 * g.dq, g.r[3], -0.05))  # q* outside for every pixel
    assert np.array_equal(relight(field, [inside_on]).coverage, field.mask)  # on-plane: the mask
    assert np.array_equal(relight(field, [near]).coverage, seen)  # off-plane: mask and depth
    for lights in ([outside_on, near], [near, outside_on], [far, near], [near, far]):
        assert not relight(field, lights, policy="zero").coverage.any(), lights
        assert np.array_equal(relight(field, lights, policy="clamp").coverage, seen), lights
