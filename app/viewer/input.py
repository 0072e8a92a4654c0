"""Input events -> ImGui and the viewer: light drags, scroll, keys.

Every event (from glfw callbacks or a script, see ``app.viewer.script.frames``) goes
to ImGui's IO first, then, unless ImGui is using it, to the viewer:

- left press in the image area (on the image or beside it: the area left of the
  panel): selects the light whose marker is within ``PICK_RADIUS`` of the cursor (else
  keeps the selected one) and moves it under the cursor (``app.viewer.mapping``: the
  point of the light's plane ``z = z_L`` seen under the cursor; a directional light points back along the cursor's ray);
  dragging keeps it there. With shift, a vertical drag moves a point light along z
  instead (up: towards the camera, ``Z_PIXELS_PER_STEP`` window units per grid step).
- wheel in the image area: z of the selected point light, one grid step per notch
  (wheel up: towards the camera, ``z`` decreases); with ctrl it zooms about the cursor
  (``ZOOM_STEP`` per notch). Right or middle drag pans.
- keys (when ImGui is not typing): Delete/Backspace remove, Insert/N add a light,
  Tab next light, 1-5 display modes, S sRGB, M markers, A auto exposure, arrows nudge
  the light by one grid step (with shift a tenth), PageUp/PageDown z, = and - zoom,
  F fits the whole light grid in view, Home resets the view, L toggles smooth
  magnification, Escape closes.
"""

from __future__ import annotations

import glfw
from imgui_bundle import imgui

from .mapping import (Layout, direction_under, grid_direction_under, marker_pixel, plane_point,
                      zoom_about)
from .state import DISPLAY_MODES, ActionError, ViewerState

PICK_RADIUS = 12.0  # window units around a light's marker that grab it
Z_PIXELS_PER_STEP = 20.0
ZOOM_STEP = 2 ** 0.25  # one wheel notch or key press: a quarter of a stop of zoom
FINE_NUDGE = 0.1  # grid steps of one shift+arrow press

_NAMED = {
    "TAB": "tab", "LEFT": "left_arrow", "RIGHT": "right_arrow", "UP": "up_arrow",
    "DOWN": "down_arrow", "PAGE_UP": "page_up", "PAGE_DOWN": "page_down", "HOME": "home",
    "END": "end", "INSERT": "insert", "DELETE": "delete", "BACKSPACE": "backspace",
    "SPACE": "space", "ENTER": "enter", "ESCAPE": "escape", "KP_ENTER": "keypad_enter",
    "MINUS": "minus", "EQUAL": "equal", "PERIOD": "period", "COMMA": "comma", "LEFT_SHIFT": "left_shift",
    "RIGHT_SHIFT": "right_shift", "LEFT_CONTROL": "left_ctrl", "RIGHT_CONTROL": "right_ctrl",
    "LEFT_ALT": "left_alt", "RIGHT_ALT": "right_alt",
}


def _imgui_keys() -> dict[int, object]:
    keys = {getattr(glfw, f"KEY_{g}"): getattr(imgui.Key, i) for g, i in _NAMED.items()}
    for c in "ABCDEFGHIJKLMNOPQRSTUVWXYZ":
        keys[getattr(glfw, f"KEY_{c}")] = getattr(imgui.Key, c.lower())
    for d in "0123456789":
        keys[getattr(glfw, f"KEY_{d}")] = getattr(imgui.Key, f"_{d}")
    return keys


