"""Fuzzing the field reader through the CLI: truncations, byte flips, tampered headers.

Every case runs `rif info`, `rif info --verify` or `rif relight` in a forked child
(tests/fuzz.py) and must exit 0 with the right result or 2 with one line, within the
memory margin and the timeout, leaving a pre-existing output alone.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from rif.io.exr import scan
from rif.io.fieldfile import write_field
from tests.fuzz import Fuzzer, cases
from tests.helpers import fresh_rng, random_field, rewrite_exr

W = H = 40  # three 16-line ZIP chunks


def _commands(path, out):
    return {
        "info": ["info", str(path), "--json"],
        "verify": ["info", str(path), "--verify", "--json"],
        "relight": ["relight", str(path), "--light", "0.1,-0.2", "-o", str(out), "--backend", "numpy"],
    }


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A float field with depth and mask, its bytes, its layout and its reference relight."""
    folder = tmp_path_factory.mktemp("fuzz-field")
    rng = fresh_rng("fuzz-field base")
    path = folder / "good.exr"
    write_field(path, random_field(rng, nq=5, nr=4, w=W, h=H, depth=True, mask=True))
    ref = folder / "ref.png"
    fuzzer = Fuzzer("field")
    for argv in _commands(path, ref).values():
        fuzzer.calibrate(argv)
    return {"folder": folder, "path": path, "data": path.read_bytes(), "layout": scan(path),
            "reference": np.asarray(Image.open(ref)), "peak": fuzzer.reference_peak, "rng": rng}


def _fuzzer(base, label):
    return Fuzzer(label, reference_peak=base["peak"])


def _run_all(fz, base, name, path, must_fail, same_as_reference=False, which=None):
    out = base["folder"] / "out.png"

    def check_relight(res):
        got = np.asarray(Image.open(out))
        if same_as_reference and not np.array_equal(got, base["reference"]):
            return "the relit image differs from the intact file's"
        return None if got.shape[:2] == (H, W) else f"image shape {got.shape}"

    def check_info(res):
        figures = json.loads(res.stdout)
        return None if (figures["width"], figures["height"]) == (W, H) else "wrong size reported"

    for command, argv in _commands(path, out).items():
        if which is not None and command not in which:
            continue
        fail = must_fail(command) if callable(must_fail) else must_fail
        fz.run(f"{name} / {command}", argv, outputs=(out,) if command == "relight" else (),
               check=check_relight if command == "relight" else check_info, must_fail=fail)


def test_truncation_at_every_chunk_boundary_and_at_random(base):
    fz = _fuzzer(base, "truncation")
    data, layout, rng = base["data"], base["layout"], base["rng"]
    table_start = layout.table_end - 8 * len(layout.offsets)
    cuts = {0, 3, 8, table_start - 1, table_start, table_start + 4, layout.table_end - 1, layout.table_end,
            len(data) - 1}
    for off in layout.offsets:
        cuts |= {off - 1, off, off + 4, off + 8, off + 9}
    cuts |= {int(x) for x in rng.integers(0, len(data), cases(12))}
    for k, cut in enumerate(sorted(cuts)):
        path = base["folder"] / "cut.exr"
        path.write_bytes(data[:cut])
        which = None if k % 4 == 0 else [("info", "verify", "relight")[k % 3]]
        _run_all(fz, base, f"truncated at {cut} of {len(data)}", path, must_fail=True, which=which)
    fz.assert_clean()


def test_seeded_byte_flips(base):
    fz = _fuzzer(base, "byte flips")
    data, layout, rng = base["data"], base["layout"], base["rng"]
    table_start = layout.table_end - 8 * len(layout.offsets)
    for k in range(cases(45)):
        flipped = bytearray(data)
        where = rng.integers(0, len(data), int(rng.integers(1, 5)))
        if k % 3 == 0:  # a third of the flips land in the chunk table and pixel data
            where = rng.integers(table_start, len(data), len(where))
        for i in where:
            flipped[i] ^= int(rng.integers(1, 256))
        path = base["folder"] / "flip.exr"
        path.write_bytes(bytes(flipped))
        in_data = bool(np.all(where >= table_start))
        # a flip past the header either is caught (zlib checksums) or changes nothing
        _run_all(fz, base, f"flips at {sorted(where.tolist())}", path, must_fail=False,
                 same_as_reference=in_data, which=[("info", "verify", "relight")[k % 3]])
    fz.assert_clean()


