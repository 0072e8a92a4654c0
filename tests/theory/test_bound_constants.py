"""The analytic bounds' constants at hand-computed points: Eq. (3), Eq. (4), App. D,
the 2D-safe spacing, Sec. 7's dtheta and eps = n_e / 255 * I_max.

Each expected value is worked out by hand in the comment beside it (not by calling the
function under test or a twin of it), so a changed constant, exponent or term fails.
"""

from __future__ import annotations

import math

import pytest

from rif.theory import sampling as sm
from rif.theory.brdf import Lafortune, Lambert, Ward

HAND = 1e-12  # relative: the hand values below are exact decimals up to float rounding


def test_eq4_one_lobe_with_diffuse_at_z2():
    # b = max|C| = 0.8, k = 2: b^k = 0.64; 2.254*4 + 2.305*2 + 1.317 = 14.943;
    # 0.64 * 14.943 = 9.56352; + 3 * rho_d = 0.3 -> 9.86352; / z^4 = 16 -> 0.61647.
    brdf = Lafortune(((-0.5, -0.5, 0.8, 2.0),), diffuse=0.1)
    assert sm.b2_eq4(brdf, 2.0) == pytest.approx(0.61647, rel=HAND)


def test_eq4_sums_lobes_and_takes_the_largest_coefficient():
    # lobe 1: b = |-1.0| = 1 (Cx dominates), k = 3: 1 * (2.254*9 + 2.305*3 + 1.317) = 28.518
    # lobe 2: b = 0.5, k = 4: 0.0625 * (2.254*16 + 2.305*4 + 1.317) = 0.0625 * 46.601 = 2.9125625
    # sum 31.4305625, z = 1.
    brdf = Lafortune(((-1.0, -0.2, 0.7, 3.0), (0.1, -0.5, 0.3, 4.0)))
    assert sm.b2_eq4(brdf, 1.0) == pytest.approx(31.4305625, rel=HAND)
    # the same at z = 0.5: times 1 / 0.5^4 = 16
    assert sm.b2_eq4(brdf, 0.5) == pytest.approx(16 * 31.4305625, rel=HAND)


def test_eq4_does_not_apply_below_k2_or_to_other_models():
    assert sm.b2_eq4(Lafortune(((-0.5, -0.5, 0.8, 1.5),)), 1.0) is None
    assert sm.b2_eq4(Lafortune(((-0.5, -0.5, 0.8, 2.0), (-0.5, -0.5, 0.8, 1.99))), 1.0) is None
    assert sm.b2_eq4(Lafortune(((-0.5, -0.5, 0.8, 2.0),)), 1.0) is not None  # k = 2 applies
    assert sm.b2_eq4(Lambert(0.3), 1.0) is None
    assert sm.b2_eq4(Ward(0.2, 0.3, 0.2, 0.2), 1.0) is None


def test_analytic_b2_names_and_values():
    # Lambert: 3 * 0.25 / 2^4 = 0.046875, exact
    assert sm.b2_analytic(Lambert(0.25), 2.0) == (pytest.approx(0.046875, rel=HAND), "lambert-exact")
    # Lafortune k >= 2 takes Eq. (4) (the value of test_eq4_one_lobe_with_diffuse_at_z2)
    value, name = sm.b2_analytic(Lafortune(((-0.5, -0.5, 0.8, 2.0),), diffuse=0.1), 2.0)
    assert name == "eq4" and value == pytest.approx(0.61647, rel=HAND)
    _, name = sm.b2_analytic(Lafortune(((-0.5, -0.5, 0.8, 1.5),)), 2.0)
    assert name == "eq2"


def test_appendix_d_b0_b1():
    # Lambert rho0 = 0.3: (rho0, 2 rho0) = (0.3, 0.6)
    b0, b1 = sm.b0_b1_analytic(Lambert(0.3))
    assert (b0, b1) == (pytest.approx(0.3, rel=HAND), pytest.approx(0.6, rel=HAND))
    # lobe b = 0.8, k = 2: b^k = 0.64, (1.5k + 1) = 4 -> 2.56; lobe b = 0.5, k = 4: 0.0625, 7 -> 0.4375
    # diffuse 0.1: B0 = 0.1 + 0.64 + 0.0625 = 0.8025; B1 = 0.2 + 2.56 + 0.4375 = 3.1975
    brdf = Lafortune(((-0.5, -0.5, 0.8, 2.0), (0.1, -0.5, 0.3, 4.0)), diffuse=0.1)
    b0, b1 = sm.b0_b1_analytic(brdf)
    assert b0 == pytest.approx(0.8025, rel=HAND) and b1 == pytest.approx(3.1975, rel=HAND)


def test_spacings_and_tolerance_at_hand_points():
    # eps = 16 / 255 * 2 = 0.12549019607843137...
    assert sm.eps_from_tolerance(16.0, 2.0) == pytest.approx(32 / 255, rel=HAND)
    # Eq. (3): sqrt(8 * 0.5 / 4) = 1
    assert sm.dq_paper(0.5, 4.0) == pytest.approx(1.0, rel=HAND)
    # 2D-safe: sqrt(8 * 0.5 / (1 + 3)) = 1; sqrt(8 * 2 / (3 + 1)) = 2
    assert sm.dq_2d(0.5, 1.0, 3.0) == pytest.approx(1.0, rel=HAND)
    assert sm.dq_2d(2.0, 3.0, 1.0) == pytest.approx(2.0, rel=HAND)
    # Sec. 7: sqrt(8 * 0.5 / (c2 * B2 * z^4)) = sqrt(4 / (2 * 0.5 * 16)) = 0.5
    assert sm.dtheta(0.5, 0.5, 2.0, c2=2.0) == pytest.approx(0.5, rel=HAND)
    assert sm.dtheta(0.5, 0.25, 1.0) == pytest.approx(4.0, rel=HAND)  # sqrt(4 / 0.25)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan, "16"])
def test_tolerance_and_i_max_must_be_finite_and_positive(bad):
    with pytest.raises(sm.SamplingError, match="tolerance"):
        sm.eps_from_tolerance(bad, 1.0)
    with pytest.raises(sm.SamplingError, match="i_max"):
        sm.eps_from_tolerance(16.0, bad)
