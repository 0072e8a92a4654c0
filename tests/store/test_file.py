"""The compressed field file: round trip, and bad files give one clear InputError."""

import numpy as np
import pytest

from rif.errors import InputError
from rif.io.packfile import read_pack, write_pack
from rif.store.compressed import CompressedField
from rif.store.file import read_compressed, write_compressed

from tests.helpers import fresh_rng
from tests.store.helpers import smooth_field


def test_pack_round_trip(tmp_path):
    rng = fresh_rng("pack")
    blobs = {"a": rng.bytes(100), "empty": b"", "b": rng.bytes(7)}
    write_pack(tmp_path / "p.rifz", {"x": [1, 2.5], "s": "t"}, blobs)
    header, back = read_pack(tmp_path / "p.rifz")
    assert header == {"x": [1, 2.5], "s": "t"} and back == blobs


@pytest.mark.parametrize("codec", ["dct", "lowrank"])
def test_compressed_file_round_trip(tmp_path, codec):
    rng = fresh_rng(f"rifz-{codec}")
    field = smooth_field(rng, depth=True)
    mask = rng.random(field.shape[:2]) > 0.3
    field = type(field)(field.samples, field.grid, field.camera, field.i_max, depth=field.depth,
                        mask=mask, meta={"scene": "test"}, light_kind="directional")
    cf = CompressedField.from_field(field, codec, 2.0)
    write_compressed(tmp_path / "f.rifz", cf)
    back = read_compressed(tmp_path / "f.rifz")
    assert back.coded.params == cf.coded.params and back.coded.streams == cf.coded.streams
    assert back.certificate == cf.certificate
    assert back.grid == field.grid and back.i_max == field.i_max and back.light_kind == "directional"
    assert np.array_equal(back.depth, field.depth) and np.array_equal(back.mask, mask)
    for name in ("K", "R", "C"):
        assert np.array_equal(getattr(back.camera, name), getattr(field.camera, name))
    assert back.meta == {"scene": "test"}
    assert np.array_equal(back.decoded().samples, cf.decoded().samples)


def test_bad_files(tmp_path):
    cf = CompressedField.from_field(smooth_field(fresh_rng("rifz-bad")), "dct", 1.0)
    good = tmp_path / "f.rifz"
    write_compressed(good, cf)
    data = good.read_bytes()
    cases = {"truncated": data[: len(data) - 10], "magic": b"NOTAPACK" + data[8:],
             "header": data[:20] + b"\xff" + data[21:], "empty": b""}
    for name, content in cases.items():
        path = tmp_path / f"{name}.rifz"
        path.write_bytes(content)
        with pytest.raises(InputError) as info:
            read_compressed(path)
        assert "\n" not in str(info.value), name
    with pytest.raises(InputError):
        read_compressed(tmp_path / "missing.rifz")
