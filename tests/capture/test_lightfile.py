"""Light files: the .lp grammar, CSV/JSON, the .lp frame, image resolution; bad input."""

from __future__ import annotations

import numpy as np
import pytest

from rif.capture.lightfile import (
    LightFileError, lp_to_world, parse_csv, parse_json, parse_lp, read_light_file, resolve_images,
)
from rif.capture.placement import PlacementError, place_lights, regular_lattice
from rif.capture.radiometry import Response, relative_exposures
from tests.helpers import fresh_rng


def test_lp_frame_maps_y_up_z_towards_camera_to_world():
    rng = fresh_rng("lp-frame")
    v = rng.normal(size=(7, 3))
    w = lp_to_world(v)
    assert np.array_equal(w, np.column_stack([v[:, 0], -v[:, 1], -v[:, 2]]))
    assert np.array_equal(lp_to_world(w), v)


def test_lp_comma_decimals_crlf_and_names_with_spaces(tmp_path):
    text = "2\r\nIMG one.JPG 0,25 -0,5 0,8\r\n\r\nimg2.jpg 1e-1 0.2 0.97\r\n"
    lf = parse_lp(text, tmp_path / "a.lp")
    assert lf.names == ("IMG one.JPG", "img2.jpg")
    assert np.allclose(lf.vectors, [[0.25, 0.5, -0.8], [0.1, -0.2, -0.97]])


@pytest.mark.parametrize("text,message", [
    ("3\na.jpg 0 0 1\nb.jpg 0 0 1\n", "count line says 3 lights but 2 follow"),
    ("2\na.jpg 0 0 1\nA.JPG 0 0 1\n", "listed twice"),
    ("1\na.jpg 0 x 1\n", "'x' is not a number"),
    ("1\na.jpg 0 1\n", "expected 'name x y z'"),
    ("one\na.jpg 0 0 1\n", "first line must be the light count"),
    ("", "empty"),
    ("1\na.jpg 0 nan 1\n", "not a finite number"),
])
def test_lp_rejects_bad_files(tmp_path, text, message):
    with pytest.raises(LightFileError, match=message):
        parse_lp(text, tmp_path / "a.lp")


def test_csv_and_json_light_files(tmp_path):
    lf = parse_csv("name,x,y,z,exposure\na.png,1,2,3,0.5\nb.png,4,5,6,2\n", tmp_path / "l.csv")
    assert np.array_equal(lf.vectors, [[1, 2, 3], [4, 5, 6]]) and np.array_equal(lf.exposure, [0.5, 2])
    assert lf.intensity is None
    js = '{"frame": "lp", "lights": [{"name": "a.png", "xyz": [1, 2, 3], "intensity": 2}]}'
    lj = parse_json(js, tmp_path / "l.json")
    assert np.array_equal(lj.vectors, [[1, -2, -3]]) and np.array_equal(lj.intensity, [2])
    with pytest.raises(LightFileError, match="missing x"):
        parse_csv("name,y,z\na,1,2\n", tmp_path / "l.csv")
    with pytest.raises(LightFileError, match="must be > 0"):
        parse_csv("name,x,y,z,exposure\na,1,2,3,0\n", tmp_path / "l.csv")


def test_images_resolve_case_insensitively_relative_to_the_light_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "Img_A.PNG").write_bytes(b"x")
    (tmp_path / "extra.png").write_bytes(b"x")
    (tmp_path / "l.lp").write_text("1\nSUB/img_a.png 0 0 1\n")
    paths, unused = resolve_images(read_light_file(tmp_path / "l.lp"))
    assert paths == [tmp_path / "sub" / "Img_A.PNG"] and unused == ["extra.png"]
    (tmp_path / "m.lp").write_text("2\nsub/img_a.png 0 0 1\nnope.png 0 0 1\n")
    with pytest.raises(LightFileError, match=r"1 listed images are missing.*nope\.png"):
        resolve_images(read_light_file(tmp_path / "m.lp"))


def test_regular_lattice_finds_a_shuffled_grid_and_refuses_a_holed_one():
    rng = fresh_rng("lattice")
    nq, nr, dq, dr = int(rng.integers(2, 7)), int(rng.integers(2, 7)), rng.uniform(0.1, 1), rng.uniform(0.1, 1)
    q0, r0 = rng.uniform(-2, 0, 2)
    jj, ii = np.meshgrid(np.arange(nr), np.arange(nq), indexing="ij")
    coords = np.column_stack([q0 + ii.ravel() * dq, r0 + jj.ravel() * dr])
    order = rng.permutation(len(coords))
    grid, flat = regular_lattice(coords[order])
    assert (grid.nq, grid.nr) == (nq, nr) and np.isclose(grid.dq, dq) and np.isclose(grid.dr, dr)
    assert np.array_equal(flat, order)  # light k sits at node order[k] = j * nq + i
    assert regular_lattice(coords[order][1:]) is None
    assert regular_lattice(coords + rng.uniform(-0.3, 0.3, coords.shape) * min(dq, dr)) is None


def test_placement_plane_dome_and_non_planar_positions():
    rng = fresh_rng("placement")
    w = rng.normal(size=(20, 3))
    w[:, 2] = -np.abs(w[:, 2]) - 0.2
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    c = np.array([0.1, -0.2, 3.0])
    p = place_lights(w, "directions", c, light_plane=0.0)
    pts = np.column_stack([p.coords, np.zeros(len(w))])
    d = pts - c
    assert p.kind == "point" and np.allclose(d / np.linalg.norm(d, axis=1, keepdims=True), w)
    d = place_lights(w, "directions", c)
    assert d.kind == "directional" and np.allclose(d.coords, w[:, :2] / -w[:, 2:3])
    with pytest.raises(PlacementError, match="not on a plane"):
        place_lights(c + 2 * w, "positions")
    with pytest.raises(PlacementError, match="point away from the camera"):
        place_lights(-w, "directions")


def test_response_decodes_what_it_encodes_and_exposures_are_relative():
    y = np.linspace(0, 1, 1001)
    for r in (Response("srgb"), Response("gamma", 2.2), Response("linear")):
        assert np.allclose(r.decode(r.encode(y)), y, atol=2e-6)
    assert np.isclose(Response("srgb").decode(np.float32(0.5)), 0.21404114, atol=1e-6)
    k, source = relative_exposures("auto", [{"exposure_time": 0.02, "iso": 200, "f_number": 2.0},
                                            {"exposure_time": 0.01, "iso": 200, "f_number": 2.0}], None)
    assert source == "exif" and np.allclose(k, [1.0, 0.5])

