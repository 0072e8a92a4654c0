"""Light files: RTI .lp (frame x right, y up, z towards the camera), .csv and .json."""

from __future__ import annotations

import numpy as np
import pytest

from rif.core.lights import DirectionalLight, PointLight
from rif.errors import InputError
from rif.io.lightfiles import LightFileError, read_lights
from tests.helpers import fresh_rng


def test_lp_vectors_become_world_directions(tmp_path):
    """``(x, y, z)`` of an .lp file is ``(x, -y, -z)`` in rif's frame, normalised."""
    rng = fresh_rng("lp")
    v = rng.normal(size=(5, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.2
    text = f"{len(v)}\n" + "".join(f"img_{i}.jpg {a:.9f} {b:.9f} {c:.9f}\n"
                                   for i, (a, b, c) in enumerate(v))
    (tmp_path / "a.lp").write_text(text)
    lights = read_lights(tmp_path / "a.lp")
    assert all(isinstance(x, DirectionalLight) for x in lights)
    expected = v * [1, -1, -1] / np.linalg.norm(v, axis=1, keepdims=True)
    assert np.allclose([x.direction for x in lights], expected, atol=1e-8)


def test_lp_decimal_commas_and_counts(tmp_path):
    (tmp_path / "a.lp").write_text("2\na.jpg 0,6 0 0,8\nb.jpg 0 0,6 0,8\n")
    lights = read_lights(tmp_path / "a.lp")
    assert np.allclose(lights[0].direction, (0.6, 0, -0.8))
    (tmp_path / "b.lp").write_text("3\na.jpg 0 0 1\n")
    with pytest.raises(InputError, match="says 3 lights but 1"):  # the capture reader's error
        read_lights(tmp_path / "b.lp")


def test_lp_light_below_the_horizon_names_its_line(tmp_path):
    (tmp_path / "a.lp").write_text("2\na.jpg 0 0 1\nb.jpg 0 0 -1\n")
    with pytest.raises(LightFileError, match=r"a\.lp: light 2 \(b\.jpg\)"):
        read_lights(tmp_path / "a.lp")


def test_csv_and_json_lists(tmp_path):
    (tmp_path / "a.csv").write_text("kind,x,y,z,I\n# comment\npoint,0.1,-0.2,0,2\n"
                                    "directional,0,0.6,-0.8,1,0.5,0.25\n")
    a = read_lights(tmp_path / "a.csv")
    assert isinstance(a[0], PointLight) and a[0].position == (0.1, -0.2, 0.0)
    assert a[0].intensity.tolist() == [2.0]
    assert isinstance(a[1], DirectionalLight) and a[1].intensity.tolist() == [1, 0.5, 0.25]
    (tmp_path / "a.json").write_text('[{"point": [0.1, -0.2, -0.3], "intensity": 3},'
                                     ' {"directional": [0, 0, -1]}]')
    b = read_lights(tmp_path / "a.json")
    assert b[0].position == (0.1, -0.2, -0.3) and b[1].direction == (0.0, 0.0, -1.0)


@pytest.mark.parametrize("name,text,match", [
    ("a.csv", "point,0.1,x,0\n", r"a\.csv:1: 'x' is not a number"),
    ("a.csv", "spot,0,0,0\n", "kind must be"),
    ("a.json", '[{"point": [0, 0]}]', "light 0: point must be a list of 3"),
    ("a.json", "{", "not JSON"),
    ("a.txt", "1\n", "light files end in"),
])
def test_bad_light_files_say_where(tmp_path, name, text, match):
    (tmp_path / name).write_text(text)
    with pytest.raises(LightFileError, match=match):
        read_lights(tmp_path / name)
