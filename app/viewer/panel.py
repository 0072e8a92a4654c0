"""The control panel (Dear ImGui): lights, qr map, display, error, sampling, timing.

A fixed column on the right of the window. Every widget changes the state through
an action of ``app.viewer.state.ViewerState`` (the names a script uses); a refused
change shows its message at the bottom instead of being applied. The qr map draws
the grid's extent, its sample points and every light with ImGui's draw list;
dragging in it moves the selected point light over the plane directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from imgui_bundle import imgui

from rif.core.directional import coords_direction, direction_coords
from rif.core.metrics import ErrorStats

from .mapping import PANEL_WIDTH, Layout
from .state import DISPLAY_MODES, LIGHT_KINDS, POLICIES, ActionError, ViewerState

MAP_MARGIN = 0.25  # the qr map shows the grid's extent plus this fraction on each side
MAX_DOTS = 900  # sample points drawn one by one; beyond, the grid's lines
MAX_LINES = 64
MAP_MAX_HEIGHT = 150.0  # window units; the map keeps the grid's aspect within it
LABEL_WIDTH = 110.0  # window units kept right of each widget for its label
EXPOSURE_RANGE = (-10.0, 10.0)  # stops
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
    layers: str = ""


def _act(state: ViewerState, fn, *args, **kwargs) -> None:
    try:
        fn(*args, **kwargs)
        state.message = ""
    except ActionError as exc:
        state.message = str(exc)


def draw_panel(state: ViewerState, info: PanelInfo, layout: Layout) -> None:
    """Build this frame's panel (between ``imgui.new_frame`` and ``imgui.render``)."""
    _, wh = imgui.get_io().display_size
    imgui.set_next_window_pos(imgui.ImVec2(layout.panel_x / layout.fb_scale[0], 0))
    imgui.set_next_window_size(imgui.ImVec2(PANEL_WIDTH, wh))
    flags = (imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize
             | imgui.WindowFlags_.no_collapse | imgui.WindowFlags_.no_saved_settings)
    imgui.begin("rif view", None, flags)
    imgui.push_item_width(-LABEL_WIDTH)
    _header(state, info)
    if state.message:
        _wrapped(WARN, state.message)
    open_ = imgui.TreeNodeFlags_.default_open
    sections = [("Lights", _lights), ("qr plane", _qr_map),
                ("Display", lambda s: _display(s, info))]
    if state.has_truth:
        sections.append(("Error vs ground truth", lambda s: _errors(s, info)))
    sections.append(("Sampling", lambda s: _sampling(s, info)))
    for title, draw in sections:
        if imgui.collapsing_header(title, open_):
            draw(state)
    imgui.pop_item_width()
    imgui.end()


def _header(state: ViewerState, info: PanelInfo) -> None:
    f = state.field
    h, w, c = f.shape
    imgui.text(f"{w}x{h} px, {c} ch, {f.grid.nq}x{f.grid.nr} lights")
    imgui.text(f"frame {info.frame_ms:6.2f} ms  ({info.fps:6.1f} fps)")
    imgui.text_colored(DIM, f"relight: {info.path}, {info.renderer.split(' (')[0]}")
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


def _map_frame(state: ViewerState, width: float) -> tuple[tuple, float, float]:
    (qa, qb), (ra, rb) = state.field.grid.q_range, state.field.grid.r_range
    mq, mr = MAP_MARGIN * (qb - qa), MAP_MARGIN * (rb - ra)
    lo = (qa - mq, ra - mr)
    span = (qb - qa + 2 * mq, rb - ra + 2 * mr)
    scale = min(width / span[0], MAP_MAX_HEIGHT / span[1])
    return lo, scale, span[1] * scale


