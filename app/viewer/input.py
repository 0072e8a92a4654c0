"""Input events -> ImGui and the viewer: light drags, scroll, keys.

Every event (from glfw callbacks or a script, see ``app.viewer.script.frames``) goes
to ImGui's IO first, then, unless ImGui is using it, to the viewer:

- left press on the image: selects the light whose marker is within
  ``PICK_RADIUS`` of the cursor (else keeps the selected one) and moves it under the
  cursor (``app.viewer.mapping``: the point of the light's plane ``z = z_L`` seen
  under the cursor; a directional light points back along the cursor's ray);
  dragging keeps it there. With shift, a vertical drag moves a point light along z
  instead (up: towards the camera, ``Z_PIXELS_PER_STEP`` window units per grid step).
- wheel over the image: z of the selected point light, one grid step per notch
  (wheel up: towards the camera, ``z`` decreases).
- keys (when ImGui is not typing): Delete/Backspace remove, Insert/N add a light,
  Tab next light, 1-5 display modes, S sRGB, M markers, arrows move by one grid step,
  PageUp/PageDown z, Escape closes.
"""

from __future__ import annotations

import glfw
from imgui_bundle import imgui

from .mapping import Layout, direction_under, grid_direction_under, marker_pixel, plane_point
from .state import DISPLAY_MODES, ActionError, ViewerState

PICK_RADIUS = 12.0  # window units around a light's marker that grab it
Z_PIXELS_PER_STEP = 20.0

_NAMED = {
    "TAB": "tab", "LEFT": "left_arrow", "RIGHT": "right_arrow", "UP": "up_arrow",
    "DOWN": "down_arrow", "PAGE_UP": "page_up", "PAGE_DOWN": "page_down", "HOME": "home",
    "END": "end", "INSERT": "insert", "DELETE": "delete", "BACKSPACE": "backspace",
    "SPACE": "space", "ENTER": "enter", "ESCAPE": "escape", "KP_ENTER": "keypad_enter",
    "MINUS": "minus", "PERIOD": "period", "COMMA": "comma", "LEFT_SHIFT": "left_shift",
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
        elif kind == "button":
            _, button, pressed, mods = event
            self._mods(mods)
            self.io.add_mouse_button_event(button, pressed)
            if button == 0:
                self._left(pressed, "shift" in mods)
        elif kind == "scroll":
            self.io.add_mouse_wheel_event(float(event[1]), float(event[2]))
            if self._for_viewer():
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

    def _over_image(self) -> bool:
        return self.layout is not None and self.layout.over_image(*self.cursor)

    def _for_viewer(self) -> bool:
        """Whether the pointer's event is the viewer's: over the image (which the panel
        never covers), no widget held and no popup open. Decided from the layout, not
        from ImGui's want_capture_mouse, which describes the previous frame's pointer."""
        return (self._over_image() and not imgui.is_any_item_active()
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

    def _scroll(self, dy: float) -> None:
        light = self.state.selected_light()
        if light is not None and light.kind == "point" and dy:
            self.state.move_light_z(-dy * self.state.step())

    # -- keys --------------------------------------------------------------------------
    def _key(self, code: int, mods) -> None:
        s = self.state
        step = s.step()
        moves = {glfw.KEY_LEFT: (-step, 0), glfw.KEY_RIGHT: (step, 0),
                 glfw.KEY_UP: (0, -step), glfw.KEY_DOWN: (0, step)}
        modes = {getattr(glfw, f"KEY_{k + 1}"): m for k, m in enumerate(DISPLAY_MODES)}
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
            light = s.selected_light()
            if light.kind == "point":
                dq, dr = moves[code]
                s.move_light(light.position[0] + dq, light.position[1] + dr)
        elif code in (glfw.KEY_PAGE_UP, glfw.KEY_PAGE_DOWN) and s.selected_light() is not None:
            s.move_light_z(-step if code == glfw.KEY_PAGE_UP else step)
        elif code == glfw.KEY_ESCAPE:
            s.close()
