"""The field file: round trips, and every bad input gives one line and harms nothing."""

import hashlib

import numpy as np
import OpenEXR
import pytest

import rif
from app.cli import main
from rif.io.fieldfile import FieldFileError, read_field, write_field

from tests.helpers import fresh_rng, random_field, rewrite_exr

HALF_REL = 2.0**-11  # half has 11 significant bits: round-to-nearest relative error <= 2^-11


def test_float_round_trip_is_bit_exact(tmp_path):
    rng = fresh_rng("roundtrip-float")
    field = random_field(rng, depth=True, mask=True)
    write_field(tmp_path / "f.exr", field)
    back = read_field(tmp_path / "f.exr")
    assert np.array_equal(back.samples, field.samples)
    assert np.array_equal(back.depth, field.depth) and np.array_equal(back.mask, field.mask)
    assert back.grid == field.grid and back.i_max == field.i_max
    for name in ("K", "R", "C"):
        assert np.array_equal(getattr(back.camera, name), getattr(field.camera, name))


@pytest.mark.parametrize("scale", [1.0, 1e6])
def test_half_round_trip_within_rounding(tmp_path, scale):
    rng = fresh_rng("roundtrip-half")
    field = random_field(rng, c=1, scale=scale)
    field.samples[0, 0, 0, 0, 0] = 0.0
    write_field(tmp_path / "h.exr", field, precision="half")
    back = read_field(tmp_path / "h.exr")
    assert np.all(np.isfinite(back.samples))  # 1e6 is beyond half's 65504: scaled, never inf
    rel = np.abs(back.samples - field.samples) / np.maximum(field.samples, 1e-30)
    big = field.samples > scale * 1e-3  # away from half's subnormals
    assert rel[big].max() <= HALF_REL, rel[big].max()
    assert back.meta["precision"] == "half"


def _nan(ch):
    name = sorted(k for k in ch if k.startswith("L"))[3]
    ch[name][1, 2] = np.nan
    return ch


def _drop_sample(ch):
    ch.pop(sorted(k for k in ch if k.startswith("L"))[-1])
    return ch


def _negative_depth(ch):
    ch["Z"] = np.full_like(ch[sorted(ch)[0]], 1.0)
    ch["Z"][2, 3] = -0.5
    return ch


def _nan_depth(ch):
    ch["Z"] = np.full_like(ch[sorted(ch)[0]], 1.0)
    ch["Z"][0, 0] = np.nan
    return ch


