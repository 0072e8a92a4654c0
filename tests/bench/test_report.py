"""The benchmark report (``app.bench.report``, ``app.bench.report_files``, ``rif bench report``).

The figures themselves are measurements and are never asserted; what is asserted is that
the harness measures what it says: every configuration of the matrix is present (measured
or marked unavailable with a reason), a row's error is the error of that relighter on those
lights against the float64 truth (recomputed here from scratch), the floor and storage
follow their definitions, the grids respect the cap and say so, and the files hold it all.
"""

import json

import numpy as np
import pytest

from app.cli import main
from app.bench import report, report_files, report_scene
from rif.core.relight import plane_query, relight
from rif.scenes.scene import load_scene
from rif.scenes.truth import exposure, synthesize

from tests.helpers import fresh_rng

REL = 1e-9  # float64 recomputation of the same arithmetic in another order
TINY = dict(width=24, max_axis=21, frames=50, timing_frames=1, warmup=0,
            spacings=("1x", "2x"), depths=("exact", "2"), counts=(1, 4),
            baselines=("hsh2",))


def _timer(step, frames, warmup):
    for _ in range(frames):
        step()
    return 1.0  # ms: a fixed clock (time is measured by the bench, not asserted here)


@pytest.fixture(scope="module")
def tiny():
    """One small report on lambert-sphere: NumPy float64 and GL hardware half."""
    seed = int(np.random.SeedSequence().entropy % 2**32)
    print(f"[report] seed = {seed}")
    opts = report.ReportOptions(scenes=("lambert-sphere",), seed=seed,
                                methods=("numpy-float64", "gl-hardware-half"), **TINY)
    return opts, report.run_report(opts, timer=_timer, bandwidth=lambda: 1e10, extreme=False)


def test_every_cell_is_present_measured_or_unavailable_with_a_reason(tiny):
    opts, rep = tiny
    work_grids = rep["scenes"]["lambert-sphere"]["grids"]
    cells = report.config_cells(opts, work_grids)
    ids = [r["id"] for r in rep["configs"]]
    assert len(ids) == len(set(ids)) == len(cells)
    assert {f"lambert-sphere/{report.config_id(c)}" for c in cells} == set(ids)
    kinds = {(r["kind"], r["depth"]) for r in rep["configs"]}
    assert {("on-plane", None), ("off-plane", "exact"), ("off-plane", "2"),
            ("directional", "exact"), ("directional", "2")} <= kinds
    assert {r["lights"] for r in rep["configs"]} == {1, 4}
    for r in rep["configs"]:
        if r["status"] == "ok":
            assert r["pixels"] > 0 and r["max"] >= r["p99"] >= 0 and r["nonfinite"] == 0, r["id"]
            assert 0 < r["coverage"] <= 1
        else:
            assert r["status"] == "unavailable" and r["reason"], r["id"]
    numpy_rows = [r for r in rep["configs"] if r["method"] == "numpy-float64"]
    assert all(r["status"] == "ok" for r in numpy_rows)


def test_a_rows_error_is_the_relighters_error_against_the_truth(tiny):
    opts, rep = tiny
    rng = np.random.default_rng(opts.seed)  # replay the report's novel lights
    work = report_scene.prepare_scene("lambert-sphere", rng, width=opts.width,
                                      spacings=opts.spacings, max_axis=opts.max_axis,
                                      frames=opts.frames, counts=opts.counts)
    fld = synthesize(work.scene, grid=work.grids["1x"].grid, gbuf=work.gbuf, progress=False)
    rows = {r["id"]: r for r in rep["configs"]}
    for kind in ("on-plane", "off-plane"):
        pool, errs = work.pools[kind], []
        for idx in work.frames[(kind, 4)]:
            lights = report_scene.frame_lights(pool, idx)
            truth = exposure(work.scene, work.gbuf, lights)
            out = relight(fld, lights, policy="zero", dtype=np.float64,
                          depth=None if kind == "on-plane" else fld.depth)
            use = out.coverage & work.gbuf.coverage
            errs.append((np.abs(out.image - truth).max(axis=-1) * 255 / fld.i_max)[use])
        errs = np.concatenate(errs)
        depth = "" if kind == "on-plane" else "/depth=exact"
        row = rows[f"lambert-sphere/1x/numpy-float64/{kind}{depth}/n=4"]
        assert row["pixels"] == errs.size
        assert abs(row["max"] - errs.max()) <= REL * errs.max() + 1e-12, (kind, row["max"])
        assert abs(row["mean"] - errs.mean()) <= REL * errs.mean() + 1e-12
        assert row["max"] > 0, "an error of exactly 0 would mean the truth was compared to itself"


