"""The glfw window, its OpenGL 3.3 core context, and the ImGui context.

glfw makes the window and its context current; ``rif.gl.context.attach_context``
wraps that context in moderngl (docs/design.md §5). Input callbacks only queue events (the
same tuples a script produces, ``app.viewer.script.frames``) for the frame loop, so
real and scripted input take one path. When no window can be opened the error is
``GLUnavailable`` with one line saying why.
"""

from __future__ import annotations

import ctypes

import glfw
import numpy as np
from imgui_bundle import imgui

from rif.gl.context import GLUnavailable, attach_context

MOD_BITS = (("shift", glfw.MOD_SHIFT), ("ctrl", glfw.MOD_CONTROL), ("alt", glfw.MOD_ALT),
            ("super", glfw.MOD_SUPER))
GL_BACK, GL_RGB, GL_UNSIGNED_BYTE, GL_PACK_ALIGNMENT = 0x0405, 0x1907, 0x1401, 0x0D05


def _glfw_error() -> str:
    code, text = glfw.get_error()
    if not code:
        return "no reason given"
    return text.decode(errors="replace") if isinstance(text, bytes) else str(text)


def _held_mods(window) -> tuple[str, ...]:
    """The modifiers held now (a scroll event carries none of its own)."""
    keys = {"shift": (glfw.KEY_LEFT_SHIFT, glfw.KEY_RIGHT_SHIFT),
            "ctrl": (glfw.KEY_LEFT_CONTROL, glfw.KEY_RIGHT_CONTROL),
            "alt": (glfw.KEY_LEFT_ALT, glfw.KEY_RIGHT_ALT)}
    return tuple(name for name, codes in keys.items()
                 if any(glfw.get_key(window, c) == glfw.PRESS for c in codes))


def _mods(bits: int) -> tuple[str, ...]:
    return tuple(name for name, bit in MOD_BITS if bits & bit)


class Window:
    """A glfw window with a current OpenGL 3.3 core context attached to moderngl.

    ``events`` collects the input since the last :meth:`drain`, as event tuples.
    """

    def __init__(self, width: int, height: int, title: str = "rif view", *,
                 vsync: bool = False, visible: bool = True) -> None:
        glfw.ERROR_REPORTING = "ignore"  # failures are reported below, in one line
        if not glfw.init():
            raise GLUnavailable(f"cannot open a window: glfw cannot initialise ({_glfw_error()}); "
                                "run on a desktop or under Xvfb (xvfb-run rif view ...)")
        for hint, value in ((glfw.CONTEXT_VERSION_MAJOR, 3), (glfw.CONTEXT_VERSION_MINOR, 3),
                            (glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE),
                            (glfw.OPENGL_FORWARD_COMPAT, True), (glfw.SCALE_TO_MONITOR, True),
                            (glfw.VISIBLE, visible), (glfw.RESIZABLE, True)):
            glfw.window_hint(hint, value)
        self.handle = glfw.create_window(int(width), int(height), title, None, None)
        if not self.handle:
            reason = _glfw_error()
            glfw.terminate()
            raise GLUnavailable(f"cannot open an OpenGL 3.3 core window ({reason}): update the GL "
                                "driver (Mesa >= 20 gives 4.5 in software)")
        glfw.make_context_current(self.handle)
        glfw.swap_interval(1 if vsync else 0)
        self.ctx = attach_context()
        self.events: list[tuple] = []
        self.iconified = False
        self._read_pixels = ctypes.CFUNCTYPE(
            None, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_uint,
            ctypes.c_uint, ctypes.c_void_p)(glfw.get_proc_address("glReadPixels"))
        self._read_buffer = ctypes.CFUNCTYPE(None, ctypes.c_uint)(
            glfw.get_proc_address("glReadBuffer"))
        self._pixel_store = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_int)(
            glfw.get_proc_address("glPixelStorei"))
        self._install_callbacks()

    def _install_callbacks(self) -> None:
        h, push = self.handle, self.events.append
        glfw.set_cursor_pos_callback(h, lambda _w, x, y: push(("move", x, y)))
        glfw.set_mouse_button_callback(
            h, lambda _w, b, action, mods: push(("button", b, action == glfw.PRESS, _mods(mods))))
        glfw.set_scroll_callback(h, lambda w, dx, dy: push(("scroll", dx, dy, _held_mods(w))))
        glfw.set_key_callback(
            h, lambda _w, key, _sc, action, mods: push(
                ("key", key, action != glfw.RELEASE, _mods(mods))) if key >= 0 else None)
        glfw.set_char_callback(h, lambda _w, cp: push(("char", cp)))
        glfw.set_window_iconify_callback(h, self._on_iconify)

    def _on_iconify(self, _w, iconified: int) -> None:
        self.iconified = bool(iconified)

    # -- queries -----------------------------------------------------------------------
    def drain(self) -> list[tuple]:
        events, self.events[:] = list(self.events), []
        return events

    @property
    def window_size(self) -> tuple[int, int]:
        return glfw.get_window_size(self.handle)

    @property
    def framebuffer_size(self) -> tuple[int, int]:
        return glfw.get_framebuffer_size(self.handle)

    @property
    def minimised(self) -> bool:
        """Iconified, or a framebuffer with no pixels: nothing to draw."""
        w, h = self.framebuffer_size
        return self.iconified or bool(glfw.get_window_attrib(self.handle, glfw.ICONIFIED)) \
            or w <= 0 or h <= 0

    @property
    def should_close(self) -> bool:
        return bool(glfw.window_should_close(self.handle))

    # -- actions -----------------------------------------------------------------------
    def poll(self) -> None:
        glfw.poll_events()

    def swap(self) -> None:
        glfw.swap_buffers(self.handle)

    def resize(self, width: int, height: int) -> None:
        glfw.set_window_size(self.handle, int(width), int(height))

    def iconify(self) -> None:
        glfw.iconify_window(self.handle)

    def restore(self) -> None:
        glfw.restore_window(self.handle)

    def request_close(self) -> None:
        glfw.set_window_should_close(self.handle, True)

    def read_pixels(self) -> np.ndarray:
        """The default framebuffer's back buffer as uint8 ``(H, W, 3)``, top row first.

        glReadPixels is called directly: moderngl's read of framebuffer 0 selects a
        colour attachment, which a window's framebuffer does not have (GL error).
        """
        w, h = self.framebuffer_size
        self.ctx.screen.use()
        out = np.empty((h, w, 3), np.uint8)
        self._read_buffer(GL_BACK)
        self._pixel_store(GL_PACK_ALIGNMENT, 1)
        self._read_pixels(0, 0, w, h, GL_RGB, GL_UNSIGNED_BYTE, out.ctypes.data)
        return out[::-1].copy()

    def close(self) -> None:
        glfw.destroy_window(self.handle)
        glfw.terminate()


BACKGROUND = (0.08, 0.08, 0.09)  # the window's clear colour, also the panel's background


def create_imgui() -> None:
    """A fresh ImGui context: no imgui.ini written, dark style.

    The panel's window background is transparent: the frame is cleared to
    ``BACKGROUND`` anyway, and a full-height blended rectangle costs software GL
    (llvmpipe) about as much as the rest of the panel.
    """
    imgui.create_context()
    imgui.get_io().set_ini_filename(None)
    imgui.style_colors_dark()
    imgui.get_style().set_color_(imgui.Col_.window_bg, imgui.ImVec4(0.0, 0.0, 0.0, 0.0))