BAD = {
    "missing attribute": ({"drop": ["rif.gridSpacing"]}, "missing header attribute 'rif.gridSpacing'"),
    "bad attribute": ({"header": {"rif.gridSpacing": "wide"}}, "'rif.gridSpacing' must be 2 finite floats"),
    "negative spacing": ({"header": {"rif.gridSpacing": np.array([-0.1, 0.2])}}, "'rif.gridSpacing' must be in"),
    "empty grid": ({"header": {"rif.gridSize": np.array([0, 4], np.int32)}}, "'rif.gridSize' must be in"),
    "size mismatch": ({"header": {"rif.gridSize": np.array([6, 4], np.int32)}}, "declares a 6x4 grid"),
    "missing sample": ({"channels": _drop_sample}, "but the file has"),
    "nan sample": ({"channels": _nan}, "NaN/Inf"),
    "not a field": ({"drop": ["rif.format"]}, "not a rif field file"),
    "future version": ({"header": {"rif.version": 2}}, "field file version 2 is not supported"),
    "version as text": ({"header": {"rif.version": "1"}}, "'rif.version' must be an integer"),
    "missing version": ({"drop": ["rif.version"]}, "missing header attribute 'rif.version'"),
    "other qr plane": ({"header": {"rif.qrPlane": "x=0"}}, "unsupported qr plane 'x=0'"),
    "missing qr plane": ({"drop": ["rif.qrPlane"]}, "missing header attribute 'rif.qrPlane'"),
    "double precision": ({"header": {"rif.precision": "double"}}, "precision must be one of"),
    "missing precision": ({"drop": ["rif.precision"]}, "missing header attribute 'rif.precision'"),
    "two channels": ({"header": {"rif.channels": "R,G"}}, "channels must be 'Y' or 'R,G,B', not 'R,G'"),
    "grey header, rgb pixels": ({"header": {"rif.channels": "Y"}}, "but the file has"),
    "negative depth": ({"channels": _negative_depth}, "depth channel Z must be > 0"),
    "nan depth": ({"channels": _nan_depth}, "depth channel Z must be > 0"),
    "unknown light kind": ({"header": {"rif.lightKind": "spot"}}, "'rif.lightKind' must be one of"),
    "missing light kind": ({"drop": ["rif.lightKind"]}, "missing header attribute 'rif.lightKind'"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_field_files_give_one_line_and_exit_2(tmp_path, capsys, case):
    rng = fresh_rng(f"bad-{case}")
    good = tmp_path / "good.exr"
    write_field(good, random_field(rng))
    bad = tmp_path / "bad.exr"
    kwargs, message, *error = BAD[case]
    rewrite_exr(good, bad, **kwargs)
    with pytest.raises(error[0] if error else FieldFileError, match=message.replace("(", r"\(")):
        read_field(bad)
    out = tmp_path / "existing.png"
    out.write_bytes(b"keep me")
    assert main(["relight", str(bad), "--light", "0,0", "-o", str(out), "--backend", "numpy"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err and message.split("(")[0] in err
    assert out.read_bytes() == b"keep me"


def test_truncated_and_garbage_files(tmp_path, capsys):
    rng = fresh_rng("truncated")
    good = tmp_path / "good.exr"
    write_field(good, random_field(rng, w=64, h=48))
    data = good.read_bytes()
    (tmp_path / "cut.exr").write_bytes(data[: len(data) * 2 // 3])
    (tmp_path / "junk.exr").write_bytes(b"not an exr at all")
    # info checks the header and the chunk table against the file size: all three give 2
    for name, info_code in (("cut.exr", 2), ("junk.exr", 2), ("absent.exr", 2)):
        with pytest.raises(FieldFileError):
            read_field(tmp_path / name)
        assert main(["info", str(tmp_path / name)]) == info_code, name
        capsys.readouterr()
        assert main(["relight", str(tmp_path / name), "--light", "0,0", "-o",
                     str(tmp_path / "o.exr"), "--backend", "numpy"]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "o.exr").exists()


def test_failed_write_keeps_existing_file(tmp_path):
    rng = fresh_rng("atomic")
    path = tmp_path / "f.exr"
    write_field(path, random_field(rng))
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    broken = random_field(rng)
    broken.samples[0, 0, 0, 0, 0] = np.inf
    with pytest.raises(FieldFileError, match="NaN or Inf"):
        write_field(path, broken)
    with pytest.raises(FieldFileError, match="precision"):
        write_field(path, random_field(rng), precision="double")
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.exr"]  # no temporary left behind


def test_interrupted_write_leaves_no_partial_file(tmp_path, monkeypatch):
    rng = fresh_rng("interrupt")
    path = tmp_path / "f.exr"
    class BoomError(Exception):
        pass

    def explode(self, filename):
        with open(filename, "wb") as f:
            f.write(b"partial")
        raise BoomError

    monkeypatch.setattr(OpenEXR.File, "write", explode)
    with pytest.raises(BoomError):
        write_field(path, random_field(rng))
    assert list(tmp_path.iterdir()) == []


def test_info_json(tmp_path, capsys):
    import json

    rng = fresh_rng("info")
    field = random_field(rng, depth=True, mask=True)
    write_field(tmp_path / "f.exr", field, precision="half")
    capsys.readouterr()
    assert main(["info", str(tmp_path / "f.exr"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["grid"]["nq"] == field.grid.nq and info["precision"] == "half"
    assert info["has_depth"] and info["has_mask"] and info["i_max"] == field.i_max
    assert info["width"] == field.camera.width and info["samples"] == field.grid.count


def test_field_model_validation():
    with pytest.raises(rif.FieldError, match=r"dq must be > 0, not -0\.1"):
        rif.LightGrid(0, -0.1, 3, 0, 0.1, 3)
    with pytest.raises(rif.FieldError, match="nr must be an integer >= 2"):
        rif.LightGrid(0, 0.1, 3, 0, 0.1, 1)


def test_light_kind_round_trips_and_unknown_kinds_are_refused(tmp_path):
    rng = fresh_rng("light-kind")
    field = random_field(rng)
    directional = rif.Field(field.samples, field.grid, field.camera, field.i_max, light_kind="directional")
    write_field(tmp_path / "d.exr", directional)
    assert read_field(tmp_path / "d.exr").light_kind == "directional"
    assert read_field(_written(field, tmp_path / "p.exr")).light_kind == "point"
    with pytest.raises(rif.FieldError, match="light_kind"):
        rif.Field(field.samples, field.grid, field.camera, field.i_max, light_kind="spot")


def _written(field, path):
    write_field(path, field)
    return path
