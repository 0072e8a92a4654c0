"""Fuzzing the CLI grammar: lights, directional lights, number options, resolutions.

Hypothesis builds specs from plain decimals and from what looks like a number but is
not (Unicode digits, ``1_0``, a trailing ``:``, ``inf``, overflowing exponents). A test
decides independently, with its own reading of the grammar, whether a spec is valid;
valid specs must exit 0 with the image NumPy relighting computes for that light,
invalid ones exit 2 with one line (tests/fuzz.py judges the rest).
"""

from __future__ import annotations

import math
import os
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st
from PIL import Image

from rif.core.lights import DirectionalLight, PointLight
from rif.core.relight import NumpyRelighter
from rif.io.fieldfile import write_field
from rif.io.images import to_display
from tests.fuzz import Fuzzer, cases
from tests.helpers import fresh_rng, random_field

SEED = int(os.environ.get("RIF_TEST_SEED") or np.random.SeedSequence().entropy % 2**32)
# the test's own reading of the grammar: ASCII decimals only
DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
COORD_MAX, INTENSITY_MAX = 1e12, 1e30
# the relit PNG is 8-bit: float32 (CLI) and float32 (here) arithmetic may round a pixel
# that sits on a greylevel boundary to the neighbouring level
PNG_TOLERANCE = 1

NOT_NUMBERS = ["", " ", "1_0", "\uff10", "\u0663", "1e", "e5", "--1", "+-1", "0x10", "1.2.3", "inf",
               "-inf", "nan", "NaN", "infinity", "1e400", "-1e400", "1e13", "-2e12", "1e-400", "1 ", " 1",
               "\uff11", "\u00bd", "1e+", ".", "-", "+", "1,", "\U0001d7d9"]  # fullwidth, Arabic-Indic...


def _numbers(lo: float, hi: float) -> st.SearchStrategy[str]:
    plain = st.floats(lo, hi, allow_nan=False).map(lambda x: f"{x:.6g}")
    ints = st.integers(int(lo), int(hi)).map(str)
    forms = st.sampled_from(["0", "-0", "+1", ".5", "1.", "1e-3", "-2.5E+1", "1e6", "-1e6"])
    return st.one_of(plain, plain, plain, ints, forms, st.sampled_from(NOT_NUMBERS))  # 1 in 6 bad


def _spec(coords: st.SearchStrategy, n: st.SearchStrategy[int]) -> st.SearchStrategy[str]:
    where = n.flatmap(lambda k: st.lists(coords, min_size=k, max_size=k)).map(",".join)
    power = st.one_of(st.just(None), st.just(""), st.integers(1, 4).flatmap(
        lambda k: st.lists(_numbers(0, 1e3), min_size=k, max_size=k)).map(",".join))
    return st.tuples(where, power).map(lambda t: t[0] if t[1] is None else f"{t[0]}:{t[1]}")


def _value(text: str, lo: float, hi: float) -> float | None:
    """The number ``text`` means if it is a plain decimal in [lo, hi], else None."""
    if not DECIMAL.fullmatch(text):
        return None
    x = float(text)
    return x if math.isfinite(x) and lo <= x <= hi else None


def reference_light(spec: str, directional: bool):
    """The light ``spec`` denotes by the grammar, or None if it must be refused."""
    where, colon, power = spec.partition(":")
    coords = [_value(t, -COORD_MAX, COORD_MAX) for t in where.split(",")]
    if None in coords or len(coords) not in ((3,) if directional else (2, 3)):
        return None
    intensity = 1.0
    if colon:
        values = [_value(t, 0.0, INTENSITY_MAX) for t in power.split(",")] if power else [None]
        if None in values or len(values) not in (1, 3):
            return None
        intensity = values
    if directional:
        w = np.array(coords)
        n = np.linalg.norm(w)
        if not n > 0 or not w[2] / n < 0:
            return None
        return DirectionalLight(tuple(coords), intensity)
    return PointLight((*coords, 0.0)[:3], intensity)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz-cli")
    rng = fresh_rng("fuzz-cli field")
    field = random_field(rng, nq=4, nr=3, w=16, h=12, depth=True, mask=True)
    path = folder / "f.exr"
    write_field(path, field)
    fuzzer = Fuzzer("cli")
    fuzzer.calibrate(["relight", str(path), "--light", "0,0,-0.5", "-o", str(folder / "o.png"),
                      "--backend", "numpy"])
    return {"folder": folder, "path": path, "field": field, "peak": fuzzer.reference_peak}


