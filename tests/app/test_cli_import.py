"""rif simulate + rif import from the command line; bad input: one line, exit 2, no field."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from app.cli import main
from rif.io.fieldfile import read_field

SIM = ["lambert-sphere", "--resolution", "32x24", "--spacing", "1", "--format", "png", "--bits", "8"]


def _simulate(folder, *extra):
    assert main(["simulate", *SIM, "-o", str(folder), *extra]) == 0


def _import_args(capsys, folder, *extra):
    capsys.readouterr()
    assert main(["simulate", *SIM, "-o", str(folder), "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)["import_args"]


def test_simulate_then_import_writes_a_field_and_json(tmp_path, capsys):
    args = _import_args(capsys, tmp_path / "cap")
    out = tmp_path / "f.exr"
    assert main(["import", str(tmp_path / "cap"), "-o", str(out), *args, "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    f = read_field(out)
    assert (f.grid.nq, f.grid.nr) == (5, 5) and rep["images"] == 25 and f.i_max == pytest.approx(0.06)
    assert rep["saturated_pixels"] == (0 if f.mask is None else int((~f.mask).sum()))
    assert rep["method"].startswith("regular lattice")


def _expect_bad(capsys, argv, out, fragment):
    out.write_bytes(b"old")
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and fragment in err, err
    assert out.read_bytes() == b"old", "an existing output must survive a failed import"


def test_bad_captures_exit_2_with_one_line_and_no_field(tmp_path, capsys):
    cap = tmp_path / "cap"
    args = _import_args(capsys, cap)
    out = tmp_path / "f.exr"
    lp = (cap / "lights.lp").read_text().splitlines()
    cases = []
    (tmp_path / "empty").mkdir()
    cases.append((tmp_path / "empty", "no light file"))
    for name, text, fragment in (
        ("count", [str(len(lp)), *lp[1:-1]], "count line says"),
        ("missing", [lp[0], lp[1].replace("img_0000", "gone"), *lp[2:]], "missing"),
    ):
        (cap / f"{name}.lp").write_text("\n".join(text) + "\n")
        cases.append((cap / f"{name}.lp", fragment))
    for capture, fragment in cases:
        _expect_bad(capsys, ["import", str(capture), "-o", str(out), *args], out, fragment)
    (cap / "count.lp").unlink()
    (cap / "missing.lp").unlink()
    _expect_bad(capsys, ["import", str(cap), "-o", str(out), *args[:-2], "--lights", "directions"], out,
                "direction")  # positions read as directions: z = 0 is not the camera's side


def test_unreadable_differently_sized_nonplanar_and_saturated(tmp_path, capsys):
    out = tmp_path / "f.exr"
    for case, fragment in (("unreadable", "cannot read the image"), ("size", "all images must match"),
                           ("nonplanar", "not on a plane"), ("saturated", "every pixel is saturated")):
        cap = tmp_path / case
        args = _import_args(capsys, cap)
        if case == "unreadable":
            (cap / "img_0003.png").write_bytes(b"not a png")
        elif case == "size":
            Image.fromarray(np.zeros((10, 10), np.uint8)).save(cap / "img_0003.png")
        elif case == "nonplanar":
            lines = (cap / "lights.lp").read_text().splitlines()
            name, x, y, _ = lines[4].split()
            lines[4] = f"{name} {x} {y} -0.7"
            (cap / "lights.lp").write_text("\n".join(lines) + "\n")
        else:
            for p in cap.glob("*.png"):
                Image.fromarray(np.full((24, 32), 255, np.uint8)).save(p)
        _expect_bad(capsys, ["import", str(cap), "-o", str(out), *args], out, fragment)


def test_scattered_import_writes_the_error_map(tmp_path, capsys):
    cap = tmp_path / "cap"
    args = _import_args(capsys, cap, "--kind", "random", "--count", "40")
    out, emap = tmp_path / "f.exr", tmp_path / "loo.png"
    assert main(["import", str(cap), "-o", str(out), *args, "--error-map", str(emap), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["loo_lights"] > 0 and rep["loo_max"] >= rep["loo_rms"] > 0
    loo = np.asarray(Image.open(emap))
    assert loo.shape == (24, 32) and loo.max() == min(255, np.rint(rep["loo_max"]))
