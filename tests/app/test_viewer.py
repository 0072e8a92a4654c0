"""The viewer in a real window under Xvfb, driven by scripts.

Each test runs ``rif view`` as a subprocess on a private Xvfb display (started here
and stopped afterwards; ``DISPLAY`` is set for the subprocess only) with a JSON
script, and reads its ``--json`` summary and screenshots. Screenshots are compared
with the headless GL render (EGL) of the same field and lights through the same
8-bit transfer (``rif.io.images.to_display``). Without Xvfb the tests fail under
``CI=true`` and are skipped elsewhere.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import rif
from app.viewer.mapping import compute_layout
from app.viewer.xvfb import find_xvfb, xvfb_display
from rif.gl.relighter import GLRelighter
from rif.io.fieldfile import write_field
from rif.io.images import to_display
from tests.helpers import fresh_rng, random_field

pytestmark = pytest.mark.viewer

# 8-bit display rounding: the window's framebuffer rounds the shader's float32 value
# while the reference rounds NumPy's float64 one; a value within float32 rounding of
# a half greylevel may land on either side, so they agree within one greylevel.
DISPLAY_ROUNDING = 1
# A leak of one object per frame shows as >= 10 000 x its size; textures and buffers
# are >= 1 KiB (>= 10 MiB in all), while allocator and cache noise stays < 2 MiB.
RSS_GROWTH_LIMIT_KIB = 4 * 1024
SOAK_FRAMES = 10_000
WARM_FRAMES = 1_000  # RSS is measured from here: caches and pools have settled
RUN_TIMEOUT_S = 180
WINDOW = (520, 400)  # --width/--height of most runs: image area 180 x 400


@pytest.fixture(scope="module")
def display():
    if find_xvfb() is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("CI=true but Xvfb is not on PATH (apt-get install xvfb xauth)")
        pytest.skip("Xvfb is not on PATH: apt-get install xvfb xauth")
    with xvfb_display() as d:
        yield d


def run_view(display, field_path, steps, tmp_path, *args, env_extra=None):
    """Run ``rif view`` with a script; returns (returncode, summary or None, stderr)."""
    script = tmp_path / "script.json"
    script.write_text(json.dumps({"steps": steps}))
    env = {k: v for k, v in os.environ.items() if k not in ("WAYLAND_DISPLAY", "DISPLAY")}
    if display is not None:
        env["DISPLAY"] = display
    env.update(env_extra or {})
    cmd = [sys.executable, "-m", "app.cli", "view", str(field_path), "--script", str(script),
           "--screenshot-dir", str(tmp_path / "shots"), "--no-vsync", "--json", *args]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    summary = json.loads(out.stdout) if out.returncode in (0, 1) and out.stdout.strip() else None
    return out.returncode, summary, out.stderr


def shot(tmp_path, name) -> np.ndarray:
    return np.asarray(Image.open(tmp_path / "shots" / name).convert("RGB"))


def expected_display(gl_ctx, field, lights, summary, exposure=0.0, srgb=False) -> np.ndarray:
    """The headless GL render of ``lights`` through the 8-bit transfer, uint8 (H, W, 3)."""
    with GLRelighter(field, ctx=gl_ctx, precision=summary["precision"],
                     variant=summary["variant"]) as gl:
        image = gl.relight(lights).image
    pixels = to_display(image * 2.0 ** exposure, field.i_max, "srgb" if srgb else "linear")
    return np.repeat(pixels, 3, axis=2) if pixels.shape[2] == 1 else pixels


def image_region(screenshot, summary) -> np.ndarray:
    """The image rectangle of a screenshot, one value per field pixel (block centres)."""
    x, y, w, h = summary["image_rect"]
    z = int(summary["zoom"])
    block = screenshot[y:y + h, x:x + w]
    assert block.shape[:2] == (h, w) and z >= 1
    return block[z // 2::z, z // 2::z]


def assert_matches(got, want, label):
    diff = np.abs(got.astype(int) - want.astype(int))
    worst = np.unravel_index(int(diff.argmax()), diff.shape)
    assert diff.max() <= DISPLAY_ROUNDING, (
        f"{label}: max |screenshot - headless| = {diff.max()} greylevels > {DISPLAY_ROUNDING} "
        f"at (row, col, ch) {worst}: {got[worst]} vs {want[worst]}")


def inside_light(rng, field) -> tuple[float, float]:
    g = field.grid
    return (float(rng.uniform(*g.q_range)), float(rng.uniform(*g.r_range)))


def test_screenshot_matches_the_headless_render(display, gl_ctx, tmp_path):
    rng = fresh_rng("viewer-screenshot")
    field = random_field(rng, nq=5, nr=4, w=36, h=28, c=3)
    write_field(tmp_path / "f.exr", field)
    (q1, r1), (q2, r2) = inside_light(rng, field), inside_light(rng, field)
    power, colour = float(rng.uniform(0.4, 1.2)), [float(x) for x in rng.uniform(0.2, 1, 3)]
    ev = float(rng.uniform(-1.5, 0.5))
    lay = compute_layout(WINDOW, WINDOW, (36, 28))
    x0, y0, w, h = lay.image_rect
    grab, drop = ([float(x0 + rng.uniform(0.2, 0.8) * w), float(y0 + rng.uniform(0.2, 0.8) * h)]
                  for _ in range(2))
    steps = [
        {"type": "action", "name": "set_markers", "args": {"on": False}},
        {"type": "action", "name": "set_srgb", "args": {"on": False}},  # linear: greylevels
        {"type": "action", "name": "set_light",
         "args": {"position": [q1, r1, 0.0], "intensity": power}},
        {"type": "screenshot", "name": "one.png"},
        {"type": "action", "name": "add_light",
         "args": {"position": [q2, r2, 0.0], "colour": colour}},
        {"type": "screenshot", "name": "two.png"},
        {"type": "drag", "from": grab, "to": drop, "steps": 5},  # light 1 alone is drawn
        {"type": "screenshot", "name": "dragged.png"},
        {"type": "probe", "label": "dragged"},
        {"type": "action", "name": "set_srgb", "args": {"on": True}},
        {"type": "action", "name": "set_exposure", "args": {"stops": ev}},
        {"type": "screenshot", "name": "srgb.png"},
        {"type": "close"},
    ]
    rc, summary, err = run_view(display, tmp_path / "f.exr", steps, tmp_path,
                                "--width", str(WINDOW[0]), "--height", str(WINDOW[1]))
    assert rc == 0 and summary["gl_errors"] == 0, err
    assert summary["relight_path"] == "gl"
    assert summary["image_rect"] == list(lay.image_rect) and summary["zoom"] == lay.zoom
    one = rif.PointLight((q1, r1, 0.0), power)
    two = rif.PointLight((q2, r2, 0.0), colour)
    want_one = expected_display(gl_ctx, field, [one], summary)
    assert want_one.std() > 5, "the reference image is nearly flat: the test could not fail"
    got_one = image_region(shot(tmp_path, "one.png"), summary)
    assert_matches(got_one, want_one, "one light")
    got_two = image_region(shot(tmp_path, "two.png"), summary)
    assert_matches(got_two, expected_display(gl_ctx, field, [one, two], summary), "two lights")
    assert np.abs(got_two.astype(int) - got_one).max() > 10, "adding a light changed nothing"
    moved = summary["probes"][0]["lights"][1]["position"]
    assert moved != [q2, r2, 0.0], "the drag did not move light 1"
    two = rif.PointLight(tuple(moved), colour)
    assert_matches(image_region(shot(tmp_path, "dragged.png"), summary),
                   expected_display(gl_ctx, field, [one, two], summary), "one of two dragged")
    want = expected_display(gl_ctx, field, [one, two], summary, exposure=ev, srgb=True)
    assert_matches(image_region(shot(tmp_path, "srgb.png"), summary), want, "sRGB, exposure")


def _ray_plane(camera, u, v, z):
    """Independent of app.viewer.mapping: pixel (u, v)'s ray meets the plane z at (q, r)."""
    d = camera.R @ np.linalg.inv(camera.K) @ np.array([u, v, 1.0])
    t = (z - camera.C[2]) / d[2]
    return camera.C[:2] + t * d[:2]


