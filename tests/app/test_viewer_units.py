"""The viewer's pure parts, no window: layout, the drag mapping, state actions, scripts.

The windowed behaviour (screenshots, drags, soak, resize, minimise, close) is in
tests/test_viewer.py under Xvfb.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import rif
from app.cli import main
from app.viewer import script as scripting
from app.viewer.display import coverage_classes, error_colour
from app.viewer.mapping import (compute_layout, direction_under, edge_marker, grid_view,
                                light_pixel, plane_point, zoom_about)
from app.viewer.state import (AUTO_PERCENTILE, AUTO_TARGET, ActionError, LightState, ViewerState,
                              auto_exposure_stops)
from tests.helpers import fresh_rng, random_field

# float64 ray algebra on unit-scale numbers: a projection followed by its inverse
# agrees to ~1e-15 relative; 1e-9 leaves room for ill-conditioned grazing rays.
ROUND_TRIP = 1e-9


def _rotation(rng, max_angle: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    a = rng.uniform(-max_angle, max_angle)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * k @ k


def _camera(rng) -> rif.Camera:
    w, h = int(rng.integers(20, 200)), int(rng.integers(20, 200))
    base = rif.Camera.looking_down_z(w, h, rng.uniform(20, 80), -rng.uniform(0.1, 3.0),
                                     tuple(rng.uniform(-0.5, 0.5, 2)))
    return rif.Camera(base.K, _rotation(rng, 0.3), base.C, w, h)


def test_plane_point_inverts_the_projection_of_plane_points():
    rng = fresh_rng("plane-point")
    for _ in range(50):
        cam = _camera(rng)  # tilt <= 0.3 rad, half fov <= 40 deg: every ray has d_z > 0
        z = float(rng.choice([0.0, rng.uniform(cam.C[2] + 0.05, 1.0)]))
        u, v = rng.uniform(-0.5, cam.width - 0.5), rng.uniform(-0.5, cam.height - 0.5)
        qr = plane_point(cam, u, v, z)
        assert qr is not None, (u, v, z)
        back = cam.project(np.array([*qr, z]))  # rif.Camera's own projection
        assert np.allclose(back, (u, v), rtol=0, atol=ROUND_TRIP * max(cam.width, 100)), (
            back, (u, v))


def test_plane_point_is_refused_on_or_behind_the_camera_plane():
    cam = rif.Camera.looking_down_z(64, 48, 50.0, -0.5)
    assert plane_point(cam, 10.0, 10.0, z=-0.5) is None  # the camera lies on z = -0.5
    assert plane_point(cam, 10.0, 10.0, z=-1.0) is None  # behind the camera
    on_plane = rif.Camera.looking_down_z(64, 48, 50.0, 0.0)
    assert plane_point(on_plane, 10.0, 10.0, z=0.0) is None


def test_directional_drag_points_back_along_the_ray_and_its_marker_is_under_the_cursor():
    rng = fresh_rng("directional")
    cam = _camera(rng)
    u, v = rng.uniform(0, cam.width - 1), rng.uniform(0, cam.height - 1)
    w = direction_under(cam, u, v)
    ray = cam.R @ np.linalg.solve(cam.K, [u, v, 1.0])
    assert np.allclose(w, -ray / np.linalg.norm(ray), atol=ROUND_TRIP)
    at = light_pixel(cam, LightState("directional", direction=list(w)))
    assert np.allclose(at, (u, v), atol=1e-7)


def test_layout_integer_zoom_and_window_image_round_trip():
    rng = fresh_rng("layout")
    w, h = int(rng.integers(16, 120)), int(rng.integers(16, 120))
    size = (int(rng.integers(500, 1400)), int(rng.integers(300, 900)))
    scale = float(rng.choice([1.0, 2.0]))
    lay = compute_layout(size, (int(size[0] * scale), int(size[1] * scale)), (w, h))
    x, y, rw, rh = lay.image_rect
    assert lay.zoom == int(lay.zoom) >= 1 and rw == w * lay.zoom and rh == h * lay.zoom
    assert x + rw <= lay.panel_x and y + rh <= size[1] * scale
    u, v = rng.uniform(-0.5, w - 0.5), rng.uniform(-0.5, h - 0.5)
    assert np.allclose(lay.window_to_image(*lay.image_to_window(u, v)), (u, v), atol=1e-12)
    # pixel (0, 0)'s block starts at the rectangle's corner; its centre is half a zoom in
    cx, cy = lay.image_to_window(0, 0)
    assert np.allclose((cx * scale, cy * scale), (x + lay.zoom / 2, y + lay.zoom / 2))
    assert lay.viewport() == (x, int(size[1] * scale) - (y + rh), rw, rh)


def test_layout_of_a_window_smaller_than_the_field_shrinks_it():
    lay = compute_layout((500, 200), (500, 200), (400, 300))
    assert 0 < lay.zoom < 1 and lay.image_rect[3] <= 200


def test_state_actions_check_their_values_and_count_changes():
    rng = fresh_rng("state")
    field = random_field(rng, depth=False)
    s = ViewerState(field)
    s.add_light()
    assert s.lights[0].position == [*s.grid_centre(), 0.0]
    v = s.version
    s.move_light(0.1, 0.2)
    assert s.version == v + 1 and s.lights[0].position == [0.1, 0.2, 0.0]
    bad = [("set_light", {"kind": "spot"}), ("set_light", {"direction": [0, 0, 1]}),
           ("set_light", {"colour": [1, -1, 0]}), ("set_light", {"intensity": -1}),
           ("select_light", {"index": 3}), ("set_mode", {"mode": "truth"}),
           ("set_mode", {"mode": "depth"}), ("move_light_z", {"dz": 0.5}),
           ("set_light", {"kind": "directional"}), ("set_i_max", {"value": 0}),
           ("nonsense", {}), ("move_light", {"q": 1})]
    for name, args in bad:
        before = [x.as_dict() for x in s.lights]
        with pytest.raises(ActionError):
            s.apply(name, args)
        assert [x.as_dict() for x in s.lights] == before, (name, "changed a light")
    with pytest.raises(ActionError):
        s.add_light(kind="spot")
    assert len(s.lights) == 1 and s.selected == 0
    s.add_light(position=[0, 0, 0], colour=[1, 0.5, 0.25], intensity=2)
    assert s.selected == 1
    np.testing.assert_allclose(s.rif_lights()[1].intensity, [2, 1, 0.5])
    s.remove_light()
    assert len(s.lights) == 1 and s.selected == 0


def test_off_plane_and_directional_lights_need_depth():
    rng = fresh_rng("state-depth")
    s = ViewerState(random_field(rng, depth=True))
    s.add_light()
    s.move_light_z(-0.3)
    assert s.lights[0].position[2] == pytest.approx(-0.3)
    s.set_light(kind="directional", direction=[0.1, 0.2, -1])
    assert isinstance(s.rif_lights()[0], rif.DirectionalLight)


def test_error_colour_is_green_up_to_the_tolerance_then_orange_to_red():
    tol = 16.0
    c = error_colour(np.array([0.0, tol, tol * 1.0001, 4 * tol, 10 * tol]), tol)
    assert np.allclose(c[0], 0.05) and np.allclose(c[1], (0.10, 0.80, 0.20))
    assert np.allclose(c[2], (1.0, 0.65, 0.0), atol=1e-3)
    assert np.allclose(c[3], (1.0, 0.0, 0.0)) and np.allclose(c[4], (1.0, 0.0, 0.0))


def test_script_frames_are_counted_per_step():
    steps = [{"type": "move", "x": 1, "y": 2}, {"type": "drag", "from": [0, 0], "to": [10, 0],
                                                  "steps": 5},
             {"type": "wait", "frames": 7},
             {"type": "repeat", "count": 3, "steps": [{"type": "key", "key": "TAB"},
                                                      {"type": "click", "x": 3, "y": 4}]}]
    scripting.check_steps(steps, "test")
    frames = list(scripting.frames(steps))
    assert len(frames) == 1 + (5 + 2) + 7 + 3 * (1 + 2)
    drag = frames[1:8]
    assert drag[0][-1][:3] == ("button", 0, True) and drag[-1][0][:3] == ("button", 0, False)
    assert [f[0][1] for f in drag[1:6]] == [2.0, 4.0, 6.0, 8.0, 10.0]


@pytest.mark.parametrize("step, words", [
    ({"type": "jump"}, "type"), ({"type": "move", "x": 1}, "missing"),
    ({"type": "move", "x": 1, "y": 2, "z": 3}, "unknown keys"),
    ({"type": "key", "key": "NOPE"}, "unknown key"),
    ({"type": "action", "name": "explode"}, "unknown action"),
    ({"type": "wait", "frames": -1}, "frames"),
    ({"type": "screenshot", "name": "../x.png"}, "plain file name"),
    ({"type": "drag", "from": [0], "to": [1, 1]}, "[x, y]"),
])
def test_bad_scripts_are_refused_with_the_step_named(step, words, tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"steps": [{"type": "wait", "frames": 1}, step]}))
    with pytest.raises(scripting.ScriptError, match="step 1") as info:
        scripting.load_script(path)
    assert words in str(info.value)
    # through the CLI: exit 2, one line, before any window opens
    assert main(["view", "missing.exr", "--script", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_screenshots_without_a_folder_are_refused(tmp_path, capsys):
    rng = fresh_rng("no-dir")
    from rif.io.fieldfile import write_field

    write_field(tmp_path / "f.exr", random_field(rng))
    (tmp_path / "s.json").write_text(json.dumps([{"type": "screenshot"}]))
    assert main(["view", str(tmp_path / "f.exr"), "--script", str(tmp_path / "s.json")]) == 2
    assert "--screenshot-dir" in capsys.readouterr().err


def test_headless_commands_never_import_glfw_or_imgui():
    code = ("import sys; from app.cli import build_parser; build_parser(); "
            "import app.commands.view; "
            "print(sorted(m for m in ('glfw', 'imgui_bundle') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.strip() == "[]", out.stdout


# --------------------------------------------------------------------------- view: zoom, pan, reach
def _field_pixel(lay, x, y):
    """Independent of Layout.window_to_image: the field pixel block coordinate under a
    window point, from the layout's image rectangle and zoom (fb scale 1)."""
    return ((x - lay.x) / lay.zoom, (y - lay.y) / lay.zoom)