def _settings(n: int):
    return settings(max_examples=cases(n), deadline=None, database=None, phases=[Phase.generate],
                    suppress_health_check=list(HealthCheck))


def _light_case(fz: Fuzzer, world: dict, option: str, spec: str) -> None:
    out = world["folder"] / "relit.png"
    light = reference_light(spec, option == "--directional")

    def check(res) -> str | None:
        if light is None:
            return f"{spec!r} is not in the grammar but was accepted"
        expect = NumpyRelighter(world["field"]).relight([light], policy="clamp",
                                                        depth=world["field"].depth).image
        want = to_display(expect, world["field"].i_max).astype(int)[..., 0]
        got = np.asarray(Image.open(out)).astype(int)
        got = got[..., 0] if got.ndim == 3 else got
        err = int(np.abs(got - want).max())
        return None if err <= PNG_TOLERANCE else f"{spec!r}: PNG differs by {err} greylevels"

    fz.run(f"{option} {spec!r}", ["relight", str(world["path"]), option, spec, "-o", str(out),
                                  "--backend", "numpy", "--display", "linear"], outputs=(out,), check=check,
           must_fail=light is None)


def test_light_grammar(world):
    print(f"[fuzz lights] hypothesis seed = {SEED} (replay with RIF_TEST_SEED={SEED})")
    fz = Fuzzer("lights", reference_peak=world["peak"])

    @seed(SEED)
    @_settings(70)
    @given(_spec(_numbers(-2.0, 2.0), st.integers(1, 4)))
    def point(spec):
        _light_case(fz, world, "--light", spec)

    @seed(SEED + 1)
    @_settings(40)
    @given(_spec(_numbers(-1.0, 1.0), st.integers(2, 4)))
    def directional(spec):
        _light_case(fz, world, "--directional", spec)

    point()
    directional()
    for spec in ("0,0:", "\uff10,\uff10", "1_0,0", "-inf,0", "0,0:1e308", "0,0,1e308", "1e308,1e308,-1e308"):
        _light_case(fz, world, "--light", spec)
    _light_case(fz, world, "--directional", "1e308,1e308,-1e308")
    fz.assert_clean()


def test_number_options_and_resolutions(world):
    """--tolerance/--imax of `rif compare`, and --resolution of `rif truth`."""
    print(f"[fuzz numbers] hypothesis seed = {SEED} (replay with RIF_TEST_SEED={SEED})")
    fz = Fuzzer("numbers", reference_peak=world["peak"])
    image = world["folder"] / "img.exr"
    fz.calibrate(["relight", str(world["path"]), "--light", "0,0", "-o", str(image), "--backend", "numpy"])

    @seed(SEED + 2)
    @_settings(40)
    @given(st.sampled_from(["--tolerance", "--imax"]), _numbers(-10.0, 2000.0))
    def compare(option, text):
        lo, hi = (0.0, 1000.0) if option == "--tolerance" else (0.0, 1e12)
        x = _value(text, lo, hi)
        ok = x is not None and x > 0
        fz.run(f"compare {option} {text!r}", ["compare", str(image), str(image), option, text, "--json"],
               check=lambda res: None if '"max": 0.0' in res.stdout else "an image differs from itself",
               must_fail=not ok)

    # valid sizes stay small (a valid 4000x4000 render rightly takes a minute and GiBs);
    # the budget itself is fuzzed by the 100000x100000 case below
    sizes = st.one_of(st.integers(1, 40).map(str), st.sampled_from([*NOT_NUMBERS, "400", "0", "-5", "007"]))

    @seed(SEED + 3)
    @_settings(25)
    @given(sizes, sizes, st.sampled_from(["x", "X", "*", " x "]))
    def resolution(w, h, sep):
        text = f"{w}{sep}{h}"
        ok = sep in "xX" and all(re.fullmatch(r"[0-9]+", v, re.ASCII) and int(v) >= 1 for v in (w, h))
        out = world["folder"] / "truth.png"

        def check(res) -> str | None:
            got = np.asarray(Image.open(out))
            return None if got.shape[:2] == (int(h), int(w)) else f"image is {got.shape}"

        fz.run(f"--resolution {text!r}", ["truth", "lambert-sphere", "--light", "0,0", "--resolution", text,
                                          "-o", str(out)], outputs=(out,), check=check,
               must_fail=not ok)

    compare()
    resolution()
    fz.run("--resolution 100000x100000", ["truth", "lambert-sphere", "--light", "0,0", "--resolution",
                                          "100000x100000", "-o", str(world["folder"] / "t.png")],
           must_fail=True)
    fz.assert_clean()
