"""`rif compress`, `rif synth --codec` and `rif relight` of a .rifz: figures, exit codes,
one-line errors, and an existing output that survives a failed run."""

import json

import numpy as np

from app.cli import main
from rif.io.fieldfile import write_field
from rif.io.images import read_image
from rif.store.file import read_compressed

from tests.helpers import fresh_rng
from tests.store.helpers import smooth_field


def _run(capsys, *argv):
    capsys.readouterr()  # drop what came before (the seed line)
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_compress_then_relight(tmp_path, capsys):
    field = smooth_field(fresh_rng("cli-compress"), depth=True)
    write_field(tmp_path / "f.exr", field)
    rc, out, err = _run(capsys, "compress", str(tmp_path / "f.exr"), "-o", str(tmp_path / "f.rifz"),
                        "--codec", "dct", "--max-added-error", "2", "--block", "4", "--json")
    assert rc == 0, err
    figures = json.loads(out)
    assert figures["certificate"]["measured_max"] <= 2.0 and figures["block"] == [4, 3]
    assert figures["ratio_to_half"] == figures["raw_half_bytes"] / figures["payload_bytes"]
    assert read_compressed(tmp_path / "f.rifz").certificate.measured_max == figures["certificate"]["measured_max"]
    rc, out, err = _run(capsys, "relight", str(tmp_path / "f.rifz"), "--light", "0.1,0.2:2",
                        "--light", "0.1,-0.1,-0.3", "-o", str(tmp_path / "r.exr"), "--json")
    assert rc == 0, err
    assert json.loads(out)["backend"] == "numpy"
    assert np.abs(read_image(tmp_path / "r.exr")[0]).max() > 0
    rc, _, err = _run(capsys, "relight", str(tmp_path / "f.rifz"), "--light", "0,0", "--backend", "gl",
                      "-o", str(tmp_path / "g.exr"))
    assert rc == 2 and err.count("\n") == 1 and "numpy" in err


def test_bad_input_is_one_line_and_keeps_the_output(tmp_path, capsys):
    write_field(tmp_path / "f.exr", smooth_field(fresh_rng("cli-compress-bad")))
    out = tmp_path / "keep.rifz"
    out.write_bytes(b"precious")
    for argv in (["compress", str(tmp_path / "f.exr"), "-o", str(out), "--codec", "dct", "--max-added-error", "-1"],
                 ["compress", str(tmp_path / "missing.exr"), "-o", str(out), "--codec", "dct"],
                 ["compress", str(tmp_path / "f.exr"), "-o", str(out), "--codec", "lowrank", "--block", "8"],
                 ["compress", str(tmp_path / "f.exr"), "-o", str(out), "--codec", "zip"],
                 ["relight", str(out), "--light", "0,0", "-o", str(tmp_path / "x.exr")]):
        rc, _, err = _run(capsys, *argv)
        assert rc == 2, (argv, err)
        last = err.strip().splitlines()[-1]  # usage errors print the usage first
        assert last.startswith("rif") and "error:" in last and "Traceback" not in err, err
    assert out.read_bytes() == b"precious"


def test_synth_writes_a_compressed_field(tmp_path, capsys):
    out = tmp_path / "s.rifz"
    rc, text, err = _run(capsys, "synth", "lambert-sphere", "--resolution", "16x12", "-o", str(out),
                         "--codec", "lowrank", "--max-added-error", "1.5", "--json")
    assert rc == 0, err
    figures = json.loads(text)["compression"]
    cf = read_compressed(out)
    assert figures["codec"] == "lowrank" and cf.certificate.measured_max <= 1.5
    assert cf.shape == (12, 16, 1)