def test_zoom_about_keeps_the_point_under_the_cursor():
    rng = fresh_rng("zoom-about")
    size, image = (int(rng.integers(600, 1400)), int(rng.integers(400, 900))), (
        int(rng.integers(20, 200)), int(rng.integers(20, 200)))
    view = (float(rng.uniform(0.2, 4)), float(rng.uniform(-30, 30)), float(rng.uniform(-30, 30)))
    lay = compute_layout(size, size, image, view=view)
    x, y = rng.uniform(0, lay.panel_x), rng.uniform(0, size[1])
    factor = float(2 ** rng.uniform(-2, 2))
    new_view = zoom_about(lay, view, factor, x, y)
    assert new_view[0] == pytest.approx(view[0] * factor)
    after = compute_layout(size, size, image, view=new_view)
    assert after.zoom == pytest.approx(lay.zoom * factor)
    # the layout floors its corner to whole framebuffer pixels: within one pixel
    np.testing.assert_allclose(_field_pixel(after, x, y), _field_pixel(lay, x, y),
                               atol=1.0 / after.zoom + 1e-9)


def test_grid_view_brings_every_grid_corner_under_the_image_area():
    rng = fresh_rng("grid-view")
    field = random_field(rng, nq=6, nr=5, w=int(rng.integers(20, 60)), h=int(rng.integers(20, 60)))
    size = (int(rng.integers(700, 1300)), int(rng.integers(450, 800)))
    lay = compute_layout(size, size, field.shape[1::-1])
    view = grid_view(field.camera, field.grid, lay)
    fitted = compute_layout(size, size, field.shape[1::-1], view=view)
    K = field.camera.K
    for q in field.grid.q_range:
        for r in field.grid.r_range:
            p = np.array([q, r, 0.0]) - field.camera.C  # R = I: camera frame = world frame
            u, v = K[0, 0] * p[0] / p[2] + K[0, 2], K[1, 1] * p[1] / p[2] + K[1, 2]
            x, y = fitted.image_to_window(u, v)
            assert fitted.over_area(x, y), (q, r, x, y)


