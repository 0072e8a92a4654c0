"""Stiff and extreme cases (``app.bench.extreme``), each result finite and within its stated error.

The same functions fill the report's extreme-case table; here they run with fresh random
lights (seed printed) and every figure is asserted against the error the module docstring
derives. The off-plane extremes are in ``tests/test_extreme_offplane.py``.
"""

from app.bench import extreme
from rif.gl.error_model import FLUSH_TINY

from tests.helpers import fresh_rng

# A bound that holds but is tight: two times coarser than the 2D-safe spacing must break
# the tolerance for the k = 1000 lobe (error ~ dq^2: about 4x the 1x error of ~0.9 n_e).
TOLERANCE = 16.0


def test_lafortune_k1000_bound_is_the_peak_and_relights_within_it():
    case = extreme.lafortune_stiff(fresh_rng("extreme-lafortune"), k=1000.0)
    f = case.figures
    print(case.measured)
    assert f["converged"] and f["finite"]
    # The certified search's maximum is a real value of d2Phi/dq2 ...
    assert abs(f["fd_at_argmax"] / f["B2"] - 1) <= extreme.FD_REL, f
    # ... and no light offset over the plate's pixels curves more.
    assert f["fd_max_on_plate"] <= f["B2"] * (1 + extreme.FD_REL), f
    assert f["fd_max_on_plate"] >= 0.9 * f["B2"], "the plate never reaches its peak curvature"
    assert f["max_smooth"] <= f["bound"], f
    assert f["smooth_fraction"] == 1.0  # every sample lights the plate: no shadow edge
    assert f["coarse_max"] > TOLERANCE, "twice the spacing should break the tolerance"
    assert case.ok


def test_stiff_preset_grazing_views_and_light(gl_ctx):
    case = extreme.stiff_grazing(fresh_rng("extreme-stiff"), ctx=gl_ctx)
    f = case.figures
    print(case.measured)
    assert f["n_dot_v"][0] < 0.15 and f["n_dot_l_min_lit"] < 0.1, "not grazing"
    assert f["peak_over_i_max"] > 1, "the patch misses the highlight"
    assert f["finite"] and f["gl_finite"]
    assert f["max_smooth_numpy"] <= f["bound"], f
    assert f["max_smooth_gl_half"] <= f["bound"] + f["half_rounding"], f
    assert case.ok


def test_grazing_light_across_the_shadow_edge():
    case = extreme.grazing_light(fresh_rng("extreme-grazing"))
    f = case.figures
    print(case.measured)
    assert f["finite"]
    assert f["edge_fraction"] > 0, "no pixel straddles a terminator: the case tests nothing"
    assert f["max_smooth"] <= f["bound"], f
    assert f["max_edge"] <= f["edge_bound"], f
    assert case.ok


def test_light_on_a_sample_on_the_edge_and_outside(gl_ctx):
    on, edge, outside = extreme.grid_positions(fresh_rng("extreme-grid"), gl_ctx)
    dev = on.figures["deviation"]
    assert len(dev) == 6  # NumPy float64/float32, GL hardware/exact x half/float
    assert dev["numpy-float64"] == 0 and dev["numpy-float32"] == 0  # bit-exact
    # texelFetch + lerp_exact: exact, but for subnormal samples the GL may flush to zero
    assert dev["gl-exact-float"] * on.figures["S"] <= FLUSH_TINY
    for case in (on, edge, outside):
        print(case.case, case.measured)
        assert case.ok, case.figures
    for name, z in outside.figures["zero"].items():
        assert z == {"max_abs": 0.0, "covered": 0}, name


def test_values_beyond_half_range_are_scaled_not_inf(gl_ctx):
    case = extreme.beyond_half(fresh_rng("extreme-half"), gl_ctx, scales=(1e6, 1e30))
    print(case.measured)
    for scale, f in case.figures.items():
        assert f["max_sample"] > 65504, scale
        assert f["file_scale_log2"] > 0 and f["gl_storage_scale"] > 1, scale
        assert f["file_finite"] and f["gl_finite"], scale
        assert f["file_rel_error"] <= extreme.HALF_UNIT_ROUNDOFF, (scale, f)
        assert f["gl_error_over_S"] <= f["gl_stated"], (scale, f)
    assert case.ok


def test_nonfinite_samples(gl_ctx):
    cases = extreme.nonfinite_input(gl_ctx)
    assert len(cases) == 1 and cases[0].ok, cases[0].figures
    assert cases[0].figures["rejected_by_field"]
    assert "NaN" in cases[0].figures["rejected"]["field"]
