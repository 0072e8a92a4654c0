"""NumPy reference relighting: bilinear interpolation, superposition, policies."""

import numpy as np
import pytest

import rif
from rif.lights import LightError, PointLight
from rif.relight import bilinear_weights, relight

from .helpers import fresh_rng, random_field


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


def test_numpy_relighter_matches_function():
    rng = fresh_rng("relighter")
    field = random_field(rng)
    light = PointLight((field.grid.q[0] + 0.5 * field.grid.dq, field.grid.r[0], 0))
    a = rif.NumpyRelighter(field, dtype=np.float64).relight([light]).image
    assert np.array_equal(a, relight(field, [light], dtype=np.float64).image)