def test_scripted_drag_scroll_and_shift_drag_move_the_light(display, tmp_path):
    rng = fresh_rng("viewer-drag")
    field = random_field(rng, nq=6, nr=5, w=30, h=24, c=1, depth=True)
    # spacing <= 0.1 so that three wheel notches keep the light in front of the camera
    # (z0 = -0.5): its plane must be one the camera's rays meet
    g = field.grid
    spacing = float(rng.uniform(0.03, 0.1))
    field = dataclasses.replace(field, grid=rif.LightGrid(g.q0, spacing, g.nq, g.r0, spacing,
                                                          g.nr))
    write_field(tmp_path / "f.exr", field)
    lay = compute_layout(WINDOW, WINDOW, (30, 24))
    x0, y0, w, h = lay.image_rect

    def point():  # a random cursor position inside the image
        return [float(x0 + rng.uniform(0.05, 0.95) * w), float(y0 + rng.uniform(0.05, 0.95) * h)]

    a, b, c = point(), point(), point()
    notches = int(rng.integers(1, 4))
    lift = float(rng.uniform(10, 60))  # window units up during the shift drag
    steps = [
        {"type": "drag", "from": a, "to": b, "steps": 6},
        {"type": "probe", "label": "dragged"},
        {"type": "scroll", "x": b[0], "y": b[1], "dy": notches},
        {"type": "probe", "label": "scrolled"},
        {"type": "drag", "from": b, "to": c, "steps": 5},
        {"type": "probe", "label": "off-plane drag"},
        {"type": "drag", "from": c, "to": [c[0], c[1] - lift], "steps": 4, "mods": ["shift"]},
        {"type": "close"},
    ]
    rc, summary, err = run_view(display, tmp_path / "f.exr", steps, tmp_path,
                                "--width", str(WINDOW[0]), "--height", str(WINDOW[1]))
    assert rc == 0 and summary["gl_errors"] == 0, err
    probes = {p["label"]: p["lights"][0]["position"] for p in summary["probes"]}
    step = min(field.grid.dq, field.grid.dr)

    def uv(p):
        return ((p[0] - x0) / lay.zoom - 0.5, (p[1] - y0) / lay.zoom - 0.5)

    cam = field.camera
    np.testing.assert_allclose(probes["dragged"][:2], _ray_plane(cam, *uv(b), 0.0), atol=1e-9)
    assert probes["dragged"][2] == 0.0
    z = -notches * step
    np.testing.assert_allclose(probes["scrolled"], [*probes["dragged"][:2], z], atol=1e-12)
    np.testing.assert_allclose(probes["off-plane drag"][:2], _ray_plane(cam, *uv(c), z),
                               atol=1e-9)
    final = summary["state"]["lights"][0]["position"]
    np.testing.assert_allclose(final, [*probes["off-plane drag"][:2], z - lift / 20 * step],
                               atol=1e-9)