def test_frame_truth_is_the_superposed_truth():
    rng = fresh_rng("report-superposition")
    work = report_scene.prepare_scene("lambert-sphere", rng, width=16, spacings=("1x",),
                                      frames=50, counts=(16,))
    for kind, pool in work.pools.items():
        idx = work.frames[(kind, 16)][int(rng.integers(50))]
        assert len(set(idx.tolist())) == 16
        want = exposure(work.scene, work.gbuf, report_scene.frame_lights(pool, idx))
        got = report_scene.frame_truth(pool, idx)
        assert np.max(np.abs(got - want)) <= REL * np.max(np.abs(want)), kind


def test_novel_lights_aim_the_centre_at_targets_inside_the_grid():
    rng = fresh_rng("report-lights")
    work = report_scene.prepare_scene("lambert-sphere", rng, width=16, spacings=("1x",),
                                      frames=50, counts=(1,))
    g, c = work.scene.grid, work.centre
    (qa, qb), (ra, rb) = g.q_range, g.r_range
    for kind in ("off-plane", "directional"):
        for light in work.pools[kind].lights:
            qr, _, lit = plane_query(c[None, None], light)
            q, r = qr[0, 0]
            assert lit[0, 0] and qa < q < qb and ra < r < rb, (kind, light)
            # the centre's irradiance equals that of a unit light at the target
            t = np.array([q, r, 0.0])
            irr = float(light.intensity[0]) * (
                1 / np.sum((np.asarray(light.position) - c) ** 2) if kind == "off-plane" else 1.0)
            assert abs(irr * np.sum((t - c) ** 2) - 1) <= 1e-9, (kind, light)
    zs = [x.position[2] for x in work.pools["off-plane"].lights]
    assert min(zs) < 0 < max(zs), "the off-plane pool needs lights behind and in front"


def test_grids_respect_the_cap_and_report_it():
    rng = fresh_rng("report-grids")
    scene = load_scene("glossy-blob")
    bound = float(rng.uniform(0.01, 0.2))
    grids = report_scene.choose_grids(scene, {"2d": bound, "paper": bound * 2**0.5},
                                      tuple(report_scene.SPACINGS), 31)
    stretch = {g.stretch for g in grids.values()}
    assert len(stretch) == 1  # one factor for the whole scene keeps the spacings' ratios
    for lab, g in grids.items():
        assert g.grid.nq <= 31 and g.grid.nr <= 31, lab
        d = g.as_dict()
        assert d["capped"] == (g.stretch > 1)
        assert max(g.grid.dq, g.grid.dr) <= g.requested * (1 + 1e-6), lab
        assert d["achieved_over_bound"] == pytest.approx(max(g.grid.dq, g.grid.dr) / g.bound)
    if grids["0.5x"].stretch > 1:  # the finest fills the cap exactly
        assert max(grids["0.5x"].grid.nq, grids["0.5x"].grid.nr) in (30, 31)


def test_floor_storage_and_ratio_follow_their_definitions(tiny):
    _, rep = tiny
    s = rep["scenes"]["lambert-sphere"]
    w, h = s["resolution"]
    for r in rep["configs"]:
        if r["status"] != "ok":
            continue
        assert r["ratio_to_floor"] == pytest.approx(r["ms"] / r["floor_ms"])
        assert r["floor_ms"] == pytest.approx(r["frame_bytes"] / 1e10 * 1e3)
        if r["family"] != "rif":
            continue
        bps = 2 if r["precision"] == "half" else 4
        depth = 0 if r["kind"] == "on-plane" else s["depths"][r["depth"]]["bytes"]
        nq, nr = r["grid"]
        assert r["frame_bytes"] == 4 * r["lights"] * w * h * 1 * bps + depth, r["id"]
        assert r["storage_bytes"] == nq * nr * w * h * bps + depth, r["id"]
    assert s["depths"]["exact"]["bytes"] == 4 * w * h
    assert s["depths"]["2"]["layers"] == 2 and s["depths"]["2"]["bytes"] < 4 * w * h


def test_unavailable_configurations_are_kept_with_the_reason():
    opts = report.ReportOptions(scenes=("lambert-sphere",), gl=False, seed=1,
                                methods=("numpy-float32", "gl-exact-float"), **TINY)
    rep = report.run_report(opts, timer=_timer, bandwidth=lambda: 1e10, extreme=False)
    gl = [r for r in rep["configs"] if r["backend"] == "gl"]
    assert gl and all(r["status"] == "unavailable" and "GL disabled" in r["reason"] for r in gl)
    assert all(r["status"] == "ok" for r in rep["configs"] if r["method"] == "numpy-float32")


def test_pareto_front_is_exactly_the_non_dominated_rows():
    rng = fresh_rng("report-pareto")
    rows = [{"id": str(k), "status": "ok", "ms": float(a), "p99": float(b)}
            for k, (a, b) in enumerate(rng.random((60, 2)))]
    front = set(report.pareto_front(rows))

    def dominated(r):
        return any(o["ms"] <= r["ms"] and o["p99"] <= r["p99"] and o is not r for o in rows)

    assert front and front == {r["id"] for r in rows if not dominated(r)}


