"""rif.capture.importer on simulated captures: bit-exact lattices, noise-bounded imports.

The tolerances come from the simulated camera: shot noise ``sqrt(x / full_well)`` and
read noise (standard deviations, in fractions of the top code, ``x`` the exposure as a
fraction of the top code at the image's exposure ``k``), divided by ``k`` when
normalised, times ``NOISE_SIGMAS``; plus half a code through the steepest slope of the
decoding curve. Convex interpolation weights (bilinear, barycentric) never raise a
standard deviation above the largest of the samples mixed.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from PIL import Image
from scipy.interpolate import LinearNDInterpolator

from rif.capture.importer import ImportOptions, import_capture
from rif.capture.radiometry import Radiometry, Response
from rif.capture.simulate import CameraModel, lights_for, simulate_capture
from rif.core.field import LightGrid
from rif.core.lights import PointLight
from rif.core.relight import relight
from rif.scenes.scene import gbuffer, load_scene
from rif.scenes.truth import exposure, surface, synthesize
from tests.helpers import fresh_rng

# 6 standard deviations: P(|z| > 6) = 2e-9 per value, about 1e-4 over the ~5e4 values a test checks.
NOISE_SIGMAS = 6.0
# the steepest slope of each decoding curve, d linear / d encoded (sRGB: at 1, 2.4 / 1.055 * 1^1.4)
MAX_SLOPE = {"linear": 1.0, "srgb": 2.4 / 1.055}


def small_scene(spacing=0.5):
    scene = load_scene("lambert-sphere").with_resolution(48, 36)
    return scene.with_grid(LightGrid.covering(scene.grid.q_range, scene.grid.r_range, spacing))


def options(scene, cam: CameraModel, **kw) -> ImportOptions:
    K = scene.camera.K
    response = Response("linear") if cam.bits == 32 else cam.response
    kw = {"i_max": scene.i_max, **kw}
    return ImportOptions(radiometry=Radiometry(response), K=(K[0, 0], K[1, 1], K[0, 2], K[1, 2]),
                         camera_centre=tuple(scene.camera.C), **kw)


def noise_greylevels(cam: CameraModel, x_max: np.ndarray, k_min: float) -> np.ndarray:
    """Largest error in greylevels the camera can put on a value whose exposure is at most
    ``x_max`` (fraction of the top code at k = 1), for exposures down to ``k_min``."""
    sigma = np.sqrt(np.maximum(x_max, 0) * k_min / cam.full_well + cam.read_noise**2) / k_min
    quant = 0.0 if cam.bits == 32 else 0.5 / (2**cam.bits - 1) * MAX_SLOPE[cam.response.kind] / k_min
    return 255.0 * (NOISE_SIGMAS * sigma + quant)


def test_regular_grid_is_bit_exact_to_the_decoded_samples(tmp_path):
    scene = small_scene()
    cam = CameraModel(bits=16, response=Response("linear"))
    simulate_capture(scene, tmp_path, "grid", "png", cam, fresh_rng("bit-exact"))
    opts = replace(options(scene, cam), i_max=1.0, lights="positions")
    result = import_capture(tmp_path, opts)
    f = result.field
    assert f.light_kind == "point" and (f.grid.nq, f.grid.nr) == (scene.grid.nq, scene.grid.nr)
    lines = (tmp_path / "lights.lp").read_text().split("\n")[1:]
    checked = 0
    for line in filter(None, lines):
        name, x, y, _ = line.split()
        q, r = float(x), -float(y)  # the .lp frame's y is up: world r = -y
        i, j = round((q - f.grid.q0) / f.grid.dq), round((r - f.grid.r0) / f.grid.dr)
        decoded = np.asarray(Image.open(tmp_path / name), np.float32) / np.float32(65535)
        assert np.array_equal(f.samples[j, i, :, :, 0], decoded), f"{name} (i={i}, j={j}) is not as decoded"
        checked += 1
    assert checked == scene.grid.count


@pytest.mark.parametrize("fmt,bits,response", [("png", 16, "srgb"), ("tiff", 8, "srgb"), ("exr", 32, "linear"),
                                               ("png", 8, "linear")])
def test_grid_import_relights_within_the_noise(tmp_path, fmt, bits, response):
    scene = small_scene()
    cam = CameraModel(bits=bits, response=Response(response))
    rng = fresh_rng(f"grid-{fmt}{bits}")
    simulate_capture(scene, tmp_path, "grid", fmt, cam, rng)
    f = import_capture(tmp_path, options(scene, cam, lights="positions")).field
    clean = synthesize(scene, progress=False)
    x_max = clean.samples.max(axis=(0, 1))[..., 0] / scene.i_max
    tol = noise_greylevels(cam, x_max, 1.0)
    seen = f.mask if f.mask is not None else np.ones(x_max.shape, bool)
    assert seen.mean() > 0.5, "most pixels must survive the saturation mask"
    for q, r in rng.uniform(-1.9, 1.9, (4, 2)):
        light = [PointLight((q, r, 0.0))]
        err = np.abs(relight(f, light).image - relight(clean, light).image)[..., 0] * 255 / scene.i_max
        worst = np.unravel_index(np.argmax(np.where(seen, err - tol, -np.inf)), err.shape)
        assert np.all(err[seen] <= tol[seen]), (
            f"{fmt}{bits} light ({q:.3f},{r:.3f}): error {err[worst]:.3f} > tolerance {tol[worst]:.3f} at {worst}")
        assert err[seen].max() > 0, "noise must show: the import cannot equal the clean field"


def _clean_stack(scene, lights) -> np.ndarray:
    gbuf = gbuffer(scene)
    surf = surface(scene, gbuf)
    return np.stack([exposure(scene, gbuf, [x], surf) for x in lights])


@pytest.mark.parametrize("kind", ["jittered", "random", "directions"])
def test_scattered_import_matches_linear_interpolation_of_the_truth(tmp_path, kind):
    scene = small_scene(0.4)
    cam = CameraModel(bits=16, response=Response("srgb"))
    rng = fresh_rng(f"scattered-{kind}")
    seed = int(rng.integers(2**31))
    desc = simulate_capture(scene, tmp_path, kind, "png", cam, np.random.default_rng(seed), count=60)
    mode = "directions" if kind == "directions" else "positions"
    i_ref = desc["i_max"]
    result = import_capture(tmp_path, options(scene, cam, lights=mode, i_max=i_ref, interpolator="linear"))
    f = result.field
    assert f.light_kind == ("directional" if kind == "directions" else "point")
    lights = lights_for(kind, scene, 60, np.random.default_rng(seed))  # the same draws as the capture
    if kind == "directions":
        w = np.array([x.direction for x in lights])
        coords = w[:, :2] / -w[:, 2:3]
    else:
        coords = np.array([x.position[:2] for x in lights])
    stack = _clean_stack(scene, lights)
    nodes = f.grid.positions().reshape(-1, 3)[:, :2]
    expected = LinearNDInterpolator(coords, stack.reshape(len(stack), -1))(nodes).reshape(
        f.grid.nr, f.grid.nq, *stack.shape[1:])
    inside = ~np.isnan(expected[..., 0, 0, 0])
    # Not vacuous: the hull of 60 scattered lights covers well over a quarter of the grid
    # around it (pi/4 of it for a disc of directions in the limit; 0.48 seen at worst).
    assert inside.sum() >= 0.25 * f.grid.count
    x_max = stack.max(axis=0)[..., 0] / i_ref
    tol = noise_greylevels(cam, x_max, 1.0)
    seen = f.mask if f.mask is not None else np.ones(x_max.shape, bool)
    assert seen.mean() > 0.5, "most pixels must survive the saturation mask"
    err = np.abs(f.samples[inside] - expected[inside])[..., 0] * 255 / i_ref
    worst = float((err - tol)[:, seen].max())
    assert worst <= 0, f"{kind}: a resampled sample exceeds its noise tolerance by {worst:.3f} greylevels"
    rep = result.report
    assert rep["loo_lights"] > 0 and rep["loo_max"] > 0 and result.loo.shape == x_max.shape


def test_exposure_brackets_from_exif_and_from_the_light_file(tmp_path):
    scene = small_scene()
    rng = fresh_rng("brackets")
    for fmt, bits, light_file in (("tiff", 16, "lp"), ("exr", 32, "csv")):
        cam = CameraModel(bits=bits, response=Response("srgb"))
        folder = tmp_path / fmt
        desc = simulate_capture(scene, folder, "grid", fmt, cam, rng, brackets=(0.5, 1.0, 2.0),
                                light_file=light_file)
        result = import_capture(folder, options(scene, cam, lights="positions"))
        assert result.report["exposure_source"] == ("exif" if fmt == "tiff" else "file")
        clean = synthesize(scene, progress=False)
        x_max = clean.samples.max(axis=(0, 1))[..., 0] / scene.i_max
        tol = noise_greylevels(cam, x_max, 0.5) * desc["reference_exposure"]
        clean = replace(clean, samples=clean.samples * np.float32(desc["reference_exposure"]))
        f = result.field
        seen = f.mask if f.mask is not None else np.ones(x_max.shape, bool)
        err = np.abs(f.samples - clean.samples)[..., 0] * 255 / scene.i_max
        excess = float((err - tol)[:, :, seen].max())
        assert excess <= 0, f"{fmt}: a normalised sample exceeds its noise tolerance by {excess:.3f} greylevels"
        unnormalised = import_capture(folder, options(scene, cam, lights="positions", exposure="none")).field
        assert np.abs(unnormalised.samples - clean.samples)[..., 0][:, :, seen].max() * 255 / scene.i_max > 10, \
            "ignoring the brackets must show"


def test_rbf_resampling_within_its_cardinal_noise_bound(tmp_path):
    """The RBF is linear in the data: node value = sum_k c_k(node) image_k, with cardinal
    weights c (the interpolant of the identity); noise std <= ||c||_2 * the largest sigma,
    rounding <= ||c||_1 * half a code."""
    from scipy.interpolate import RBFInterpolator

    scene = small_scene()
    cam = CameraModel(bits=16, response=Response("linear"))
    seed = int(fresh_rng("rbf").integers(2**31))
    simulate_capture(scene, tmp_path, "random", "png", cam, np.random.default_rng(seed), count=40)
    result = import_capture(tmp_path, options(scene, cam, lights="positions", interpolator="rbf"))
    f = result.field
    assert result.report["interpolator"] == "rbf"
    lights = lights_for("random", scene, 40, np.random.default_rng(seed))
    coords = np.array([x.position[:2] for x in lights])
    stack = _clean_stack(scene, lights)
    nodes = f.grid.positions().reshape(-1, 3)[:, :2]
    expected = np.maximum(RBFInterpolator(coords, stack.reshape(40, -1), kernel="thin_plate_spline")(nodes), 0)
    cardinal = RBFInterpolator(coords, np.eye(40), kernel="thin_plate_spline")(nodes)  # (G, N)
    x_max = stack.max(axis=0)[..., 0] / scene.i_max
    sigma = np.sqrt(x_max / cam.full_well + cam.read_noise**2)
    l2, l1 = np.linalg.norm(cardinal, axis=1), np.abs(cardinal).sum(axis=1)
    tol = 255 * (NOISE_SIGMAS * l2[:, None, None] * sigma + l1[:, None, None] * 0.5 / 65535)
    seen = f.mask if f.mask is not None else np.ones(x_max.shape, bool)
    got = f.samples.reshape(len(nodes), *stack.shape[1:])[..., 0]
    err = np.abs(got - expected.reshape(got.shape)) * 255 / scene.i_max
    excess = float((err - tol)[:, seen].max())
    assert excess <= 0, f"an RBF sample exceeds its noise bound by {excess:.3f} greylevels"
    assert float(err[:, seen].max()) > 0


def test_per_light_intensity_column_divides_each_image(tmp_path):
    scene = small_scene(1.0)
    cam = CameraModel(bits=16, response=Response("linear"))
    rng = fresh_rng("intensity")
    simulate_capture(scene, tmp_path, "grid", "png", cam, rng, light_file="csv")
    base = import_capture(tmp_path, options(scene, cam, lights="positions")).field
    lines = (tmp_path / "lights.csv").read_text().splitlines()
    powers = rng.choice([0.5, 2.0, 4.0], len(lines) - 1)  # powers of two: the division is exact in float32
    (tmp_path / "lights.csv").write_text("\n".join([lines[0] + ",intensity"] + [
        f"{line},{p:g}" for line, p in zip(lines[1:], powers, strict=True)]) + "\n")
    f = import_capture(tmp_path, options(scene, cam, lights="positions")).field
    flat_base = base.samples.reshape(-1, *base.shape)
    flat = f.samples.reshape(-1, *f.shape)
    # CSV rows are in grid order (row-major, j * nq + i), as the simulated grid writes them
    for k, p in enumerate(powers):
        assert np.array_equal(flat[k] * np.float32(p), flat_base[k]), f"light {k}: intensity {p} not divided out"


def test_directions_meeting_a_light_plane_give_the_positions_field(tmp_path):
    """An .lp of unit directions from an object centre, intersected with the plane the
    lights were on, must import as the same grid as their positions (and bit-exact samples)."""
    scene = small_scene(1.0)
    cam = CameraModel(bits=16, response=Response("linear"))
    simulate_capture(scene, tmp_path, "grid", "png", cam, fresh_rng("light-plane"))
    by_position = import_capture(tmp_path, options(scene, cam, lights="positions")).field
    lines = (tmp_path / "lights.lp").read_text().splitlines()
    centre = np.array([0.2, -0.1, 3.0])  # world
    out = [lines[0]]
    for line in lines[1:]:
        name, x, y, z = line.split()
        p = np.array([float(x), -float(y), -float(z)])  # .lp frame -> world
        w = (p - centre) / np.linalg.norm(p - centre)
        out.append(f"{name} {w[0]:.17g} {-w[1]:.17g} {-w[2]:.17g}")  # world -> .lp frame
    (tmp_path / "lights.lp").write_text("\n".join(out) + "\n")
    f = import_capture(tmp_path, options(scene, cam, lights="directions", centre=tuple(centre),
                                         light_plane=0.0)).field
    assert f.light_kind == "point"
    for name in ("q0", "dq", "nq", "r0", "dr", "nr"):
        assert np.isclose(getattr(f.grid, name), getattr(by_position.grid, name), rtol=0, atol=1e-9), name
    assert np.array_equal(f.samples, by_position.samples)
