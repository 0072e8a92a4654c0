"""The EXR structure scan and the library's silenced messages (rif.io.exr)."""

import os
import struct

import pytest

from rif.io.exr import ExrError, quiet, scan
from rif.io.fieldfile import write_field

from tests.helpers import fresh_rng, random_field


@pytest.fixture
def field_file(tmp_path):
    path = tmp_path / "f.exr"
    write_field(path, random_field(fresh_rng("exr scan"), w=20, h=40, depth=True, mask=True))
    return path


def test_scan_reads_what_the_writer_declared(field_file):
    layout = scan(field_file, verify=True)
    assert (layout.width, layout.height) == (20, 40) and layout.compression == 3  # ZIP: 16 lines a chunk
    assert len(layout.offsets) == 3 and layout.chunk_lines(2) == (32, 39)
    assert len(layout.channels) == 5 * 4 * 3 + 2 and layout.channels["mask"] == 0 and layout.channels["Z"] == 2
    assert layout.size == os.path.getsize(field_file)


def test_truncation_names_the_first_bad_chunk(field_file, tmp_path):
    data = field_file.read_bytes()
    offsets = scan(field_file).offsets
    cut = tmp_path / "cut.exr"
    cut.write_bytes(data[: offsets[1] + 20])
    with pytest.raises(ExrError, match=r"chunk 1 of 3 \(scanlines 16\.\.31\) at byte .* truncated"):
        scan(cut)


def test_corrupt_data_is_found_only_by_verify(field_file, tmp_path):
    data = bytearray(field_file.read_bytes())
    offsets = scan(field_file).offsets
    data[offsets[2] + 30] ^= 0x5A  # inside chunk 2's zlib stream
    bad = tmp_path / "bad.exr"
    bad.write_bytes(bytes(data))
    scan(bad)  # offsets and leaders are intact
    with pytest.raises(ExrError, match=r"chunk 2 of 3 .* does not decompress"):
        scan(bad, verify=True)


def test_a_leader_that_lies_is_caught(field_file, tmp_path):
    data = bytearray(field_file.read_bytes())
    offsets = scan(field_file).offsets
    struct.pack_into("<i", data, offsets[0], 7)  # chunk 0 claims to start at scanline 7
    bad = tmp_path / "bad.exr"
    bad.write_bytes(bytes(data))
    with pytest.raises(ExrError, match="starts at scanline 7, not 0"):
        scan(bad)


def test_not_an_exr(tmp_path):
    (tmp_path / "x.exr").write_bytes(b"hello")
    with pytest.raises(ExrError, match="no EXR magic"):
        scan(tmp_path / "x.exr")


def test_quiet_swallows_descriptor_level_output(capfd):
    with quiet():
        os.write(1, b"from C on stdout\n")
        os.write(2, b"from C on stderr\n")
    os.write(2, b"after\n")
    out, err = capfd.readouterr()
    assert out == "" and err == "after\n"
