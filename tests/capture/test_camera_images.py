"""Capture camera intrinsics, image readers and EXIF exposure, the spacing from a bound."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rif.capture.camera import CameraSpecError, capture_camera
from rif.capture.images import read_capture_image
from rif.capture.importer import ImportOptions, import_capture
from rif.capture.radiometry import Radiometry, Response
from rif.capture.simulate import CameraModel, simulate_capture, write_photo
from rif.core.field import LightGrid
from rif.scenes.scene import load_scene
from rif.theory.brdf import parse_brdf
from rif.theory.sampling import ViewCone, spacing_for
from tests.helpers import fresh_rng


def test_camera_from_k_fov_and_exif_with_integer_pixel_centres():
    rng = fresh_rng("camera")
    w, h = int(rng.integers(10, 2000)), int(rng.integers(10, 2000))
    fov = float(rng.uniform(10, 120))
    cam, src = capture_camera(w, h, fov_deg=fov)
    assert src == "fov" and cam.K[0, 2] == (w - 1) / 2 and cam.K[1, 2] == (h - 1) / 2
    # the outermost pixel edges (centres +- 0.5) span the field of view
    edge = cam.K[0, 0] * math.tan(math.radians(fov) / 2)
    assert np.isclose(edge, w / 2)
    cam, src = capture_camera(w, h, focal_mm=35.0, sensor_width_mm=36.0)
    assert np.isclose(cam.K[0, 0], 35.0 / 36.0 * w) and "exif" in src
    cam, _ = capture_camera(w, h, K=(100.0, 110.0, 3.0, 4.0), centre=(1, 2, -3))
    assert cam.K[0, 0] == 100 and cam.K[1, 1] == 110 and cam.K[0, 2] == 3 and list(cam.C) == [1, 2, -3]
    with pytest.raises(CameraSpecError, match="--sensor-width"):
        capture_camera(w, h, focal_mm=35.0)


@pytest.mark.parametrize("fmt,dtype,top", [("jpeg", np.uint8, 255), ("png", np.uint8, 255), ("png", np.uint16, 65535),
                                            ("tiff", np.uint8, 255), ("tiff", np.uint16, 65535)])
def test_readers_give_codes_top_and_exif_exposure(tmp_path, fmt, dtype, top):
    rng = fresh_rng(f"reader-{fmt}")
    codes = rng.integers(0, top + 1, (9, 11, 3)).astype(dtype)
    exposure = float(rng.choice([0.5, 1.0, 2.0]))
    path = tmp_path / f"a.{ {'jpeg': 'jpg', 'tiff': 'tif'}.get(fmt, fmt) }"
    write_photo(path, codes, fmt, exposure)
    img = read_capture_image(path)
    assert img.top == top and img.codes.dtype == dtype and img.codes.shape == (9, 11, 3)
    if fmt != "jpeg":  # lossless: the codes come back exactly
        assert np.array_equal(img.codes, codes)
    if not (fmt == "png" and dtype == np.uint16):  # pypng writes no EXIF
        assert img.exif["exposure_time"] == pytest.approx(exposure / 60, rel=1e-6)


def test_jpeg_brackets_are_read_from_exif(tmp_path):
    scene = load_scene("lambert-sphere").with_resolution(24, 18)
    scene = scene.with_grid(LightGrid.covering(scene.grid.q_range, scene.grid.r_range, 1.0))
    cam = CameraModel(bits=8, response=Response("srgb"))
    simulate_capture(scene, tmp_path, "grid", "jpeg", cam, fresh_rng("jpeg"), brackets=(0.5, 2.0))
    result = import_capture(tmp_path, ImportOptions(lights="positions", radiometry=Radiometry(cam.response),
                                                    fov_deg=40.0, i_max=scene.i_max))
    assert result.report["exposure_source"] == "exif"
    lo, hi = result.report["exposure_range"]
    assert {lo, hi} <= {0.25, 1.0, 4.0} and (lo, hi) != (1.0, 1.0)  # ratios 0.5/2, 2/0.5 or 1


def test_spacing_from_a_bound_meets_it(tmp_path):
    scene = load_scene("lambert-sphere").with_resolution(24, 18)
    cam = CameraModel(bits=16, response=Response("linear"))
    simulate_capture(scene, tmp_path, "random", "png", cam, fresh_rng("bound-spacing"), count=30)
    opts = ImportOptions(lights="positions", radiometry=Radiometry(cam.response), fov_deg=40.0,
                         i_max=scene.i_max, bound=("lambert:0.25", 2.0, 16.0), interpolator="linear")
    result = import_capture(tmp_path, opts)
    step = spacing_for([parse_brdf("lambert:0.25")], 2.0, 16.0, scene.i_max, ViewCone((0, 0, -1), math.radians(25)))
    g = result.field.grid
    assert max(g.dq, g.dr) <= step and result.report["spacing_rule"].startswith("2D-safe")
