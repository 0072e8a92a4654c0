"""rif plan: the planned grid meets the bound; a budget buys the finest grid it can."""

from __future__ import annotations

import json

import numpy as np

from app.cli import main
from rif.capture.lightfile import read_light_file
from rif.capture.placement import regular_lattice
from rif.capture.plan import grid_for_budget
from rif.theory.sampling import ViewCone, b2_numeric
from rif.theory.brdf import parse_brdf
from tests.helpers import fresh_rng


def test_plan_writes_a_grid_within_the_bound(tmp_path, capsys):
    rng = fresh_rng("plan")
    rho, zmin, tol = float(rng.uniform(0.1, 0.3)), float(rng.uniform(1.0, 3.0)), float(rng.uniform(4, 16))
    out = tmp_path / "p.lp"
    capsys.readouterr()
    assert main(["plan", "--brdf", f"lambert:{rho}", "--zmin", str(zmin), "--tolerance", str(tol),
                 "--extent", "-2,2,-1,1", "-o", str(out), "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    lights = read_light_file(out)
    lattice = regular_lattice(lights.vectors[:, :2])
    assert lattice is not None and np.allclose(lights.vectors[:, 2], 0)
    grid, _ = lattice
    assert grid.count == fig["count"] and np.isclose(grid.q_range, (-2, 2)).all()
    # the 2D-safe bilinear error of this grid, from the certified B2 search (independent of the plan)
    b2 = b2_numeric(parse_brdf(f"lambert:{rho}"), zmin, ViewCone((0.0, 0.0, -1.0), np.radians(25.0)))
    err = (grid.dq**2 * b2.B2 + grid.dr**2 * b2.B2_r) / 8 * 255 / 1.0
    assert err <= tol * (1 + 1e-6), f"planned grid errs by {err:.4g} > {tol:.4g} greylevels"
    assert err <= fig["expected_worst_error"] * (1 + 1e-6) <= tol * (1 + 1e-6)
    assert read_light_file(out.with_suffix(".csv")).count == grid.count


def test_budget_gives_the_finest_grid_of_at_most_n_lights():
    rng = fresh_rng("budget")
    for _ in range(5):
        n = int(rng.integers(4, 400))
        q, r = (0.0, float(rng.uniform(0.5, 4))), (0.0, float(rng.uniform(0.5, 4)))
        g = grid_for_budget(q, r, n)
        assert g.count <= n
        h = max(g.dq, g.dr)
        # brute force: no grid spanning the ranges with nq, nr nodes beats it within the budget
        for nq in range(2, n + 1):
            for nr in range(2, n // nq + 1):
                assert max(q[1] / (nq - 1), r[1] / (nr - 1)) >= h - 1e-12, (nq, nr, h)