class Input:
    """Routes events to ImGui and to the light interaction of one viewer."""

    def __init__(self, state: ViewerState) -> None:
        self.state = state
        self.layout: Layout | None = None
        self.cursor = (-1.0, -1.0)
        self.drag: str | None = None  # "plane" or "z" while the left button is held
        self.pan_from: tuple | None = None  # (cursor, view) while the right/middle button is held
        self._z_start = (0.0, 0.0)  # (cursor y, light z) when a z drag began
        self.keys = _imgui_keys()
        self.io = imgui.get_io()

    def dispatch(self, event: tuple) -> None:
        kind = event[0]
        if kind == "move":
            self.cursor = (float(event[1]), float(event[2]))
            self.io.add_mouse_pos_event(*self.cursor)
            if self.drag:
                self._drag_to(*self.cursor)
            if self.pan_from:
                self._pan_to(*self.cursor)
        elif kind == "button":
            _, button, pressed, mods = event
            self._mods(mods)
            self.io.add_mouse_button_event(button, pressed)
            if button == 0:
                self._left(pressed, "shift" in mods)
            elif button in (1, 2):
                self.pan_from = (self.cursor, self.state.view) if pressed and \
                    self._for_viewer() else None
        elif kind == "scroll":
            self.io.add_mouse_wheel_event(float(event[1]), float(event[2]))
            if self._for_viewer():
                if "ctrl" in (event[3] if len(event) > 3 else ()):
                    self._try(lambda: self.zoom(ZOOM_STEP ** float(event[2]), self.cursor))
                else:
                    self._try(lambda: self._scroll(float(event[2])))
        elif kind == "key":
            _, code, pressed, mods = event
            self._mods(mods)
            if code in self.keys:
                self.io.add_key_event(self.keys[code], pressed)
            if pressed and not self.io.want_text_input:
                self._try(lambda: self._key(code, mods))
        elif kind == "char":
            self.io.add_input_character(int(event[1]))

    def _mods(self, mods) -> None:
        for name, key in (("shift", imgui.Key.mod_shift), ("ctrl", imgui.Key.mod_ctrl),
                          ("alt", imgui.Key.mod_alt), ("super", imgui.Key.mod_super)):
            self.io.add_key_event(key, name in mods)

    def _try(self, fn) -> None:
        try:
            fn()
        except ActionError as exc:
            self.state.message = str(exc)

    def _over_area(self) -> bool:
        return self.layout is not None and self.layout.over_area(*self.cursor)

    def _for_viewer(self) -> bool:
        """Whether the pointer's event is the viewer's: in the image area (which the panel
        never covers), no widget held and no popup open. Decided from the layout, not
        from ImGui's want_capture_mouse, which describes the previous frame's pointer."""
        return (self._over_area() and not imgui.is_any_item_active()
                and not imgui.is_popup_open("", imgui.PopupFlags_.any_popup_id))

    # -- mouse -------------------------------------------------------------------------
    def _left(self, pressed: bool, shift: bool) -> None:
        if not pressed:
            self.drag = None
            return
        if not self._for_viewer() or not self.state.lights:
            return
        self._pick()
        light = self.state.selected_light()
        if shift and light.kind == "point":
            self.drag, self._z_start = "z", (self.cursor[1], light.position[2])
            return
        self.drag = "plane"
        self._drag_to(*self.cursor)

    def _pick(self) -> None:
        lay = self.layout
        best, best_d = None, PICK_RADIUS
        for k, light in enumerate(self.state.lights):
            at = marker_pixel(self.state.field, light)
            if at is None:
                continue
            x, y = lay.image_to_window(*at)
            d = ((x - self.cursor[0]) ** 2 + (y - self.cursor[1]) ** 2) ** 0.5
            if d <= best_d:
                best, best_d = k, d
        if best is not None:
            self.state.select_light(best)

    def _drag_to(self, x: float, y: float) -> None:
        state, light = self.state, self.state.selected_light()
        if light is None or self.layout is None:
            return
        if self.drag == "z":
            y0, z0 = self._z_start
            dz = -(y0 - y) / Z_PIXELS_PER_STEP * state.step()
            self._try(lambda: state.move_light(*light.position[:2], z0 + dz))
            return
        u, v = self.layout.window_to_image(x, y)
        if light.kind == "directional":
            w = (grid_direction_under(state.field, u, v) if state.field.light_kind ==
                 "directional" else direction_under(state.field.camera, u, v))
            if w is not None:
                self._try(lambda: state.set_light(None, direction=w))
            return
        qr = plane_point(state.field.camera, u, v, light.position[2])
        if qr is None:
            state.message = (f"the camera's rays do not meet this light's plane z = "
                             f"{light.position[2]:.4g} (it is at or behind the camera): move "
                             "the light with the wheel, the qr map or the position fields")
            return
        self._try(lambda: state.move_light(*qr))

    def zoom(self, factor: float, at: tuple[float, float] | None = None) -> None:
        """Zoom the view by ``factor`` about the cursor ``at`` (default the area's centre)."""
        lay = self.layout
        if lay is None or lay.zoom <= 0:
            return
        if at is None:
            at = (lay.panel_x / 2 / lay.fb_scale[0], lay.fb_height / 2 / lay.fb_scale[1])
        zoom, pu, pv = zoom_about(lay, self.state.view, factor, *at)
        self.state.set_view(zoom, [pu, pv])

    def _pan_to(self, x: float, y: float) -> None:
        (x0, y0), (zoom, pu, pv) = self.pan_from
        lay = self.layout
        if lay is None or lay.zoom <= 0:
            return
        du = (x - x0) * lay.fb_scale[0] / lay.zoom
        dv = (y - y0) * lay.fb_scale[1] / lay.zoom
        self._try(lambda: self.state.set_view(zoom, [pu - du, pv - dv]))

    def _scroll(self, dy: float) -> None:
        light = self.state.selected_light()
        if light is not None and light.kind == "point" and dy:
            self.state.move_light_z(-dy * self.state.step())

    # -- keys --------------------------------------------------------------------------
    def _key(self, code: int, mods) -> None:
        s = self.state
        step = s.step()
        nudge = FINE_NUDGE if "shift" in mods else 1.0
        moves = {glfw.KEY_LEFT: (-nudge, 0), glfw.KEY_RIGHT: (nudge, 0),
                 glfw.KEY_UP: (0, -nudge), glfw.KEY_DOWN: (0, nudge)}
        modes = {getattr(glfw, f"KEY_{k + 1}"): m for k, m in enumerate(DISPLAY_MODES)}
        views = {glfw.KEY_EQUAL: ZOOM_STEP, glfw.KEY_KP_ADD: ZOOM_STEP,
                 glfw.KEY_MINUS: 1 / ZOOM_STEP, glfw.KEY_KP_SUBTRACT: 1 / ZOOM_STEP}
        simple = {glfw.KEY_A: s.auto_exposure, glfw.KEY_F: s.fit_grid, glfw.KEY_HOME: s.reset_view,
                  glfw.KEY_L: lambda: s.set_smooth(not s.smooth), glfw.KEY_ESCAPE: s.close}
        if code in (glfw.KEY_DELETE, glfw.KEY_BACKSPACE):
            s.remove_light()
        elif code in (glfw.KEY_INSERT, glfw.KEY_N):
            s.add_light()
        elif code == glfw.KEY_TAB and s.lights:
            s.select_light((s.selected + 1) % len(s.lights))
        elif code in modes:
            s.set_mode(modes[code])
        elif code == glfw.KEY_S:
            s.set_srgb(not s.srgb)
        elif code == glfw.KEY_M:
            s.set_markers(not s.markers)
        elif code in moves and s.selected_light() is not None:
            if s.selected_light().kind == "point":
                s.nudge_light(*moves[code])
        elif code in (glfw.KEY_PAGE_UP, glfw.KEY_PAGE_DOWN) and s.selected_light() is not None:
            s.move_light_z(-step if code == glfw.KEY_PAGE_UP else step)
        elif code in views:
            self.zoom(views[code])
        elif code in simple:
            simple[code]()