def test_clicking_a_marker_selects_its_light(display, tmp_path):
    rng = fresh_rng("viewer-pick")
    field = random_field(rng, nq=5, nr=5, w=30, h=24, c=3)
    write_field(tmp_path / "f.exr", field)
    lay = compute_layout(WINDOW, WINDOW, (30, 24))
    u, v = rng.uniform(3, 26), rng.uniform(3, 20)  # light 0's marker, inside the image
    q, r = _ray_plane(field.camera, u, v, 0.0)
    x, y = lay.image_to_window(u, v)
    steps = [
        {"type": "action", "name": "set_light", "args": {"position": [q, r, 0.0]}},
        {"type": "action", "name": "add_light", "args": {"position": [q + 0.3, r - 0.3, 0]}},
        {"type": "probe", "label": "added"},
        {"type": "click", "x": x + 3, "y": y - 2},  # within the pick radius of light 0
        {"type": "close"},
    ]
    rc, summary, err = run_view(display, tmp_path / "f.exr", steps, tmp_path,
                                "--width", str(WINDOW[0]), "--height", str(WINDOW[1]))
    assert rc == 0, err
    assert summary["probes"][0]["selected"] == 1  # add_light selects the new light
    assert len(summary["state"]["lights"]) == 2 and summary["state"]["selected"] == 0
    # the click also moved light 0 to the point under the cursor, 3 and 2 window units off
    moved = summary["state"]["lights"][0]["position"]
    want = _ray_plane(field.camera, u + 3 / lay.zoom, v - 2 / lay.zoom, 0.0)
    np.testing.assert_allclose(moved[:2], want, atol=1e-9)
    assert np.hypot(moved[0] - q, moved[1] - r) > 0