def _qr_map(state: ViewerState) -> None:
    width = imgui.get_content_region_avail().x
    lo, scale, height = _map_frame(state, width)
    origin = imgui.get_cursor_screen_pos()

    def to_px(q, r):
        return imgui.ImVec2(origin.x + (q - lo[0]) * scale, origin.y + (r - lo[1]) * scale)

    imgui.invisible_button("qrmap", imgui.ImVec2(width, height))
    light = state.selected_light()
    on_grid = state.field.light_kind == "directional"  # the map is of (u, v) then
    if imgui.is_item_active() and light is not None and (light.kind == "point") != on_grid:
        m = imgui.get_io().mouse_pos
        q, r = lo[0] + (m.x - origin.x) / scale, lo[1] + (m.y - origin.y) / scale
        if on_grid:
            _act(state, state.set_light, None, direction=list(coords_direction(q, r)))
        else:
            _act(state, state.move_light, q, r)
    dl = imgui.get_window_draw_list()
    g = state.field.grid
    dl.add_rect(origin, imgui.ImVec2(origin.x + width, origin.y + height),
                imgui.IM_COL32(60, 60, 70, 255))
    dl.add_rect(to_px(g.q_range[0], g.r_range[0]), to_px(g.q_range[1], g.r_range[1]),
                imgui.IM_COL32(140, 140, 150, 255))
    grey = imgui.IM_COL32(120, 120, 130, 255)
    if g.count <= MAX_DOTS:
        for q in g.q:
            for r in g.r:
                dl.add_circle_filled(to_px(q, r), 1.5, grey, 4)
    else:
        for q in g.q[:: max(1, g.nq // MAX_LINES)]:
            dl.add_line(to_px(q, g.r_range[0]), to_px(q, g.r_range[1]), grey)
        for r in g.r[:: max(1, g.nr // MAX_LINES)]:
            dl.add_line(to_px(g.q_range[0], r), to_px(g.q_range[1], r), grey)
    centre = to_px(*state.grid_centre())
    for k, item in enumerate(state.lights):
        col = imgui.IM_COL32(*(int(255 * min(1.0, c)) for c in item.colour), 255)
        if item.kind == "directional" and on_grid:
            at = to_px(*direction_coords(item.direction))
        elif item.kind == "point" and not on_grid:
            at = to_px(*item.position[:2])
        elif item.kind == "point":
            continue  # a point light has no place on a (u, v) map
        else:  # the direction's footprint, one grid-width away from the centre
            w = np.asarray(item.direction)
            reach = 0.5 * (g.q_range[1] - g.q_range[0]) / max(1e-3, -w[2])
            at = imgui.ImVec2(centre.x + w[0] * reach * scale, centre.y + w[1] * reach * scale)
            dl.add_line(centre, at, col)
        dl.add_circle_filled(at, 5.0, col)
        if k == state.selected:
            dl.add_circle(at, 8.0, imgui.IM_COL32(255, 255, 255, 255), 0, 2.0)
        if item.kind == "point" and item.position[2] != 0:
            dl.add_text(imgui.ImVec2(at.x + 7, at.y - 7), col, f"z={item.position[2]:.2f}")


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
    if state.mode == "depth":
        imgui.text_colored(DIM, info.layers or "depth layers: none (plain depth)")
    changed, ev = imgui.slider_float("exposure", state.exposure, *EXPOSURE_RANGE, "%+.2f stops")
    if changed:
        _act(state, state.set_exposure, ev)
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
    imgui.set_next_item_width(90)
    changed, k = imgui.combo("outside grid", POLICIES.index(state.policy), list(POLICIES))
    if changed:
        _act(state, state.set_policy, POLICIES[k])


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
    imgui.plot_histogram("##error", np.asarray(s.histogram, np.float32), 0,
                         f"greylevels 0..{len(s.histogram) - 1}+", 0.0, float(max(s.histogram)),
                         imgui.ImVec2(width, 70))


def _sampling(state: ViewerState, info: PanelInfo) -> None:
    g = state.field.grid
    imgui.text(f"spacing dq {g.dq:.4g}, dr {g.dr:.4g}")
    if info.bound is None:
        imgui.text_colored(DIM, info.bound_note or "bound: give --scene to compare")
        return
    b = info.bound
    imgui.text(f"bound (2D-safe, {b['tolerance']:g} grey): {b['spacing_bound']:.4g}")
    if b["undersampled"]:
        imgui.text_colored(WARN, "undersampled: the spacing exceeds the bound")
