"""Honest output: synth warns when sampled coarser than its bound, relight counts the
pixels whose query leaves the light grid, progress never goes silent off a terminal."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

import rif
from app.cli import main
from rif.core.relight import outside_grid
from rif.io.fieldfile import read_field, write_field
from rif.progress import LineProgress
from rif.scenes.scene import gbuffer, load_scene
from rif.scenes.truth import synthesize
from rif.theory.sampling import scene_spacing
from tests.helpers import fresh_rng

SIZE = (40, 30)  # pixels: enough for the bound's view cone, quick to synthesise


def _synth(tmp_path, capsys, *extra):
    out = tmp_path / "f.exr"
    code = main(["synth", "lambert-sphere", "-o", str(out), "--resolution",
                 f"{SIZE[0]}x{SIZE[1]}", "--json", *extra])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out), captured.err, out


def test_synth_warns_and_records_when_coarser_than_the_bound(tmp_path, capsys):
    scene = load_scene("lambert-sphere").with_resolution(*SIZE)
    bound, _ = scene_spacing(scene, gbuffer(scene), tolerance=16.0, mode="2d")
    coarse = 1.3 * bound  # an independent figure: the bound itself, from the library
    figures, err, out = _synth(tmp_path, capsys, "--spacing", f"{coarse:.6g}")
    s = figures["sampling"]
    assert s["coarser_than_bound"] and s["bound"] == pytest.approx(bound, rel=1e-9)
    assert s["ratio"] == pytest.approx(max(s["dq"], s["dr"]) / bound)
    assert err.count("warning:") == 1 and "coarser than the 2D-safe sampling bound" in err
    assert read_field(out).meta["sampling"]["coarser_than_bound"] is True
    figures, err, out = _synth(tmp_path, capsys, "--spacing", "auto")
    assert not figures["sampling"]["coarser_than_bound"] and "warning" not in err
    assert read_field(out).meta["sampling"]["warning"] == ""


def _small_sphere():
    scene = load_scene("lambert-sphere").with_resolution(24, 18)
    return scene, synthesize(scene)


def test_outside_grid_counts_pixels_like_the_plane_intersection():
    rng = fresh_rng("outside-grid")
    scene, field = _small_sphere()
    g, gbuf = field.grid, gbuffer(scene)
    (qa, qb), (ra, rb) = g.q_range, g.r_range
    inside_light = rif.PointLight((rng.uniform(qa, qb), rng.uniform(ra, rb), 0.0))
    outside_light = rif.PointLight((qb + rng.uniform(0.1, 3), rng.uniform(ra, rb), 0.0))
    assert not outside_grid(field, [inside_light]).any()
    np.testing.assert_array_equal(outside_grid(field, [outside_light]), gbuf.coverage)
    # Off the plane: the line from each surface point (the scene's own G-buffer) through
    # the light meets z = 0 at A + t (L - A), t = A_z / (A_z - L_z).
    # q* = (1 - t) A_q + t L_q with t ~ 0.4 runs across q = 2 over the sphere.
    light = rif.PointLight((rng.uniform(4.8, 5.2), rng.uniform(-0.5, 0.5), -rng.uniform(2.8, 3.2)))
    a = gbuf.position[gbuf.coverage]
    lpos = np.asarray(light.position)
    t = a[:, 2] / (a[:, 2] - lpos[2])
    q = a[:, :2] + t[:, None] * (lpos[:2] - a[:, :2])
    expected = np.zeros(gbuf.coverage.shape, bool)
    expected[gbuf.coverage] = (q[:, 0] < qa) | (q[:, 0] > qb) | (q[:, 1] < ra) | (q[:, 1] > rb)
    got = outside_grid(field, [light])
    assert 0 < expected.sum() < gbuf.coverage.sum(), "the light must split the pixels"
    np.testing.assert_array_equal(got, expected)


def test_relight_notes_a_light_outside_the_grid(tmp_path, capsys):
    _, field = _small_sphere()
    path = tmp_path / "s.exr"
    write_field(path, field)
    code = main(["relight", str(path), "--light", "5,5", "--backend", "numpy", "-o",
                 str(tmp_path / "r.png"), "--json"])
    captured = capsys.readouterr()
    assert code == 0
    outside = json.loads(captured.out)["outside_grid"]
    assert outside["pixels"] == int(field.mask.sum()) and outside["fraction"] == 1.0
    assert "note: light(s) at q, r = (5, 5) lie outside the light grid" in captured.err
    code = main(["relight", str(path), "--light", "0.1,0.2", "--backend", "numpy", "-o",
                 str(tmp_path / "r.png"), "--json"])
    captured = capsys.readouterr()
    assert json.loads(captured.out)["outside_grid"]["pixels"] == 0 and "note" not in captured.err


def test_line_progress_prints_periodic_lines_without_carriage_returns():
    stream = io.StringIO()
    bar = LineProgress(10, "work", "light", period=0.0, stream=stream)
    for _ in range(10):
        bar.update(1)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert lines[0].startswith("work: 0/10 light (0%)") and lines[0].endswith("started")
    assert lines[-1].startswith("work: 10/10 light (100%)") and lines[-1].endswith("done")
    assert len(lines) == 12  # start, one per update at period 0, done