def test_soak_keeps_memory_flat_and_gl_clean(display, tmp_path):
    rng = fresh_rng("viewer-soak")
    field = random_field(rng, nq=4, nr=3, w=16, h=12, c=1)
    write_field(tmp_path / "f.exr", field)
    size = (420, 240)
    lay = compute_layout(size, size, (16, 12))
    x, y, w, h = lay.image_rect
    a, b = [x + 0.2 * w, y + 0.3 * h], [x + 0.8 * w, y + 0.7 * h]
    cycle = [{"type": "drag", "from": a, "to": b, "steps": 4},  # 6 frames
             {"type": "action", "name": "add_light"}, {"type": "action", "name": "remove_light"},
             {"type": "action", "name": "set_mode", "args": {"mode": "coverage"}},
             {"type": "action", "name": "set_mode", "args": {"mode": "relit"}}]  # 10 frames
    cycles = (SOAK_FRAMES - WARM_FRAMES - 10) // 10
    steps = [{"type": "repeat", "count": WARM_FRAMES // 10, "steps": cycle},
             {"type": "probe", "label": "warm"},
             {"type": "repeat", "count": cycles, "steps": cycle},
             {"type": "probe", "label": "end"}]
    rc, summary, err = run_view(display, tmp_path / "f.exr", steps, tmp_path,
                                "--frames", str(SOAK_FRAMES), "--width", str(size[0]),
                                "--height", str(size[1]))
    assert rc == 0, err
    assert summary["frames"] == SOAK_FRAMES and summary["gl_errors"] == 0
    warm, end = (p for p in summary["probes"])
    assert (warm["label"], end["label"]) == ("warm", "end")
    assert end["frame"] - warm["frame"] >= SOAK_FRAMES - WARM_FRAMES - 20
    growth = end["rss_kib"] - warm["rss_kib"]
    print(f"[soak] {summary['frames']} frames in {summary['seconds']:.1f} s "
          f"({summary['fps']:.0f} fps); RSS {warm['rss_kib']} -> {end['rss_kib']} KiB")
    assert growth < RSS_GROWTH_LIMIT_KIB, f"RSS grew {growth} KiB over the soak"


def test_resize_minimise_and_restore_keep_the_image_right(display, gl_ctx, tmp_path):
    rng = fresh_rng("viewer-resize")
    field = random_field(rng, nq=4, nr=4, w=24, h=20, c=3)
    write_field(tmp_path / "f.exr", field)
    q, r = inside_light(rng, field)
    big = (760, 560)
    steps = [
        {"type": "action", "name": "set_markers", "args": {"on": False}},
        {"type": "action", "name": "set_srgb", "args": {"on": False}},  # linear: greylevels
        {"type": "action", "name": "move_light", "args": {"q": q, "r": r}},
        {"type": "resize", "width": big[0], "height": big[1]},
        {"type": "wait", "frames": 10},
        {"type": "screenshot", "name": "big.png"},
        {"type": "probe", "label": "resized"},
        {"type": "iconify"},
        {"type": "wait", "frames": 10},
        {"type": "restore"},
        {"type": "wait", "frames": 10},
        {"type": "screenshot", "name": "restored.png"},
        {"type": "close"},
    ]
    rc, summary, err = run_view(display, tmp_path / "f.exr", steps, tmp_path,
                                "--width", str(WINDOW[0]), "--height", str(WINDOW[1]))
    assert rc == 0 and summary["gl_errors"] == 0, err
    assert summary["framebuffer_size"] == list(big)
    lay = compute_layout(big, big, (24, 20))
    assert summary["image_rect"] == list(lay.image_rect)
    big_shot = shot(tmp_path, "big.png")
    assert big_shot.shape[:2] == (big[1], big[0])
    want = expected_display(gl_ctx, field, [rif.PointLight((q, r, 0.0))], summary)
    assert_matches(image_region(big_shot, summary), want, "after resize")
    assert_matches(image_region(shot(tmp_path, "restored.png"), summary), want, "after restore")


def test_close_ends_the_run_at_once(display, tmp_path):
    rng = fresh_rng("viewer-close")
    write_field(tmp_path / "f.exr", random_field(rng))
    steps = [{"type": "wait", "frames": 3}, {"type": "close"}, {"type": "wait", "frames": 50}]
    rc, summary, err = run_view(display, tmp_path / "f.exr", steps, tmp_path, "--frames", "500")
    assert rc == 0, err
    assert summary["frames"] == 4  # the close step's frame is drawn, then the loop ends
    assert (tmp_path / "shots" / "final.png").is_file()


def test_without_a_display_the_error_is_one_line(tmp_path):
    rng = fresh_rng("viewer-no-display")
    write_field(tmp_path / "f.exr", random_field(rng))
    rc, summary, err = run_view(None, tmp_path / "f.exr", [], tmp_path)
    lines = err.strip().splitlines()
    assert rc == 1 and summary is None and len(lines) == 1, err
    assert "cannot open a window" in lines[0] and "Xvfb" in lines[0]


# The same shaders on the same software rasteriser (EGL here, GLX in the window); the
# statistics are float64 over identical float32 images, so they agree to rounding.
STATS_ATOL = 1e-6


def test_error_mode_against_ground_truth(display, gl_ctx, tmp_path):
    from app.commands.view import _layers
    from app.viewer.display import UNCOVERED_ERROR, depth_colour, depth_texels, error_colour
    from rif.core.metrics import error_stats, greylevel_error
    from rif.scenes.scene import gbuffer, load_scene
    from rif.scenes.truth import exposure, synthesize

    rng = fresh_rng("viewer-error")
    scene = load_scene("lambert-sphere").with_resolution(32, 24)
    spacing = 0.8  # above the scene's 2D-safe bound (0.57 at 16 greylevels): undersampled
    grid = rif.LightGrid.covering(scene.grid.q_range, scene.grid.r_range, spacing)
    field = synthesize(scene, grid=grid, progress=False)
    write_field(tmp_path / "f.exr", field)
    q, r = inside_light(rng, field)
    tol = float(rng.uniform(0.5, 3.0))
    steps = [
        {"type": "action", "name": "set_markers", "args": {"on": False}},
        {"type": "action", "name": "set_srgb", "args": {"on": False}},  # linear: greylevels
        {"type": "action", "name": "move_light", "args": {"q": q, "r": r}},
        {"type": "action", "name": "set_tolerance", "args": {"greylevels": tol}},
        {"type": "action", "name": "set_mode", "args": {"mode": "error"}},
        {"type": "screenshot", "name": "error.png"},
        {"type": "action", "name": "set_mode", "args": {"mode": "truth"}},
        {"type": "screenshot", "name": "truth.png"},
        {"type": "action", "name": "set_mode", "args": {"mode": "depth"}},
        {"type": "screenshot", "name": "depth.png"},
        {"type": "close"},
    ]
    rc, summary, err = run_view(display, tmp_path / "f.exr", steps, tmp_path,
                                "--scene", "lambert-sphere",
                                "--width", str(WINDOW[0]), "--height", str(WINDOW[1]))
    assert rc == 0 and summary["gl_errors"] == 0, err
    light = rif.PointLight((q, r, 0.0))
    gbuf = gbuffer(scene)
    truth = exposure(scene, gbuf, [light])
    with GLRelighter(field, ctx=gl_ctx, precision=summary["precision"],
                     variant=summary["variant"]) as gl:
        relit = gl.relight([light])
    errors = greylevel_error(relit.image, truth, field.i_max)
    covered = relit.coverage & gbuf.coverage
    want = error_stats(errors, covered, tol)
    got = summary["stats"]
    print(f"[error] max {want.max:.2f} mean {want.mean:.3f} over {want.over_fraction:.3f} "
          f"(tolerance {tol:.2f}), bound {summary['bound']['spacing_bound']:.3f}")
    assert got["pixels"] == want.pixels and got["histogram"] == want.histogram
    for key in ("max", "mean", "p99", "over_fraction"):
        assert abs(got[key] - getattr(want, key)) <= STATS_ATOL, (key, got[key], want)
    colours = np.where(covered[..., None], error_colour(errors, tol), UNCOVERED_ERROR)
    assert_matches(image_region(shot(tmp_path, "error.png"), summary),
                   np.rint(255 * colours).astype(np.uint8), "error map")
    truth_px = np.repeat(to_display(truth, field.i_max), 3, axis=2)
    assert_matches(image_region(shot(tmp_path, "truth.png"), summary), truth_px, "truth")
    texels = depth_texels(field, _layers(field))
    assert np.ptp(texels[..., 0][gbuf.coverage]) == pytest.approx(1.0)
    depth_px = np.rint(255 * depth_colour(texels)).astype(np.uint8)
    assert_matches(image_region(shot(tmp_path, "depth.png"), summary), depth_px, "depth")
    assert summary["bound"]["undersampled"] is True
    assert summary["bound"]["spacing_bound"] < spacing


def test_bench_viewer_reports_consistent_figures(display):
    """A smoke run of ``rif bench viewer``'s function (figures are never asserted)."""
    code = ("import json; from app.viewer.bench import run_bench; "
            "print(json.dumps(run_bench(size=32, frames=3, warmup=1)))")
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env["DISPLAY"] = display
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=RUN_TIMEOUT_S)
    assert out.returncode == 0, out.stderr
    figures = json.loads(out.stdout)
    assert figures["resolution"] == [32, 32] and figures["gl_errors"] == 0
    assert figures["goal"]["met"] is None  # the goal is stated at 512x512 only
    assert [(c["lights"], c["moving"]) for c in figures["cases"]] == [
        (1, "all"), (8, "all"), (8, "one")]
    for case in figures["cases"]:
        assert case["fps"] > 0 and case["relight_path"] == "gl"
        assert case["fps"] == pytest.approx(1e3 / case["frame_ms"])
        assert case["ratio_to_empty_frame"] == pytest.approx(
            case["frame_ms"] / figures["empty_frame_ms"])