def test_files_hold_every_row_and_the_readme_block(tiny, tmp_path):
    _, rep = tiny
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{report_files.README_START}\nold\n{report_files.README_END}\nend\n")
    rep = json.loads(json.dumps(rep))  # what a reader of report.json gets
    rep["scenes"]["glossy-blob"] = rep["scenes"]["lambert-sphere"]  # the README's scene
    for r in list(rep["configs"]):
        rep["configs"].append({**r, "scene": "glossy-blob", "id": "g/" + r["id"]})
    files = report_files.write_report(rep, tmp_path / "out", readme=str(readme))
    names = {f.name for f in files}
    assert {"report.json", "report.md", "error_vs_time_lambert-sphere.png",
            "error_vs_storage_lambert-sphere.png", "histograms_lambert-sphere.png"} <= names
    for f in files:
        assert f.stat().st_size > 0
    back = json.loads((tmp_path / "out" / "report.json").read_text())
    assert len(back["configs"]) == len(rep["configs"])
    assert set(back["scenes"]["lambert-sphere"]["pareto_by_kind"]) == set(report.KINDS)
    md = (tmp_path / "out" / "report.md").read_text()
    assert md.count("| 1x | numpy-float64 |") >= 1
    assert md.count("\n| ") >= len(rep["configs"])
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("end\n") and "old" not in text
    assert "out/error_vs_time_glossy-blob.png" in text and "| 1x | gl-hardware-half |" in text


def test_cli_bench_report_writes_the_outputs(tmp_path, capsys):
    out = tmp_path / "rep"
    argv = ["bench", "report", "--scene", "lambert-sphere", "--width", "12", "--max-axis", "9",
            "--timing-frames", "1", "--no-gl", "--no-extreme", "--out", str(out), "--json"]
    assert main(argv) == 0
    figures = json.loads(capsys.readouterr().out)
    assert {p.split("/")[-1] for p in figures["files"]} >= {"report.json", "report.md"}
    assert figures["options"]["gl"] is False and figures["options"]["max_axis"] == 9
    ok = [r for r in figures["configs"] if r["status"] == "ok"]
    assert {r["spacing"] for r in ok} == set(report_scene.SPACINGS)
    assert {r["family"] for r in ok} == {"rif", "ptm", "hsh"}
    assert main(["bench", "report", "--scene", "no-such-scene", "--out", str(out)]) == 2
    assert "not a preset" in capsys.readouterr().err


def test_directional_field_rows_measure_that_field(tmp_path):
    """``dir-1x`` rows: a directional field at its directional bound; directional lights
    read it without depth, point lights from depth; a row's error is recomputed here."""
    seed = int(np.random.SeedSequence().entropy % 2**32)
    print(f"[report-directional] seed = {seed}")
    opts = report.ReportOptions(scenes=("lambert-sphere",), seed=seed, methods=("numpy-float64",),
                                **{**TINY, "spacings": ("1x", "dir-1x"), "baselines": ()})
    rep = report.run_report(opts, timer=_timer, bandwidth=lambda: 1e10, extreme=False)
    rows = {(r["kind"], r["depth"]): r for r in rep["configs"] if r["spacing"] == "dir-1x"}
    assert set(rows) == {("directional", None), ("on-plane", "exact"), ("on-plane", "2"),
                         ("off-plane", "exact"), ("off-plane", "2")}
    assert all(r["status"] == "ok" and r["field_kind"] == "directional" for r in rows.values())
    g = rep["scenes"]["lambert-sphere"]["grids"]["dir-1x"]
    assert g["bound_mode"] == "directional" and g["achieved_over_bound"] <= 1 + 1e-9
    row = rows[("directional", None)]
    assert row["bound"] is not None and row["max_smooth"] <= row["bound"] + 1e-9
    # recompute the directional row's max error from scratch
    rng = np.random.default_rng(seed)
    work = report_scene.prepare_scene("lambert-sphere", rng, width=TINY["width"],
                                      spacings=("1x", "dir-1x"), max_axis=TINY["max_axis"],
                                      frames=TINY["frames"], counts=(1,))
    grid = work.grids["dir-1x"].grid
    assert [grid.nq, grid.nr] == row["grid"]
    field = synthesize(work.scene, grid=grid, gbuf=work.gbuf, progress=False,
                       light_kind="directional")
    worst = 0.0
    for light in work.pools["directional"].lights:
        out = relight(field, [light], policy="zero", dtype=np.float64)
        truth = exposure(work.scene, work.gbuf, [light])
        use = out.coverage & work.gbuf.coverage
        err = np.abs(out.image - truth).max(axis=-1)[use] * 255 / work.i_max
        worst = max(worst, float(err.max(initial=0)))
    assert np.isclose(worst, row["max"], rtol=REL), (worst, row["max"])
