"""The control panel (Dear ImGui): lights, qr map, display, error, sampling, timing.

A fixed column on the right of the window: a header, the qr map (always shown) and
one of four tabs (lights, display, error, sampling), so each fits a 640-unit-high
window. Every widget changes the state through an action of
``app.viewer.state.ViewerState`` (the names a script uses); a refused change shows its
message under the header instead of being applied. The qr map draws the grid's
extent, its sample points, the image's footprint on the plane and every light with
ImGui's draw list; pressing on a light grabs it and dragging moves it over the
plane directly, anywhere on the grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field

import numpy as np
from imgui_bundle import imgui

from rif.core.directional import coords_direction, direction_coords
from rif.core.metrics import ErrorStats

from .display import COVERAGE_CLASSES, colour_map, error_colour
from .mapping import PANEL_WIDTH, Layout, plane_point
from .state import (DISPLAY_MODES, EXPOSURE_RANGE, LIGHT_KINDS, PANEL_TABS, POLICIES,
                    VIEW_ZOOM_RANGE, ActionError, ViewerState)

MAP_MARGIN = 0.12  # the qr map shows the grid's extent plus this fraction on each side
MAP_REACH = 2.0  # lights up to this many grid spans beyond the grid widen the map
MAX_DOTS = 2500  # sample points drawn one by one (when >= MIN_DOT_GAP apart); else lines
MIN_DOT_GAP = 5.0  # window units between two drawn sample dots
MAX_LINES = 64
MAP_MAX_HEIGHT = 190.0  # window units; the map keeps the grid's aspect within it
MAP_PICK = 12.0  # window units around a light's dot in the map that grab it
LABEL_WIDTH = 110.0  # window units kept right of each widget for its label
LEGEND_HEIGHT = 12.0
WARN = imgui.ImVec4(1.0, 0.55, 0.2, 1.0)
DIM = imgui.ImVec4(0.65, 0.65, 0.65, 1.0)


@dataclass
class PanelInfo:
    """What the panel reports besides the state (filled by the frame loop)."""

    renderer: str = ""
    path: str = ""
    note: str = ""
    frame_ms: float = 0.0
    fps: float = 0.0
    stats: ErrorStats | None = None
    bound: dict | None = None
    bound_note: str = ""
    layers: int = 0  # depth layers the depth mode shows (0: plain depth)
    depth_range: tuple[float, float] | None = None
    coverage: list[int] | None = None  # pixels per COVERAGE_CLASSES entry
    sampling_warning: str = ""  # what the field's file says about its sampling
    content_height: float = 0.0  # window units the panel's content took, last frame
    tabs_fit: dict = dc_field(default_factory=dict)  # tab -> content fitted the window
    map_frame: tuple | None = None  # (x, y, scale, q0, r0, width, height) of the qr map

    def map_to_window(self, q: float, r: float) -> tuple[float, float] | None:
        """Where the last frame's qr map drew the qr point ``(q, r)`` (window units), or
        None when it lies off the map."""
        if self.map_frame is None:
            return None
        x, y, scale, q0, r0, w, h = self.map_frame
        at = (x + (q - q0) * scale, y + (r - r0) * scale)
        inside = x - 0.5 <= at[0] <= x + w + 0.5 and y - 0.5 <= at[1] <= y + h + 0.5
        return at if inside else None


def col32(rgb) -> int:
    """An ImGui colour of ``rgb`` in [0, 1] (clipped), opaque."""
    return imgui.IM_COL32(*(int(255 * min(1.0, max(0.0, float(x)))) for x in rgb), 255)


def _act(state: ViewerState, fn, *args, **kwargs) -> None:
    try:
        fn(*args, **kwargs)
        state.message = ""
    except ActionError as exc:
        state.message = str(exc)


def draw_panel(state: ViewerState, info: PanelInfo, layout: Layout) -> None:
    """Build this frame's panel (between ``imgui.new_frame`` and ``imgui.render``): the
    header, the qr map (always shown) and one tab of widgets."""
    _, wh = imgui.get_io().display_size
    imgui.set_next_window_pos(imgui.ImVec2(layout.panel_x / layout.fb_scale[0], 0))
    imgui.set_next_window_size(imgui.ImVec2(PANEL_WIDTH, wh))
    flags = (imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize
             | imgui.WindowFlags_.no_collapse | imgui.WindowFlags_.no_saved_settings
             | imgui.WindowFlags_.no_title_bar)
    imgui.begin("rif view", None, flags)
    imgui.push_item_width(-LABEL_WIDTH)
    _header(state, info)
    if state.message:
        _wrapped(WARN, state.message)
    _qr_map(state, info)
    _tabs(state)
    tabs = {"lights": _lights, "display": lambda s: _display(s, info),
            "error": lambda s: _errors(s, info), "sampling": lambda s: _sampling(s, info)}
    tabs[state.panel_tab](state)
    imgui.pop_item_width()
    info.content_height = imgui.get_cursor_pos().y
    info.tabs_fit[state.panel_tab] = info.content_height <= wh
    imgui.end()


def _tabs(state: ViewerState) -> None:
    imgui.separator()
    for k, tab in enumerate(PANEL_TABS):
        if k:
            imgui.same_line()
        active = state.panel_tab == tab
        if active:
            imgui.push_style_color(imgui.Col_.button, imgui.get_style_color_vec4(
                imgui.Col_.button_active))
        if imgui.button(tab.capitalize()):
            _act(state, state.set_panel_tab, tab)
        if active:
            imgui.pop_style_color()
    imgui.separator()


def _header(state: ViewerState, info: PanelInfo) -> None:
    f = state.field
    h, w, c = f.shape
    imgui.text(f"{w}x{h} px, {c} ch, {f.grid.nq}x{f.grid.nr} lights")
    imgui.text_colored(DIM, f"{info.frame_ms:5.1f} ms ({info.fps:4.0f} fps), {info.path}, "
                            f"{info.renderer.split(' (')[0]}")
    if info.note:
        _wrapped(WARN, info.note)


def _wrapped(colour, text: str) -> None:
    imgui.push_text_wrap_pos(0.0)
    imgui.text_colored(colour, text)
    imgui.pop_text_wrap_pos()


def _lights(state: ViewerState) -> None:
    for k, light in enumerate(state.lights):
        q, r, z = light.position
        where = f"({q:.3f}, {r:.3f}, {z:.3f})" if light.kind == "point" else \
            "dir ({:.2f}, {:.2f}, {:.2f})".format(*light.direction)
        clicked, _ = imgui.selectable(f"{k}: {light.kind} {where}##light{k}", k == state.selected)
        if clicked:
            _act(state, state.select_light, k)
    if imgui.button("Add point"):
        _act(state, state.add_light, "point")
    imgui.same_line()
    if imgui.button("Add directional"):
        _act(state, state.add_light, "directional")
    imgui.same_line()
    if imgui.button("Remove") and state.lights:
        _act(state, state.remove_light)
    light = state.selected_light()
    if light is None:
        return
    changed, kind = imgui.combo("kind", LIGHT_KINDS.index(light.kind), list(LIGHT_KINDS))
    if changed:
        _act(state, state.set_light, None, kind=LIGHT_KINDS[kind])
    step = state.step() / 10
    if light.kind == "point":
        changed, pos = imgui.drag_float3("q, r, z", light.position, step, 0.0, 0.0, "%.4f")
        if changed:
            _act(state, state.set_light, None, position=pos)
    else:
        changed, d = imgui.drag_float3("direction", light.direction, 0.005, -1.0, 1.0, "%.3f")
        if changed:
            d[2] = min(d[2], -1e-3)
            _act(state, state.set_light, None, direction=d)
    if state.field.shape[2] == 3:
        changed, col = imgui.color_edit3("colour", light.colour)
        if changed:
            _act(state, state.set_light, None, colour=col)
    changed, power = imgui.drag_float("intensity", light.intensity, 0.01, 0.0, 1e6, "%.3f")
    if changed:
        _act(state, state.set_light, None, intensity=max(0.0, power))
    _wrapped(DIM, "drag on the image or the map; arrows nudge one grid step (shift: 1/10), "
                  "PageUp/Down and the wheel move z")


def map_extent(state: ViewerState) -> tuple[tuple[float, float], tuple[float, float]]:
    """The qr rectangle ``((q_lo, r_lo), (q_hi, r_hi))`` the map shows: the grid plus
    ``MAP_MARGIN`` on each side, widened (by the margin again) to hold a point light
    outside that, up to ``MAP_REACH`` grid spans beyond the grid (a light farther out
    sits on the map's edge). A light within the margin leaves the map as it is, so a
    drag near the grid's edge does not rescale the map under the pointer."""
    (qa, qb), (ra, rb) = state.field.grid.q_range, state.field.grid.r_range
    sq, sr = max(qb - qa, 1e-9), max(rb - ra, 1e-9)
    mq, mr = MAP_MARGIN * sq, MAP_MARGIN * sr
    lo, hi = [qa - mq, ra - mr], [qb + mq, rb + mr]
    for light in state.lights:
        if light.kind == "point":
            q = min(max(light.position[0], qa - MAP_REACH * sq), qb + MAP_REACH * sq)
            r = min(max(light.position[1], ra - MAP_REACH * sr), rb + MAP_REACH * sr)
            if not (lo[0] <= q <= hi[0] and lo[1] <= r <= hi[1]):
                lo = [min(lo[0], q - mq), min(lo[1], r - mr)]
                hi = [max(hi[0], q + mq), max(hi[1], r + mr)]
    return (lo[0], lo[1]), (hi[0], hi[1])


def _qr_map(state: ViewerState, info: PanelInfo) -> None:
    """The qr plane: grid extent, samples, the image's footprint, every light; a press
    grabs the light under it (else the selected one) and a drag moves it."""
    (q0, r0), (q1, r1) = map_extent(state)
    width = imgui.get_content_region_avail().x
    scale = min(width / (q1 - q0), MAP_MAX_HEIGHT / (r1 - r0))
    height = (r1 - r0) * scale
    origin = imgui.get_cursor_screen_pos()
    pad = 0.5 * (width - (q1 - q0) * scale)

    def to_px(q, r):
        return imgui.ImVec2(origin.x + pad + (q - q0) * scale, origin.y + (r - r0) * scale)

    imgui.invisible_button("qrmap", imgui.ImVec2(width, height))
    info.map_frame = (origin.x + pad, origin.y, scale, q0, r0, width - 2 * pad, height)
    m = imgui.get_io().mouse_pos
    if imgui.is_item_activated():
        _map_pick(state, m, to_px, scale)
    light = state.selected_light()
    on_grid = state.field.light_kind == "directional"  # the map is of (u, v) then
    if imgui.is_item_active() and light is not None:
        q, r = q0 + (m.x - origin.x - pad) / scale, r0 + (m.y - origin.y) / scale
        if on_grid and light.kind == "directional":
            _act(state, state.set_light, None, direction=list(coords_direction(q, r)))
        elif not on_grid and light.kind == "point":
            _act(state, state.move_light, q, r)
        else:
            state.message = ("on a directional field the map moves directional lights" if on_grid
                             else "the map moves point lights; drag a directional one on the image")
    _map_draw(state, origin, width, height, to_px, scale)
    g = state.field.grid
    a, b = ("u", "v") if on_grid else ("q", "r")
    imgui.text_colored(DIM, f"{a} [{g.q_range[0]:g}, {g.q_range[1]:g}] right, {b} "
                            f"[{g.r_range[0]:g}, {g.r_range[1]:g}] down" +
                            ("" if on_grid else "; box: the image"))


def _map_position(state: ViewerState, item, to_px, scale: float):
    """Where the map draws a light (None: it has no place on this map)."""
    g = state.field.grid
    if state.field.light_kind == "directional":  # a (u, v) map: directional lights only
        return to_px(*direction_coords(item.direction)) if item.kind == "directional" else None
    if item.kind == "point":
        return to_px(*item.position[:2])
    centre = to_px(*state.grid_centre())  # the direction's footprint, half a grid-width out
    w = np.asarray(item.direction)
    reach = 0.5 * (g.q_range[1] - g.q_range[0]) / max(1e-3, -w[2])
    return imgui.ImVec2(centre.x + w[0] * reach * scale, centre.y + w[1] * reach * scale)


def _map_pick(state: ViewerState, mouse, to_px, scale: float) -> None:
    best, best_d = None, MAP_PICK
    for k, item in enumerate(state.lights):
        p = _map_position(state, item, to_px, scale)
        if p is not None:
            d = ((p.x - mouse.x) ** 2 + (p.y - mouse.y) ** 2) ** 0.5
            if d <= best_d:
                best, best_d = k, d
    if best is not None:
        _act(state, state.select_light, best)


def _map_draw(state: ViewerState, origin, width, height, to_px, scale) -> None:
    dl = imgui.get_window_draw_list()
    g = state.field.grid
    dl.push_clip_rect(origin, imgui.ImVec2(origin.x + width, origin.y + height), True)
    dl.add_rect_filled(origin, imgui.ImVec2(origin.x + width, origin.y + height),
                       imgui.IM_COL32(22, 22, 28, 255))
    dl.add_rect(to_px(g.q_range[0], g.r_range[0]), to_px(g.q_range[1], g.r_range[1]),
                imgui.IM_COL32(170, 170, 185, 255), 0.0, 1.5)
    grey = imgui.IM_COL32(135, 135, 150, 255)
    if g.count <= MAX_DOTS and min(g.dq, g.dr) * scale >= MIN_DOT_GAP:
        for q in g.q:
            for r in g.r:
                dl.add_circle_filled(to_px(q, r), 1.6, grey, 6)
    else:
        for q in g.q[:: max(1, g.nq // MAX_LINES)]:
            dl.add_line(to_px(q, g.r_range[0]), to_px(q, g.r_range[1]), grey)
        for r in g.r[:: max(1, g.nr // MAX_LINES)]:
            dl.add_line(to_px(g.q_range[0], r), to_px(g.q_range[1], r), grey)
    footprint = [] if state.field.light_kind == "directional" else _image_footprint(state)
    if footprint:
        pts = [to_px(*p) for p in footprint]
        for a, b in zip(pts, pts[1:] + pts[:1], strict=True):
            dl.add_line(a, b, imgui.IM_COL32(90, 200, 255, 255), 1.5)
    centre = to_px(*state.grid_centre())
    for k, item in enumerate(state.lights):
        col = col32(item.colour)
        at = _map_position(state, item, to_px, scale)
        if at is None:
            continue  # a point light has no place on a (u, v) map
        if item.kind == "directional" and state.field.light_kind != "directional":
            dl.add_line(centre, at, col, 1.5)
        dl.add_circle_filled(at, 6.0, col)
        dl.add_circle(at, 6.0, imgui.IM_COL32(0, 0, 0, 255), 0, 1.0)
        if k == state.selected:
            dl.add_circle(at, 9.5, imgui.IM_COL32(255, 255, 255, 255), 0, 2.0)
        label = f"{k}" if item.kind != "point" or item.position[2] == 0 else \
            f"{k}: z={item.position[2]:.2f}"
        dl.add_text(imgui.ImVec2(at.x + 9, at.y - 16), col, label)
    dl.pop_clip_rect()


def _image_footprint(state: ViewerState) -> list[tuple[float, float]]:
    """The qr points the image's corners see on the plane z = 0 (empty if some corner's
    ray does not meet it in front of the camera)."""
    h, w, _ = state.field.shape
    cam = state.field.camera
    corners = [(-0.5, -0.5), (w - 0.5, -0.5), (w - 0.5, h - 0.5), (-0.5, h - 0.5)]
    points = [plane_point(cam, u, v, 0.0) for u, v in corners]
    return [] if any(p is None for p in points) else points


def _legend_bar(colours: np.ndarray, left: str, right: str) -> None:
    """A colour bar (``colours`` float ``(N, 3)`` left to right) with its end labels."""
    dl = imgui.get_window_draw_list()
    width = imgui.get_content_region_avail().x
    o = imgui.get_cursor_screen_pos()
    n = len(colours)
    for k, c in enumerate(colours):
        col = col32(c)
        dl.add_rect_filled(imgui.ImVec2(o.x + width * k / n, o.y),
                           imgui.ImVec2(o.x + width * (k + 1) / n + 0.5, o.y + LEGEND_HEIGHT), col)
    imgui.dummy(imgui.ImVec2(width, LEGEND_HEIGHT))
    imgui.text_colored(DIM, left)
    imgui.same_line(max(0.0, width - imgui.calc_text_size(right).x))
    imgui.text_colored(DIM, right)


def _swatch(colour, text: str) -> None:
    dl = imgui.get_window_draw_list()
    o = imgui.get_cursor_screen_pos()
    col = col32(colour)
    dl.add_rect_filled(imgui.ImVec2(o.x, o.y + 2), imgui.ImVec2(o.x + 12, o.y + 14), col)
    dl.add_rect(imgui.ImVec2(o.x, o.y + 2), imgui.ImVec2(o.x + 12, o.y + 14),
                imgui.IM_COL32(150, 150, 160, 255))
    imgui.dummy(imgui.ImVec2(16, 14))
    imgui.same_line()
    imgui.text(text)


def _legend(state: ViewerState, info: PanelInfo) -> None:
    """The current mode's colour legend (error, coverage, depth)."""
    if state.mode == "error":
        t = np.linspace(0, 5, 60)
        _legend_bar(error_colour(t * state.tolerance, 1.0 * state.tolerance), "0",
                    f"tolerance {state.tolerance:g} at 1/5, red at 4x")
    elif state.mode == "coverage":
        counts = info.coverage or [0] * len(COVERAGE_CLASSES)
        for (name, colour), n in zip(COVERAGE_CLASSES, counts, strict=True):
            _swatch(colour, f"{name}: {n} px")
    elif state.mode == "depth":
        lo, hi = info.depth_range or (0.0, 0.0)
        _legend_bar(colour_map(np.linspace(1, 0, 60)), f"near {lo:.3g}", f"far {hi:.3g}")
        if info.layers:
            _wrapped(DIM, f"distance along each ray; {info.layers} depth layer(s) of rif relight "
                          "--layers auto (odd layers darker)")
        else:
            imgui.text_colored(DIM, "distance along each ray (no depth layers)")


def _display(state: ViewerState, info: PanelInfo) -> None:
    for k, mode in enumerate(DISPLAY_MODES):
        available = (mode not in ("truth", "error") or state.has_truth) and \
            (mode != "depth" or state.field.depth is not None)
        imgui.begin_disabled(not available)
        if imgui.radio_button(mode, state.mode == mode):
            _act(state, state.set_mode, mode)
        imgui.end_disabled()
        if k not in (2, len(DISPLAY_MODES) - 1):  # two rows fit the column
            imgui.same_line()
    _legend(state, info)
    _drag_row(state, "##exposure", state.exposure, (0.02, *EXPOSURE_RANGE), "%+.2f stops",
              state.set_exposure, [("auto", state.auto_exposure)],
              imgui.get_content_region_avail().x - LABEL_WIDTH - 50)
    imgui.same_line()
    imgui.text("exposure")
    changed, i_max = imgui.input_float("I_max", state.i_max, 0.0, 0.0, "%.5g")
    if changed and i_max > 0:
        _act(state, state.set_i_max, i_max)
    changed, srgb = imgui.checkbox("sRGB", state.srgb)
    if changed:
        _act(state, state.set_srgb, srgb)
    imgui.same_line()
    changed, markers = imgui.checkbox("markers", state.markers)
    if changed:
        _act(state, state.set_markers, markers)
    imgui.same_line()
    imgui.set_next_item_width(70)
    changed, k = imgui.combo("outside grid", POLICIES.index(state.policy), list(POLICIES))
    if changed:
        _act(state, state.set_policy, POLICIES[k])
    _view_controls(state)


def _drag_row(state: ViewerState, label: str, value: float, speed_range: tuple, fmt: str,
              set_value, buttons: list, width: float) -> None:
    """A drag widget (no slider grab over its text) and buttons on one line."""
    imgui.set_next_item_width(width)
    changed, v = imgui.drag_float(label, value, *speed_range, fmt)
    if changed:
        _act(state, set_value, v)
    for text, action in buttons:
        imgui.same_line()
        if imgui.button(text):
            _act(state, action)


def _view_controls(state: ViewerState) -> None:
    _drag_row(state, "##zoom", state.view[0], (0.01, *VIEW_ZOOM_RANGE), "zoom %.2fx",
              state.set_view, [("1:1", state.reset_view), ("fit grid", state.fit_grid)], 90)
    imgui.same_line()
    changed, smooth = imgui.checkbox("smooth", state.smooth)
    if changed:
        _act(state, state.set_smooth, smooth)


def _errors(state: ViewerState, info: PanelInfo) -> None:
    changed, tol = imgui.slider_float("tolerance", state.tolerance, 1.0, 64.0, "%.1f grey")
    if changed:
        _act(state, state.set_tolerance, tol)
    s = info.stats
    if s is None or state.mode not in ("truth", "error"):
        imgui.text_colored(DIM, "shown in the truth and error modes")
        return
    imgui.text(f"max {s.max:.2f}  p99 {s.p99:.2f}  mean {s.mean:.3f} grey")
    over = f"{100 * s.over_fraction:.2f}% of {s.pixels} px over {s.tolerance:g}"
    (imgui.text_colored(WARN, over) if s.over_fraction > 0 else imgui.text(over))
    width = imgui.get_content_region_avail().x
    counts = log_counts(s.histogram)
    imgui.plot_histogram("##error", counts, 0, "", 0.0, max(1.0, float(counts.max())),
                         imgui.ImVec2(width, 80))
    imgui.text_colored(DIM, f"log10(1 + pixels) per greylevel, 0..{len(s.histogram) - 1}+")


def log_counts(histogram) -> np.ndarray:
    """The histogram's bars: ``log10(1 + count)``, float32 (an empty bin is 0, one pixel
    0.30, a million 6), so rare large errors stay visible beside the bar at 0."""
    return np.log10(1.0 + np.asarray(histogram, np.float64)).astype(np.float32)


def _sampling(state: ViewerState, info: PanelInfo) -> None:
    g = state.field.grid
    imgui.text(f"spacing dq {g.dq:.4g}, dr {g.dr:.4g}")
    if info.sampling_warning:
        _wrapped(WARN, f"file: {info.sampling_warning}")
    if info.bound is None:
        imgui.text_colored(DIM, info.bound_note or "bound: give --scene to compare")
        return
    b = info.bound
    imgui.text(f"bound (2D-safe, {b['tolerance']:g} grey): {b['spacing_bound']:.4g}")
    if b["undersampled"]:
        imgui.text_colored(WARN, "undersampled: the spacing exceeds the bound")