def test_edge_marker_sits_on_the_border_pointing_at_the_light():
    rng = fresh_rng("edge-marker")
    lay = compute_layout((1000, 600), (1000, 600), (100, 80))
    inset = 14.0
    for _ in range(20):
        angle = rng.uniform(0, 2 * math.pi)
        far = (330 + 2000 * math.cos(angle), 300 + 2000 * math.sin(angle))
        (x, y), (dx, dy) = edge_marker(lay, far, inset)
        on_border = min(abs(x - inset), abs(x - (lay.panel_x - inset)), abs(y - inset),
                        abs(y - (600 - inset)))
        assert on_border < 1e-9 and inset - 1e-9 <= x <= lay.panel_x - inset + 1e-9
        to = np.subtract(far, (x, y))
        assert np.dot(to / np.linalg.norm(to), (dx, dy)) > 1 - 1e-12
    assert edge_marker(lay, (100.0, 100.0), inset) is None


def test_auto_exposure_puts_the_percentile_at_the_target():
    rng = fresh_rng("auto-exposure")
    image = rng.random((30, 40, 3)) ** 3 * rng.uniform(0.01, 10)
    covered = rng.random((30, 40)) > 0.3
    i_max = float(rng.uniform(0.1, 2))
    stops = auto_exposure_stops(image, i_max, covered)
    level = np.percentile(image.max(axis=-1)[covered], AUTO_PERCENTILE)
    assert level * 2 ** stops / i_max == pytest.approx(AUTO_TARGET, rel=1e-9)
    assert auto_exposure_stops(np.zeros((4, 4, 1)), 1.0) == 0.0


