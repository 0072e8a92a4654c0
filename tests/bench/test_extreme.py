"""Stiff and extreme cases (``app.bench.extreme``), each result finite and within its stated error.

The same functions fill the report's extreme-case table; here they run with fresh random
lights (seed printed) and every figure is asserted against the error the module docstring
derives. The verdicts are the test's own: it asserts the figures against their bounds
(and finiteness on the figures themselves), never the module's ``ok`` or ``finite`` flags.
Each GL case also runs without GL (``gl_or_none``: the NumPy figures only). The off-plane
extremes are in ``tests/core/test_extreme_offplane.py``.
"""

import math

import numpy as np
import pytest

import rif
from app.bench import extreme
from rif.errors import InputError
from rif.gl.error_model import FLUSH_TINY

from tests.helpers import fresh_rng

# A bound that holds but is tight: two times coarser than the 2D-safe spacing must break
# the tolerance for the k = 1000 lobe (error ~ dq^2: about 4x the 1x error of ~0.9 n_e).
TOLERANCE = 16.0


def test_lafortune_k1000_bound_is_the_peak_and_relights_within_it():
    case = extreme.lafortune_stiff(fresh_rng("extreme-lafortune"), k=1000.0)
    f = case.figures
    print(case.measured)
    assert f["converged"]
    assert math.isfinite(f["max_error"]) and math.isfinite(f["coarse_max"])
    # The certified search's maximum is a real value of d2Phi/dq2 ...
    assert abs(f["fd_at_argmax"] / f["B2"] - 1) <= extreme.FD_REL, f
    # ... and no light offset over the plate's pixels curves more.
    assert f["fd_max_on_plate"] <= f["B2"] * (1 + extreme.FD_REL), f
    assert f["fd_max_on_plate"] >= 0.9 * f["B2"], "the plate never reaches its peak curvature"
    assert f["max_smooth"] <= f["bound"], f
    assert f["smooth_fraction"] == 1.0  # every sample lights the plate: no shadow edge
    assert f["coarse_max"] > TOLERANCE, "twice the spacing should break the tolerance"


def test_stiff_preset_grazing_views_and_light(gl_or_none):
    case = extreme.stiff_grazing(fresh_rng("extreme-stiff"), ctx=gl_or_none)
    f = case.figures
    print(case.measured)
    assert f["n_dot_v"][0] < 0.15 and f["n_dot_l_min_lit"] < 0.1, "not grazing"
    assert f["peak_over_i_max"] > 1, "the patch misses the highlight"
    assert math.isfinite(f["max_smooth_numpy"]) and f["max_smooth_numpy"] <= f["bound"], f
    if gl_or_none is not None:
        assert math.isfinite(f["max_smooth_gl_half"]), f
        assert f["max_smooth_gl_half"] <= f["bound"] + f["half_rounding"], f


def test_grazing_light_across_the_shadow_edge():
    case = extreme.grazing_light(fresh_rng("extreme-grazing"))
    f = case.figures
    print(case.measured)
    assert math.isfinite(f["max_smooth"]) and math.isfinite(f["max_edge"])
    assert f["edge_fraction"] > 0, "no pixel straddles a terminator: the case tests nothing"
    assert f["max_smooth"] <= f["bound"], f
    assert f["max_edge"] <= f["edge_bound"], f


def test_light_on_a_sample_on_the_edge_and_outside(gl_or_none):
    on, edge, outside = extreme.grid_positions(fresh_rng("extreme-grid"), gl_or_none)
    dev = on.figures["deviation"]
    # NumPy float64/float32 (+ GL hardware/exact x half/float)
    assert len(dev) == (2 if gl_or_none is None else 6)
    for name in ("numpy-float64", "numpy-float32"):
        assert dev[name] == 0, name  # bit-exact on a sample
        # on the edge and clamped outside: the column interpolation, one rounding of each
        # weight product (float32: 2 EPS32 of S; float64 far below)
        assert edge.figures["deviation"][name] <= 2 * extreme.EPS32, name
        assert outside.figures["clamp"][name] <= 2 * extreme.EPS32, name
    if gl_or_none is not None:
        # texelFetch + lerp_exact: exact, but for subnormal samples the GL may flush to zero
        assert dev["gl-exact-float"] * on.figures["S"] <= FLUSH_TINY
        for case in (on, edge, outside):  # the GL rows' stated errors (storage, filter)
            print(case.case, case.measured)
            assert case.ok, case.figures
    for name, z in outside.figures["zero"].items():
        assert z == {"max_abs": 0.0, "covered": 0}, name


def test_values_beyond_half_range_are_scaled_not_inf(gl_or_none):
    case = extreme.beyond_half(fresh_rng("extreme-half"), gl_or_none, scales=(1e6, 1e30))
    print(case.measured)
    for scale, f in case.figures.items():
        assert f["max_sample"] > 65504, scale
        assert f["file_scale_log2"] > 0, scale
        assert f["file_rel_error"] <= extreme.HALF_UNIT_ROUNDOFF, (scale, f)  # finite: NaN fails
        if gl_or_none is not None:
            assert f["gl_storage_scale"] > 1, scale
            assert f["gl_error_over_S"] <= f["gl_stated"], (scale, f)


def test_nonfinite_samples():
    """rif.Field refuses NaN and Inf samples, so no file, texture or relight sees one:
    checked here on the Field itself, and the case reports the refusal."""
    field = extreme.small_field(n=4)[2]
    for bad in (np.nan, np.inf):
        samples = field.samples.copy()
        samples[1, 2, 5, 7, 0] = bad
        with pytest.raises(InputError):
            rif.Field(samples, field.grid, field.camera, field.i_max)
    (case,) = extreme.nonfinite_input()
    assert "NaN" in case.figures["rejected"]["field"]