def test_off_plane_and_directional_lights_match_the_numpy_reference(display, tmp_path):
    """Whichever path draws them (GL with depth, or the NumPy fallback the viewer uploads
    when the GL relighter refuses a light), the window shows the reference image."""
    from rif.core.relight import relight

    rng = fresh_rng("viewer-offplane")
    field = random_field(rng, nq=5, nr=4, w=30, h=24, c=3, depth=True, mask=True)
    write_field(tmp_path / "f.exr", field)
    q, r = inside_light(rng, field)
    z = float(rng.uniform(-0.4, -0.05))  # between the camera (z0 = -0.5) and the plane
    w = (float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.3, 0.3)), -1.0)
    steps = [{"type": "action", "name": "set_markers", "args": {"on": False}},
             {"type": "action", "name": "set_srgb", "args": {"on": False}},
             {"type": "screenshot", "name": "off.png"}, {"type": "close"}]
    rc, summary, err = run_view(display, tmp_path / "f.exr", steps, tmp_path,
                                f"--light={q},{r},{z}:0.7",
                                f"--directional={w[0]},{w[1]},{w[2]}:0.3",
                                "--width", str(WINDOW[0]), "--height", str(WINDOW[1]))
    assert rc == 0 and summary["gl_errors"] == 0, err
    assert summary["relight_path"] in ("gl", "numpy")
    print(f"[off-plane] drawn by the {summary['relight_path']} path")
    lights = [rif.PointLight((q, r, z), 0.7), rif.DirectionalLight(w, 0.3)]
    want = to_display(relight(field, lights).image, field.i_max)
    assert want.std() > 10, "the reference image is nearly flat: the test could not fail"
    assert_matches(image_region(shot(tmp_path, "off.png"), summary), want, "off-plane")