_WRONG_TYPES = ("text", 7, 0.5, np.array([1.0, 2.0]), np.eye(3))
_OUT_OF_RANGE = {
    "rif.format": [5, "rif-other"],
    "rif.version": [2, -1],
    "rif.gridOrigin": [np.array([1e300, 0.0]), np.array([np.nan, 0.0])],
    "rif.gridSpacing": [np.array([0.0, 0.1]), np.array([-0.1, 0.1]), np.array([1e-320, 0.1]),
                        np.array([np.inf, 1.0])],
    "rif.gridSize": [np.array([10000, 10000], np.int32), np.array([2**31 - 1, 2**31 - 1], np.int32),
                     np.array([0, 4], np.int32), np.array([1, 4], np.int32), np.array([5.0, 4.0], np.float32),
                     np.array([6, 4], np.int32), np.array([4, 5], np.int32)],
    "rif.qrPlane": ["z=1; q=x; r=y"],
    "rif.K": [np.diag([-1.0, 1.0, 1.0]), np.full((3, 3), np.nan), np.zeros((3, 3))],
    "rif.R": [2 * np.eye(3), np.full((3, 3), np.nan)],
    "rif.C": [np.array([np.nan, 0.0, 0.0])],
    "rif.imax": [np.array([0.0, 0.0]), np.array([-1.0, 0.0]), np.array([np.nan, 0.0]),
                 np.array([1e300, 0.0])],
    "rif.channels": ["R,G", "X", ""],
    "rif.precision": ["double", "half"],
    "rif.halfScaleLog2": [10000, 200, -10000, -1, 5],
    "rif.lightKind": ["spot", ""],
    "rif.meta": ["[1,2]", "3", "null", "[" * 100000, '{"a": NaN}', '{"z_range": "ab"}',
                 '{"z_range": [2, 1]}', "not json", '{"source": 5}'],
}
_MAY_BE_REMOVED: set = set()  # every attribute is required


def _same_kind(a, b) -> bool:
    if isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        return a.shape == b.shape and a.dtype.kind == b.dtype.kind
    return type(a) is type(b)


def _tampers(original: dict):
    """(name, header updates, dropped keys, must-fail) for every attribute: removed, wrong
    type (each type the attribute does not have), out of range."""
    for key, bad in _OUT_OF_RANGE.items():
        yield f"{key} removed", {}, [key], key not in _MAY_BE_REMOVED
        for k, value in enumerate(_WRONG_TYPES):
            if not _same_kind(value, original[key]):
                yield f"{key} wrong type {k}", {key: value}, [], True
        for value in bad:
            yield f"{key} = {str(value)[:30]}", {key: value}, [], True
    yield "rif.units removed", {}, ["rif.units"], True
    yield "rif.units wrong type", {"rif.units": 3}, [], True


def test_header_tampering_of_every_attribute(base):
    import OpenEXR

    fz = _fuzzer(base, "header")
    src, rng = base["path"], base["rng"]
    with OpenEXR.File(str(src), header_only=True) as exr:
        original = dict(exr.header())
    tampers = list(_tampers(original))
    pairs = [tuple(rng.choice(len(tampers), 2, replace=False)) for _ in range(cases(20))]
    combined = [(f"{tampers[a][0]} + {tampers[b][0]}", {**tampers[a][1], **tampers[b][1]},
                 tampers[a][2] + tampers[b][2], tampers[a][3] or tampers[b][3]) for a, b in pairs]
    for k, (name, header, drop, fail) in enumerate(tampers + combined):
        path = base["folder"] / "tampered.exr"
        try:
            rewrite_exr(src, path, header=header, drop=drop)
        except Exception:  # the binding cannot even write this value: nothing to read
            continue
        which = None if k % 10 == 0 else [("info", "verify", "relight")[k % 3]]
        _run_all(fz, base, name, path, must_fail=fail, which=which)
    fz.assert_clean()


def _set(name, value, where=(1, 2)):
    def edit(ch):
        ch[name] = ch[name].copy()
        ch[name][where] = value
        return ch
    return edit


def _retype(ch):
    name = sorted(k for k in ch if k.startswith("L"))[0]
    ch[name] = ch[name].astype(np.float16)
    return ch


_PIXELS = {
    "mask value 2": _set("mask", 2),
    "mask value 255": _set("mask", 255),
    "nan sample": _set("L0001_0002.G", np.nan),
    "inf sample": _set("L0000_0000.R", np.inf),
    "negative depth": _set("Z", -1.0),
    "nan depth": _set("Z", np.nan),
    "depth zero": _set("Z", 0.0),
    "sample stored as half": _retype,
    "extra channel": lambda ch: {**ch, "extra": ch["Z"]},
    "missing channel": lambda ch: {k: v for k, v in ch.items() if k != "L0003_0004.B"},
}


def test_pixel_tampering_and_bad_channel_names(base):
    fz = _fuzzer(base, "pixels")
    for name, edit in _PIXELS.items():
        path = base["folder"] / "pixels.exr"
        rewrite_exr(base["path"], path, channels=edit)
        header_level = name in ("sample stored as half", "extra channel", "missing channel")
        _run_all(fz, base, name, path, must_fail=lambda c, h=header_level: h or c != "info")
    data = base["data"]
    at = data.index(b"L0000_0000.R\0")
    for label, byte in (("invalid UTF-8", b"\xff"), ("NUL", b"\0"), ("non-ASCII", b"\xc3")):
        path = base["folder"] / "names.exr"
        path.write_bytes(data[:at] + byte + data[at + 1:])
        _run_all(fz, base, f"channel name with {label}", path, must_fail=True)
    fz.assert_clean()


def test_a_field_with_inf_depth_and_no_mask_is_read(tmp_path):
    """Z = inf off the object is how a field says 'nothing seen'; no mask is needed."""
    from rif.io.fieldfile import read_field

    rng = fresh_rng("inf depth, no mask")
    field = random_field(rng, depth=True)
    field.depth[0, :3] = np.inf
    write_field(tmp_path / "f.exr", field)
    back = read_field(tmp_path / "f.exr")
    assert back.mask is None and np.array_equal(back.depth, field.depth)
