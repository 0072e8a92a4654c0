"""The CLI's light grammar: ``--light Q,R[,Z][:I]`` and ``--directional X,Y,Z[:E]``
(app/commands/_common.py over rif.core.lights), parsed to the lights they name."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.cli import build_parser, join_values
from app.commands._common import lights_from
from rif.core.lights import DirectionalLight, LightError, PointLight, parse_directional, parse_light
from rif.errors import InputError


def _parse(argv: list[str], command: str = "relight") -> list:
    """The lights of a command line, parsed as ``rif`` parses it (negative values joined)."""
    head = {"relight": ["relight", "f.exr", "-o", "o.png"], "view": ["view", "f.exr"]}[command]
    parser = build_parser([*head, *argv])
    return lights_from(parser.parse_args(join_values(parser, [*head, *argv])))


@pytest.mark.parametrize("spec, position, intensity", [
    ("0.1,-0.2", (0.1, -0.2, 0.0), [1.0]),
    ("-1.5,-2", (-1.5, -2.0, 0.0), [1.0]),
    ("0.1,-0.2,-0.5", (0.1, -0.2, -0.5), [1.0]),       # behind the qr plane (camera side)
    ("0,0,0.25:2", (0.0, 0.0, 0.25), [2.0]),           # in front of the plane, off it
    ("-0.3,0.4,-1e-3:1,0.5,0.25", (-0.3, 0.4, -1e-3), [1.0, 0.5, 0.25]),
])
def test_point_light_grammar(spec, position, intensity):
    (light,) = _parse(["--light", spec])
    assert isinstance(light, PointLight)
    assert light.position == position and light.intensity.tolist() == intensity
    assert light.on_plane == (position[2] == 0.0)


def test_directional_grammar_normalises_and_keeps_the_sign():
    (sun,) = _parse(["--directional", "0,0.3,-0.4:0.8"])
    assert isinstance(sun, DirectionalLight)
    assert sun.direction == pytest.approx((0.0, 0.6, -0.8), rel=1e-15)
    assert sun.intensity.tolist() == [0.8]
    (rgb,) = _parse(["--directional", "-3,0,-4:1,2,3"])
    assert rgb.direction == pytest.approx((-0.6, 0.0, -0.8), rel=1e-15)
    assert rgb.intensity.tolist() == [1.0, 2.0, 3.0]


def test_several_lights_keep_their_order_points_first():
    lights = _parse(["--light", "0,0", "--directional", "0,0,-1", "--light", "1,-1,-2:0.5"])
    assert [type(x).__name__ for x in lights] == ["PointLight", "PointLight", "DirectionalLight"]
    assert lights[1].position == (1.0, -1.0, -2.0) and lights[1].intensity.tolist() == [0.5]


def test_no_light_is_refused_only_when_required():
    with pytest.raises(InputError, match="give at least one --light"):
        _parse([])
    assert _parse([], "view") == []


@pytest.mark.parametrize("spec, message", [
    ("0.1", "needs 2 or 3"),
    ("1,2,3,4", "needs 2 or 3"),
    ("a,b", "must be a plain decimal"),
    ("0,0:", "ends in ':'"),                         # a colon and no intensity
    ("0,0:1,2", "intensity needs 1 or 3"),
    ("0,0:-1", r"each value must be in \[0, "),
    ("0,0:nan", r"each value must be in \[0, "),
    ("inf,0", r"each value must be in \[-1e\+12"),
    ("0,0,nan", r"each value must be in \[-1e\+12"),
    (" 1 , 2 : 3 ", "must be a plain decimal"),      # plain ASCII decimals only: no spaces
])
def test_bad_point_lights(spec, message):
    with pytest.raises(LightError, match=message):
        parse_light(spec)
    with pytest.raises(InputError, match=message):
        _parse(["--light", spec])


@pytest.mark.parametrize("spec, message", [
    ("0,0", "needs 3 coordinates"),
    ("0,0,-1,0", "needs 2 or 3"),
    ("0,0,0", "finite non-zero 3-vector"),
    ("0,0,1", r"towards the qr plane side \(z < 0\)"),
    ("1,0,0", r"towards the qr plane side \(z < 0\)"),
    ("0,0,-1:x", "must be a plain decimal"),
    ("0,0,-inf", r"each value must be in \[-1e\+12"),
])
def test_bad_directional_lights(spec, message):
    with pytest.raises(LightError, match=message):
        parse_directional(spec)


def test_the_error_example_is_parseable():
    """The grammar's own examples in the error message parse."""
    with pytest.raises(LightError) as err:
        parse_light("x")
    examples = [s.strip("'") for s in str(err.value).split("like ")[1].split(" or ")]
    parsed = [parse_light(e) for e in examples]
    assert [p.position for p in parsed] == [(0.1, -0.2, 0.0), (0.1, -0.2, -0.5), (0.0, 0.0, 0.0)]
    assert parsed[2].intensity.tolist() == [1.0, 0.5, 0.5]
    assert math.isclose(float(np.sum(parsed[1].intensity)), 2.0)


@pytest.mark.parametrize("make", [
    lambda: DirectionalLight((0.0, -1.0)),            # not a 3-vector
    lambda: DirectionalLight((0.0, 0.0, -1.0, 0.0)),
    lambda: DirectionalLight((1.0, 0.0, 0.1)),        # z > 0 after normalising (< 1)
    lambda: PointLight((0.0, 1.0)),
    lambda: PointLight((0.0, 1.0, 2.0), [1.0, 2.0]),  # two channels
])
def test_light_models_refuse_malformed_vectors(make):
    with pytest.raises(LightError):
        make()


def test_integer_vectors_are_taken_as_floats():
    sun = DirectionalLight((0, 3, -4), 2)
    assert sun.direction == (0.0, 0.6, -0.8) and sun.intensity.dtype == np.float64
    lamp = PointLight((1, 2, 0))
    assert lamp.position == (1.0, 2.0, 0.0) and lamp.on_plane
    arr = PointLight(np.array([1, 2, -3]))  # an array is stored as a tuple of floats
    assert isinstance(arr.position, tuple) and [type(x) for x in arr.position] == [float] * 3