def test_every_grid_corner_is_reached_through_the_map_and_the_image(display, tmp_path):
    """The light grid reaches far past the image (a +-2 grid, a footprint of about +-0.4):
    drags through the panel's qr map and, zoomed out to the whole grid, through the image
    area put the light on every corner; ctrl+wheel zooms about the cursor; every panel
    tab fits the default 1140x640 window."""
    from rif.scenes.scene import load_scene
    from rif.scenes.truth import synthesize

    rng = fresh_rng("viewer-corners")
    scene = load_scene("lambert-sphere").with_resolution(32, 24)
    grid = rif.LightGrid.covering(scene.grid.q_range, scene.grid.r_range, 0.5)
    field = synthesize(scene, grid=grid)
    write_field(tmp_path / "f.exr", field)
    (qa, qb), (ra, rb) = grid.q_range, grid.r_range
    corners = {"tl": (qa, ra), "tr": (qb, ra), "br": (qb, rb), "bl": (qa, rb)}
    order = list(corners)
    rng.shuffle(order)
    window = (1140, 640)
    steps, start = [{"type": "wait", "frames": 1}], [0.0, 0.0]  # the map is drawn once
    for name in order:
        steps += [{"type": "drag", "space": "map", "from": start, "to": list(corners[name]),
                   "steps": 4}, {"type": "probe", "label": f"map-{name}"}]
        start = list(corners[name])
    steps += [{"type": "action", "name": "fit_grid"}, {"type": "wait", "frames": 2}]
    for name in order:
        steps += [{"type": "drag", "space": "plane", "from": start, "to": list(corners[name]),
                   "steps": 4}, {"type": "probe", "label": f"image-{name}"}]
        start = list(corners[name])
    lay = compute_layout(window, window, (32, 24))
    cursor = [float(rng.uniform(50, lay.panel_x - 50)), float(rng.uniform(50, 590))]
    notches = int(rng.integers(1, 6))
    steps += [{"type": "action", "name": "reset_view"},
              {"type": "scroll", "dy": notches, "x": cursor[0], "y": cursor[1], "mods": ["ctrl"]}]
    for tab in ("lights", "display", "error", "sampling"):
        steps += [{"type": "action", "name": "set_panel_tab", "args": {"tab": tab}},
                  {"type": "action", "name": "set_mode", "args": {"mode": "error"}},
                  {"type": "wait", "frames": 2}]
    steps.append({"type": "close"})
    rc, summary, err = run_view(display, tmp_path / "f.exr", steps, tmp_path, "--scene",
                                "lambert-sphere", "--width", "1140", "--height", "640")
    assert rc == 0 and summary["gl_errors"] == 0, err
    probes = {p["label"]: p["lights"][0]["position"] for p in summary["probes"]}
    map_pixel = 1.0 / summary["panel"]["map_frame"][2]  # ImGui floors the pointer
    for name, (q, r) in corners.items():
        np.testing.assert_allclose(probes[f"image-{name}"][:2], (q, r), atol=1e-9)
        np.testing.assert_allclose(probes[f"map-{name}"][:2], (q, r), atol=map_pixel + 1e-9)
    zoom = 2 ** (notches / 4)
    assert summary["state"]["view"][0] == pytest.approx(zoom)
    after = compute_layout(window, window, (32, 24), view=tuple(summary["state"]["view"]))
    assert summary["image_rect"] == list(after.image_rect)
    u0 = ((cursor[0] - lay.x) / lay.zoom, (cursor[1] - lay.y) / lay.zoom)
    u1 = ((cursor[0] - after.x) / after.zoom, (cursor[1] - after.y) / after.zoom)
    np.testing.assert_allclose(u1, u0, atol=1 / after.zoom + 1e-9)  # the corner is floored
    assert summary["panel"]["tabs_fit"] == {"lights": True, "display": True, "error": True,
                                            "sampling": True}, summary["panel"]
