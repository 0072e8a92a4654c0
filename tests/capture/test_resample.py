"""Scattered-light resampling: the RBF leave-one-out shortcut against refitting."""

from __future__ import annotations

import numpy as np

from tests.helpers import fresh_rng


def test_rbf_leave_one_out_rows_match_refitting_without_each_light():
    from scipy.interpolate import RBFInterpolator

    from rif.capture.resample import rbf_loo_rows

    rng = fresh_rng("rippa")
    coords = rng.uniform(-2, 2, (int(rng.integers(8, 30)), 2))
    y = rng.normal(size=(len(coords), 5))
    rows = rbf_loo_rows(coords)
    for n in range(len(coords)):
        keep = np.arange(len(coords)) != n
        refit = RBFInterpolator(coords[keep], y[keep], kernel="thin_plate_spline")(coords[n:n + 1])[0]
        assert np.allclose(y[n] - rows[n] @ y, refit, rtol=1e-6, atol=1e-8 * np.abs(y).max()), n
