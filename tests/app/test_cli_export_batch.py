"""`rif export`, batch `rif relight` and relighting .ptm/.rti/relight inputs, end to end."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from app.cli import main
from rif.core.field import LightGrid
from rif.core.relight import relight
from rif.io.fieldfile import read_field, write_field
from rif.io.images import read_image
from rif.io.lightfiles import read_lights
from rif.io.rtiformats import read_fitted
from rif.recover.baselines import fit
from rif.recover.basis_error import random_directions
from tests.helpers import fresh_rng, random_field


@pytest.fixture(scope="module")
def scene_field(tmp_path_factory):
    """A small glossy-blob field that records its preset (so truth is known)."""
    from rif.scenes.scene import load_scene
    from rif.scenes.truth import synthesize

    scene = load_scene("glossy-blob").with_resolution(24, 18)
    field = synthesize(scene, grid=LightGrid(-2, 0.5, 9, -2, 0.5, 9), progress=False)
    path = tmp_path_factory.mktemp("field") / "blob.exr"
    write_field(path, field)
    return path


def _run_json(capsys, argv) -> dict:
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])  # after seed lines


@pytest.mark.parametrize("fmt,basis", [("ptm", "ptm-lrgb"), ("ptm", "ptm-rgb"),
                                       ("relight", "ptm-lrgb"), ("relight", "hsh3")])
def test_export_matches_rifs_own_fit_at_random_lights(scene_field, tmp_path, capsys, fmt,
                                                      basis):
    """The exported file, read back and evaluated at 20 random lights, equals rif's own
    evaluation of the same basis (fitted here) within 1 greylevel + the declared 8-bit
    quantisation."""
    out = tmp_path / ("web" if fmt == "relight" else "x.ptm")
    figures = _run_json(capsys, ["export", str(scene_field), "--format", fmt, "--basis",
                                 basis, "-o", str(out)])
    field = read_field(scene_field)
    own = fit(field, basis)  # per-pixel directions: the field has depth
    gain = 255.0 / (field.i_max * own.centre[2] ** 2)
    assert figures["gain"] == pytest.approx(gain)
    back = read_fitted(out)
    declared = figures["errors"]["file_vs_basis"]["declared"]
    rng = fresh_rng(f"export-{fmt}-{basis}")
    worst = 0.0
    for light in random_directions(rng, 20):
        ours = own.evaluate(light) * gain  # the file's display greylevels
        theirs = back.fit.evaluate(light) * (255.0 / back.i_max) * \
            (gain * back.i_max / 255.0 if back.details.get("units") == "rif" else 1.0)
        worst = max(worst, float(np.abs(ours - theirs).max()))
    assert worst <= 1.0 + declared, (fmt, basis, worst, declared)
    assert figures["size_bytes"] > 0 and figures["directions"].startswith("per pixel")
    for key in ("basis_vs_field", "file_vs_field", "file_vs_basis", "truth"):
        assert key in figures["errors"]
    assert figures["errors"]["truth"]["file"]["max"] > 0


def test_export_bilinear_and_rti_report_their_errors(scene_field, tmp_path, capsys):
    fig = _run_json(capsys, ["export", str(scene_field), "--format", "relight", "--basis",
                             "bilinear", "--grid", "6", "--planes", "6", "-o", str(tmp_path / "b")])
    assert fig["file"]["type"] == "bilinear" and fig["file"]["nplanes"] == 6
    assert {"compressed_vs_field", "basis_vs_field"} <= set(fig["errors"])
    fig = _run_json(capsys, ["export", str(scene_field), "--format", "rti", "-o",
                             str(tmp_path / "x.rti")])
    assert fig["basis"] == "hsh3" and fig["size_bytes"] == (tmp_path / "x.rti").stat().st_size


def test_export_refuses_a_basis_the_format_cannot_hold(scene_field, tmp_path, capsys):
    assert main(["export", str(scene_field), "--format", "ptm", "--basis", "hsh3",
                 "-o", str(tmp_path / "x.ptm")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--basis" in err and not (tmp_path / "x.ptm").exists()


def _field(tmp_path, rng):
    path = tmp_path / "f.exr"
    write_field(path, random_field(rng, depth=True))
    return path


def test_batch_writes_one_image_per_light(tmp_path, capsys):
    rng = fresh_rng("batch")
    path = _field(tmp_path, rng)
    (tmp_path / "l.csv").write_text("point,0.1,-0.2,0\npoint,-0.3,0.1,0\n"
                                    "point,0.0,0.0,-0.4\ndirectional,0.1,0.2,-1\n")
    fig = _run_json(capsys, ["relight", str(path), "--lights", str(tmp_path / "l.csv"),
                             "--out-dir", str(tmp_path / "out"), "--ext", "exr",
                             "--backend", "numpy"])
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == \
        ["0000.exr", "0001.exr", "0002.exr", "0003.exr"]
    assert fig["images"] == 4 and len(fig["per_image_ms"]) == 4
    field = read_field(path)
    for i, light in enumerate(read_lights(tmp_path / "l.csv")):
        image, _ = read_image(tmp_path / "out" / f"{i:04d}.exr")
        expected = relight(field, [light]).image
        assert np.allclose(image, expected, atol=1e-6), i
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.exr", "l.csv", "out"]


def test_bad_light_line_fails_before_writing(tmp_path, capsys):
    rng = fresh_rng("batch-bad")
    path = _field(tmp_path, rng)
    (tmp_path / "l.lp").write_text("3\na.jpg 0 0 1\nb.jpg 0,1 zz 0,9\nc.jpg 0 0.1 1\n")
    out = tmp_path / "out"
    assert main(["relight", str(path), "--lights", str(tmp_path / "l.lp"), "--out-dir",
                 str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "l.lp:3" in err
    assert not out.exists()
    out.mkdir()
    (out / "keep.png").write_bytes(b"x")
    assert main(["relight", str(path), "--lights", str(tmp_path / "l.lp"), "--out-dir",
                 str(out)]) == 2
    assert [p.name for p in out.iterdir()] == ["keep.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.exr", "l.lp", "out"]


def test_path_orbit_and_animation(tmp_path, capsys):
    rng = fresh_rng("path")
    path = _field(tmp_path, rng)
    args = ["relight", str(path), "--path", "orbit:6,50", "--backend", "numpy"]
    fig = _run_json(capsys, [*args, "--out-dir", str(tmp_path / "o")])
    assert fig["images"] == 6 and len(list((tmp_path / "o").iterdir())) == 6
    assert main(["relight", str(path), "--path", "orbit:0", "--out-dir",
                 str(tmp_path / "p")]) == 2
    pytest.importorskip("imageio")  # the rif[video] extra
    fig = _run_json(capsys, [*args, "--out-dir", str(tmp_path / "a"), "--animation",
                             str(tmp_path / "a.gif")])
    assert (tmp_path / "a.gif").stat().st_size > 0 and fig["animation"].endswith("a.gif")


def test_relight_a_ptm_file_and_refuse_point_lights(scene_field, tmp_path, capsys):
    ptm = tmp_path / "x.ptm"
    assert main(["export", str(scene_field), "--format", "ptm", "-o", str(ptm)]) == 0
    capsys.readouterr()
    assert main(["relight", str(ptm), "--directional", "0.2,0.1,-1", "-o",
                 str(tmp_path / "r.exr")]) == 0
    image, i_max = read_image(tmp_path / "r.exr")
    from rif.core.lights import DirectionalLight

    expected = read_fitted(ptm).fit.evaluate(DirectionalLight((0.2, 0.1, -1)))
    assert i_max == 1.0 and np.allclose(image, expected, atol=1e-6)
    assert np.ptp(image) > 0.05
    assert main(["relight", str(ptm), "--light", "0.1,0.1", "-o", str(tmp_path / "p.exr")]) == 2
    assert "no object centre" in capsys.readouterr().err


HEAVY = ("moderngl", "matplotlib", "scipy", "imgui_bundle", "glfw", "tqdm")


def _imported(argv: list[str]) -> list[str]:
    code = ("import sys; from app.cli import main; main(sys.argv[1:]); "
            f"print(sorted(m for m in {(*HEAVY, 'numpy', 'OpenEXR', 'PIL')!r} "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True,
                         timeout=120)
    return json.loads(out.stdout.strip().splitlines()[-1].replace("'", '"'))


def test_help_imports_no_heavy_module():
    assert _imported(["--help"]) == []


def test_one_light_numpy_relight_imports_no_gl_gui_or_plot_module(tmp_path):
    rng = fresh_rng("startup")
    path = _field(tmp_path, rng)
    mods = _imported(["relight", str(path), "--light", "0.1,0.2", "-o", str(tmp_path / "x.exr"),
                      "--backend", "numpy"])
    assert "numpy" in mods and not set(mods) & {*HEAVY, "PIL"}, mods  # PNGs: rif.io.png


def test_export_of_a_directional_field_uses_the_capture_lights(tmp_path, capsys):
    from rif.core.field import Field

    rng = fresh_rng("export-directional")
    base = random_field(rng)
    grid = LightGrid(-0.8, 0.4, 5, -0.6, 0.4, 4)
    field = Field(base.samples, grid, base.camera, base.i_max, light_kind="directional")
    write_field(tmp_path / "d.exr", field)
    fig = _run_json(capsys, ["export", str(tmp_path / "d.exr"), "--format", "rti", "--basis",
                             "hsh2", "-o", str(tmp_path / "d.rti")])
    assert fig["directions"].startswith("capture lights") and fig["reference_distance"] == 1.0
    assert fig["errors"]["basis_vs_field"]["lights"] == 20


def test_import_of_a_ptm_is_a_directional_field_of_its_basis(scene_field, tmp_path, capsys):
    """`rif import FILE.ptm` samples the basis on a (u, v) grid: each sample is the basis
    under the unit directional light of its node, and the sampling error is reported."""
    from rif.core.directional import coords_direction
    from rif.core.lights import DirectionalLight

    ptm = tmp_path / "x.ptm"
    assert main(["export", str(scene_field), "--format", "ptm", "-o", str(ptm)]) == 0
    capsys.readouterr()
    fig = _run_json(capsys, ["import", str(ptm), "-o", str(tmp_path / "f.exr"), "--spacing",
                             "0.25"])
    field = read_field(tmp_path / "f.exr")
    assert field.light_kind == "directional" and (field.grid.nq, field.grid.nr) == (9, 9)
    basis = read_fitted(ptm).fit
    for j, i in ((0, 0), (4, 4), (2, 7)):
        w = coords_direction(field.grid.q[i], field.grid.r[j])
        assert np.allclose(field.samples[j, i], basis.evaluate(DirectionalLight(tuple(w))),
                           atol=1e-6)
    assert fig["sampling_error"]["lights"] == 20 and fig["sampling_error"]["max"] >= 0
