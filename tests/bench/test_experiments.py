"""The paper's experiments (app.bench.experiments, `rif experiment`) on tiny sizes.

Each test checks a property the paper or the math guarantees, not a recorded number:
the on-plane error of a field at 0.9x the 2D-safe bound stays under the bound's worst
case; the continuous off-plane relight is exact with the exact depth and for on-plane
lights; the Fig. 4 peak of a small constant-depth error sits near -z*/2 (App. C, first
order); the Fig. 11 error is first order in the depth error and the unmodified Eq. (5)
bound keeps it within the tolerance.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from app.cli import main
from app.bench import experiments as ex
from rif.core.lights import PointLight
from rif.theory.offplane import depth_error_bound
from rif.scenes.truth import exposure

TINY = ex.Config("tiny", (48, 36), 6, (16, 16), 9, 13, 12, 3, False)
EXACT = 1e-9  # relative: the continuous relight with exact depth is the truth up to rounding
FLOAT32_SLACK = 1e-3  # greylevels: float32 field storage (relative 6e-8 of <= 255)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
MAX_PNG_BYTES = 200_000
# Fig. 4 with a +-10% constant-depth error: App. C's first-order peak is at -z*/2 = -0.5;
# the slice samples z every 0.25 (13 over [0, -3]) and the parabola refines it, and the
# finite error moves it by a few hundredths (0.46..0.58 in the full run).
PEAK_SLACK = 0.2
# Fig. 11: Eq. (8) is first order in the depth error; doubling it doubles the error up to
# O(tau) terms (tau ~ da / |Aq| < 0.05 here), so the ratio stays well inside [1.6, 2.4].
LINEAR_RATIO = (1.6, 2.4)


def _seed(label: str) -> int:
    seed = int(os.environ.get("RIF_TEST_SEED") or np.random.SeedSequence().entropy % 2**32)
    print(f"[{label}] seed = {seed} (replay with RIF_TEST_SEED={seed})")
    return seed


def _pngs_ok(paths: list[str]) -> None:
    assert paths
    for p in paths:
        data = open(p, "rb").read()
        assert data[:8] == PNG_MAGIC, p
        assert 1000 < len(data) < MAX_PNG_BYTES, (p, len(data))


def test_centred_grid_has_the_exact_spacing():
    rng = np.random.default_rng(_seed("centred_grid"))
    for _ in range(20):
        a, w = rng.uniform(-3, 0), rng.uniform(0.5, 4)
        step = rng.uniform(0.05, 0.4)
        g = ex.centred_grid((a, a + w), (a, a + w / 2), step)
        assert g.dq == step and g.dr == step
        for lo, hi, (g0, g1), n in ((a, a + w, g.q_range, g.nq), (a, a + w / 2, g.r_range, g.nr)):
            if hi - lo >= step:  # else two samples (the least a grid holds) overhang it
                assert lo - 1e-12 <= g0 and g1 <= hi + 1e-12
            assert math.isclose(g0 - lo, hi - g1, abs_tol=1e-12)  # centred
            assert n == 2 or (n * step > hi - lo - 1e-9)  # one more would not fit


def test_onplane_within_the_2d_worst_case(tmp_path):
    seed = _seed("onplane")
    r = ex.onplane(TINY, seed=seed, out=tmp_path, factors=(0.9,), modes=("2d",))
    (f,) = r["fields"]
    assert math.isclose(f["spacing"], 0.9 * r["bounds"]["dq_2d"], rel_tol=1e-12)
    # 2D-safe: (dq^2 (B2_q + B2_r) / 8) in greylevels is 0.81 x 16 at 0.9x the bound
    assert math.isclose(f["predicted_max_2d"], 0.81 * 16, rel_tol=1e-9)
    assert f["smooth"]["max"] <= f["predicted_max_2d"] + FLOAT32_SLACK, f["smooth"]
    assert f["all"]["max"] > 0  # the field is really interpolated (lights between samples)
    lo, hi = np.array(r["light_box"])
    lights = np.array(r["lights"])
    assert np.all((lights >= lo) & (lights <= hi))
    _pngs_ok(r["figures"])
    json.dumps(r)  # JSON-ready without a default


def test_continuous_offplane_is_exact_with_exact_depth():
    rng = np.random.default_rng(_seed("continuous"))
    scene, gbuf, surf = ex._setup("glossy-blob", (40, 30))
    for _ in range(5):
        light = PointLight((*rng.uniform(-2, 2, 2), rng.uniform(-3, -0.01)))
        got = ex.continuous_offplane(scene, surf, surf.position, light)
        want = exposure(scene, gbuf, [light]).reshape(-1, 1)[surf.pixel]
        assert np.max(np.abs(got - want)) <= EXACT * np.max(np.abs(want)), light
    # an on-plane light needs no depth: any assumed point on the ray gives the truth
    light = PointLight((*rng.uniform(-2, 2, 2), 0.0))
    rays = scene.camera.rays().reshape(-1, 3)[surf.pixel]
    wrong = surf.position + rng.uniform(-0.3, 0.3, (surf.count, 1)) * rays
    got = ex.continuous_offplane(scene, surf, wrong, light)
    want = exposure(scene, gbuf, [light]).reshape(-1, 1)[surf.pixel]
    assert np.max(np.abs(got - want)) <= EXACT * np.max(np.abs(want))


def test_terminator_cells_are_where_the_exposure_switches_off():
    # Lambert (rho > 0): exposure > 0 exactly where N·L > 0, so the truth renderer judges
    # which cells straddle the terminator (lit under some of the five lights, not others).
    rng = np.random.default_rng(_seed("terminator"))
    scene, gbuf, surf = ex._setup("lambert-sphere", (40, 30))
    grid = ex.centred_grid(scene.grid.q_range, scene.grid.r_range, rng.uniform(0.3, 0.8))
    flagged_any = False
    for _ in range(4):
        q, r = rng.uniform(grid.q_range[0], grid.q_range[1]), rng.uniform(*grid.r_range)
        i0, j0 = (int(min(np.floor(x), n - 2)) for x, n in
                  zip(grid.index(q, r), (grid.nq, grid.nr), strict=True))
        pts = [(grid.q[i0 + a], grid.r[j0 + b]) for a in (0, 1) for b in (0, 1)] + [(q, r)]
        lit = np.stack([exposure(scene, gbuf, [PointLight((x, y, 0.0))]).reshape(-1)[surf.pixel]
                        > 0 for x, y in pts])
        want = lit.any(axis=0) & ~lit.all(axis=0)
        got = ex.terminator_mask(surf, grid, q, r)
        assert np.array_equal(got, want)
        flagged_any |= bool(got.any())
    assert flagged_any  # a sphere lit from the plane always has a terminator in view


def test_modified_depth_error_is_eq5_per_pixel():
    rng = np.random.default_rng(_seed("depth_error"))
    _, gbuf, _ = ex._setup("glossy-blob", (40, 30))
    eps, b0, b1 = rng.uniform(0.001, 0.1), rng.uniform(0.1, 10), rng.uniform(1, 60)
    da = ex.modified_depth_error(gbuf, eps, b0, b1, modified=True)
    rows, cols = np.nonzero(gbuf.coverage)
    for k in rng.choice(len(rows), 20, replace=False):
        j, i = rows[k], cols[k]
        want = depth_error_bound(gbuf.position[j, i, 2], eps, b0, b1, gbuf.view[j, i, 2], True)
        assert math.isclose(da[j, i], float(want), rel_tol=1e-12)
    assert np.all(da[~gbuf.coverage] == 0)


def test_fig4_small_error_peaks_near_half_z_star(tmp_path):
    r = ex.offplane_fig4(TINY, assumed=(0.9, 1.1), out=tmp_path)
    assert r["uncovered_pixel_lights"] == 0
    for a in r["assumed"]:
        cont = np.array(a["map_continuous"])
        assert np.max(cont[0]) < 1e-9  # z = 0: on-plane lights carry no depth error
        assert cont.max() > 1  # and off the plane the wrong depth shows
        for key in ("peak_centre_continuous", "peak_right_continuous"):
            pk = a[key]
            assert pk["interior"], (a["assumed_factor"], key, pk)
            assert abs(pk["z_refined"] / r["z_star"] + 0.5) < PEAK_SLACK, (key, pk)
    _pngs_ok(r["figures"])


def test_fig11_cli_first_order_and_eq5_sufficient(tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["experiment", "offplane-fig11", "--quick", "--json", "--out", str(out)]) == 0
    out_json = json.loads(capsys.readouterr().out)
    assert list(out_json) == ["offplane-fig11"], "--json wraps the figures in the experiment's name"
    r = out_json["offplane-fig11"]
    assert r["experiment"] == "offplane-fig11"
    _pngs_ok(r["figures"])
    for col in r["columns"].values():
        for row in col["rows"]:
            case = {(c["factor"], c["sign"]): c for c in row["cases"]}
            for s in (1, -1):
                one, two = case[(1.0, s)]["continuous_max"], case[(2.0, s)]["continuous_max"]
                assert LINEAR_RATIO[0] <= two / one <= LINEAR_RATIO[1], (row["z"], s, one, two)
                # the unmodified Eq. (5) bound (1/3 of the modified) is sufficient
                assert case[(1 / 3, s)]["continuous_max"] <= r["tolerance"], row["z"]
                assert case[(1.0, s)]["uncovered"] == 0


def test_cli_rejects_a_file_as_out(tmp_path, capsys):
    f = tmp_path / "x.png"
    f.write_bytes(b"")
    assert main(["experiment", "onplane", "--quick", "--out", str(f)]) == 2
    assert "--out must be a folder" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["bogus"])
def test_cli_unknown_experiment_is_usage_error(name, capsys):
    assert main(["experiment", name]) == 2
