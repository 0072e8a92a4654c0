"""Depth-recovery confidence on a constructed case with a known answer.

Every pixel sees a Lambertian point ``A* = C + a* V`` facing the camera, lit by every
grid light, so its samples are exactly ``E_m = rho N.(P_m - A*) / |P_m - A*|^3``. At any
candidate depth the fit is then a plain least-squares fit of ``b`` to all samples (no
sample is dark), which this file computes with ``numpy.linalg.lstsq``: the score of the
representative of every layer at least two away from the chosen one, ``S_other``, and
from it the confidence ``1 - sqrt(S_best / S_other)`` the module docstring defines.
"""

from __future__ import annotations

import numpy as np
import pytest

import rif
from rif.recover.depth import recover_depth, uniform_layers

from tests.helpers import fresh_rng

Z_RANGE, LAYERS = (0.6, 3.6), 6  # plane-parallel layers 0.5 thick
CONF_ABS = 1e-6  # the same formula on float64 scores computed along two paths


def _design(field, a, ray):
    A = field.camera.C + a * ray
    P = field.grid.positions().reshape(-1, 3)
    d = P - A
    return d / np.linalg.norm(d, axis=1, keepdims=True) ** 3


def _score(field, E, a, ray):
    """The clamped-model residual of the least-squares fit at depth a (inf if b faces away)."""
    X = _design(field, a, ray)
    b = np.linalg.lstsq(X, E, rcond=None)[0]
    if b @ ray >= 0:
        return np.inf
    return float(np.sum((E - np.maximum(X @ b, 0.0)) ** 2))


def _lambert_field(rng, noise=0.0):
    cam = rif.Camera.looking_down_z(4, 3, 40.0, -0.5)
    grid = rif.LightGrid(-0.8, 0.4, 5, -0.8, 0.4, 5)
    rays = cam.rays()
    z_true = rng.uniform(1.2, 3.0, rays.shape[:2])
    a_true = (z_true - cam.C[2]) / rays[..., 2]
    rho = 0.5
    P = grid.positions().reshape(-1, 3)
    samples = np.empty((grid.nr * grid.nq, 3, 4))
    for y in range(3):
        for x in range(4):
            A = cam.C + a_true[y, x] * rays[y, x]
            d = P - A
            e = rho * (d @ -rays[y, x]) / np.linalg.norm(d, axis=1) ** 3
            assert np.all(e > 0), "constructed so that every light lights every pixel"
            samples[:, y, x] = e * (1 + noise * rng.standard_normal(e.shape))
    samples = samples.reshape(grid.nr, grid.nq, 3, 4, 1).astype(np.float32)
    return rif.Field(samples, grid, cam, i_max=float(samples.max())), a_true


@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_confidence_is_one_minus_root_score_ratio_to_the_best_distant_layer(noise):
    rng = fresh_rng(f"confidence-{noise}")
    field, a_true = _lambert_field(rng, noise)
    table = uniform_layers(*Z_RANGE, LAYERS)
    result = recover_depth(field, table, shadow_greylevels=1e-6)
    rays = field.camera.rays()
    E_all = field.samples.astype(np.float64).reshape(-1, 3, 4)
    assert result.determined.all()
    for y in range(3):
        for x in range(4):
            E, ray, k = E_all[:, y, x], rays[y, x], int(result.layer[y, x])
            far = [j for j in range(LAYERS) if abs(j - k) >= 2]
            s_other = min(_score(field, E, (table.representatives[j] - field.camera.C[2]) / ray[2], ray)
                          for j in far)
            s_best = float(result.score[y, x])
            expect = 1 - np.sqrt(min(s_best / s_other, 1.0))
            assert result.confidence[y, x] == pytest.approx(expect, abs=CONF_ABS), (y, x)
            if noise == 0:  # the true depth explains the samples up to float32 storage
                assert result.depth[y, x] == pytest.approx(a_true[y, x], rel=1e-3)
                assert result.confidence[y, x] > 0.99
    if noise:
        assert 0.05 < float(result.confidence.mean()) < 0.99  # neither extreme: the rule matters


def test_too_few_lit_samples_give_zero_confidence():
    rng = fresh_rng("confidence-undetermined")
    field, _ = _lambert_field(rng)
    samples = field.samples.copy()
    samples[:, :, 1, 2] = 0.0
    samples[0, :3, 1, 2] = field.samples[0, :3, 1, 2]  # three lit samples: MIN_LIT is 4
    dark = rif.Field(samples, field.grid, field.camera, field.i_max)
    result = recover_depth(dark, uniform_layers(*Z_RANGE, LAYERS), shadow_greylevels=1e-6)
    assert not result.determined[1, 2] and result.confidence[1, 2] == 0.0
    assert result.determined.sum() == 11 and np.all(result.confidence[result.determined] > 0)
