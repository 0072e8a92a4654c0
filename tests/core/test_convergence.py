"""Relighting error against ground truth falls as O(dq^2) where Phi is smooth."""

import numpy as np

from rif.core.field import LightGrid
from rif.core.lights import PointLight
from rif.core.relight import relight
from rif.scenes.scene import gbuffer, load_scene
from rif.scenes.truth import exposure, synthesize

from tests.helpers import fresh_rng

# Eq. (1): |err| <= dq^2 B2 / 8 with B2 the local second derivative; halving dq divides
# the error by 4 up to where each light falls in its cell. Over many random lights
# the max settles near the leading term.
RATIO_RANGE = (3.0, 5.0)


def _lit_by_neighbours(scene, gbuf, grid, light):
    """Pixels lit (exposure > 0) by the novel light and its four neighbouring samples."""
    fi, fj = grid.index(*light.position[:2])
    i0, j0 = min(int(fi), grid.nq - 2), min(int(fj), grid.nr - 2)
    lit = gbuf.coverage & (exposure(scene, gbuf, [light])[..., 0] > 0)
    for dj in (0, 1):
        for di in (0, 1):
            sample = PointLight((grid.q[i0 + di], grid.r[j0 + dj], 0.0))
            lit &= exposure(scene, gbuf, [sample])[..., 0] > 0
    return lit


def test_error_falls_as_dq_squared():
    rng = fresh_rng("convergence")
    scene = load_scene("lambert-sphere").with_resolution(40, 30)
    gbuf = gbuffer(scene)
    coarse = LightGrid(-1.6, 0.2, 17, -1.6, 0.2, 17)
    fine = LightGrid(-1.6, 0.1, 33, -1.6, 0.1, 33)
    fields = {g.dq: synthesize(scene, grid=g, gbuf=gbuf, progress=False) for g in (coarse, fine)}
    worst = {g.dq: 0.0 for g in (coarse, fine)}
    for _ in range(200):
        light = PointLight((rng.uniform(-1.6, 1.6), rng.uniform(-1.6, 1.6), 0.0))
        truth = exposure(scene, gbuf, [light])
        mask = _lit_by_neighbours(scene, gbuf, coarse, light) & _lit_by_neighbours(
            scene, gbuf, fine, light)
        for dq, field in fields.items():
            err = np.abs(relight(field, [light], dtype=np.float64).image - truth)[..., 0]
            worst[dq] = max(worst[dq], float(err[mask].max(initial=0.0)))
    ratio = worst[0.2] / worst[0.1]
    print(f"max error dq=0.2: {worst[0.2]:.3e}, dq=0.1: {worst[0.1]:.3e}, ratio {ratio:.3f}")
    assert worst[0.1] > 0
    assert RATIO_RANGE[0] <= ratio <= RATIO_RANGE[1], f"ratio {ratio:.3f} not in {RATIO_RANGE}"