def test_view_and_nudge_actions():
    rng = fresh_rng("view-actions")
    s = ViewerState(random_field(rng))
    s.add_light()
    q, r, _ = s.lights[0].position
    s.nudge_light(dq=2, dr=-0.5)
    np.testing.assert_allclose(s.lights[0].position, [q + 2 * s.step(), r - 0.5 * s.step(), 0])
    s.set_view(2.0, [3.0, -1.0])
    assert s.view == (2.0, 3.0, -1.0)
    for bad in ({"zoom": 0}, {"zoom": 1e6}, {"pan": [1]}, {"pan": "x"}):
        with pytest.raises(ActionError):
            s.apply("set_view", bad)
    assert s.view == (2.0, 3.0, -1.0)
    s.reset_view()
    assert s.view == (1.0, 0.0, 0.0) and s.srgb, "sRGB is the viewer's default"
    with pytest.raises(ActionError):
        s.set_panel_tab("nope")


def test_coverage_classes_mark_the_outside_and_the_unlit():
    rng = fresh_rng("coverage-classes")
    field = random_field(rng, depth=True, mask=True)
    g = field.grid
    seen = field.mask
    outside = rif.PointLight((g.q_range[1] + 1.0, g.r_range[0], 0.0))
    np.testing.assert_array_equal(coverage_classes(field, [outside], "clamp"),
                                  np.where(seen, 2, 0))
    inside = rif.PointLight((*(0.5 * (a + b) for a, b in (g.q_range, g.r_range)), 0.0))
    np.testing.assert_array_equal(coverage_classes(field, [inside], "clamp"), np.where(seen, 1, 0))
    # A light in front of the plane at z_L: pixels whose surface point is nearer the plane
    # (z_A <= z_L) are unlit. Surface z from the depth along each ray, independently.
    cam = field.camera
    d = np.linalg.solve(cam.K, np.stack([*np.meshgrid(np.arange(cam.width), np.arange(cam.height)),
                                         np.ones((cam.height, cam.width))], -1)[..., None])[..., 0]
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    z = cam.C[2] + np.where(seen, field.depth, 0) * d[..., 2]
    z_l = float(np.median(z[seen]))
    front = rif.PointLight((inside.position[0], inside.position[1], z_l))
    classes = coverage_classes(field, [front], "clamp")
    assert np.all(classes[seen & (z <= z_l)] == 3) and np.all(classes[~seen] == 0)
    assert np.all(classes[seen & (z > z_l)] != 3)


def test_depth_mode_layers_are_those_of_relight_layers_auto(tmp_path, capsys):
    """One rule for both: the viewer's depth mode shows the layer count that
    ``rif relight --layers auto`` reports for the same field."""
    from app.commands.view import _layers
    from rif.io.fieldfile import read_field, write_field
    from rif.scenes.scene import load_scene
    from rif.scenes.truth import synthesize

    scene = load_scene("lambert-sphere").with_resolution(48, 36)  # 2 auto layers
    grid = rif.LightGrid.covering(scene.grid.q_range, scene.grid.r_range, 0.5)
    write_field(tmp_path / "f.exr", synthesize(scene, grid=grid))
    assert main(["relight", str(tmp_path / "f.exr"), "--light", "0.2,0.1,-0.9", "--layers",
                 "auto", "--backend", "numpy", "-o", str(tmp_path / "r.exr"), "--json"]) == 0
    relit = json.loads(capsys.readouterr().out)
    viewer = _layers(read_field(tmp_path / "f.exr"))
    assert relit["layers"]["layers"] == viewer.count > 1
    assert relit["layers"]["pixels_per_layer"] == np.bincount(
        viewer.index[viewer.valid], minlength=viewer.count).tolist()
