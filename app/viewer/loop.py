"""The frame loop of ``rif view``: events, relight on change, draw, screenshots.

One frame: poll the window, take its queued input and the script's events for the
frame, apply them; if the lights changed, relight into the relighter's texture (only
uniforms change: the field was uploaded once); in the truth and error modes update
the ground truth and the error statistics when their inputs changed; build the
panel; draw the image pass and the panel; check ``glGetError``; save any requested
screenshot (the back buffer, before the swap); swap. A minimised window (iconified,
or a framebuffer of no pixels) draws nothing and waits briefly. ``run_viewer``
returns a summary (frames, fps, GL errors, memory, lights, probes) for ``--json``.
"""

from __future__ import annotations

import math
import os
import resource
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import moderngl
from imgui_bundle import imgui
from PIL import Image

from rif.errors import InputError
from rif.core.field import Field
from rif.io.atomic import atomic_path
from rif.core.lights import Light

from . import script as scripting
from .display import Display, depth_texels
from .imgui_renderer import ImguiRenderer
from .input import Input
from .mapping import PANEL_WIDTH, Layout, compute_layout, marker_pixel
from .panel import PanelInfo, draw_panel
from .reference import Reference
from .source import RelitSource
from .state import ActionError, ViewerState, light_state_from
from .window import BACKGROUND, Window, create_imgui

# Window input dropped while a script runs, so a replay does not depend on where the
# (virtual) pointer happens to be.
POINTER_AND_KEYS = ("move", "button", "scroll", "key", "char")
MINIMISED_WAIT_S = 0.005  # a minimised window polls at ~200 Hz instead of spinning
FPS_WINDOW = 120  # frames averaged for the panel's frame time and fps
DEFAULT_VIEW = (900, 720)  # the image area a default window aims at, window units
MAX_ZOOM = 8
BOUND_WAIT_S = 60.0  # the summary waits this long for the sampling bound's search


@dataclass
class ViewerOptions:
    """How ``rif view`` runs (the CLI's arguments)."""

    scene: str | None = None
    lights: list[Light] = field(default_factory=list)
    steps: list[dict] | None = None
    screenshot_dir: Path | None = None
    frames: int | None = None
    width: int | None = None
    height: int | None = None
    backend: str = "gl"
    precision: str = "half"  # the display is 8-bit: half storage is 0.12 greylevel at 255
    variant: str = "auto"
    vsync: bool = True
    layers: object = None  # rif.core.layers.LayerTable shown by the depth mode


def default_window(field: Field) -> tuple[int, int]:
    """A window showing the field at the largest integer zoom (<= 8) in ~900x720."""
    h, w, _ = field.shape
    zoom = max(1, min(MAX_ZOOM, DEFAULT_VIEW[0] // w, DEFAULT_VIEW[1] // h))
    return (w * zoom + PANEL_WIDTH, max(h * zoom, 640))


def rss_kib() -> int:
    """This process's resident memory now (KiB); the peak where /proc is missing."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024
    except OSError:
        return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


class Viewer:
    """One window on one field; :meth:`run` loops until closed or ``frames`` are done."""

    def __init__(self, field: Field, options: ViewerOptions) -> None:
        self.field, self.opts = field, options
        self.state = ViewerState(field, i_max=field.i_max, has_truth=options.scene is not None)
        for light in options.lights:
            self.state.add_light(**light_state_from(light).as_dict())
        if not options.lights:
            self.state.add_light()
        self.state.selected = 0
        self.reference = (Reference(options.scene, field, self.state.tolerance)
                          if options.scene else None)
        if options.steps and scripting.takes_screenshots(options.steps) \
                and options.screenshot_dir is None:
            raise InputError("the script takes screenshots: give --screenshot-dir DIR")
        size = default_window(field)
        self.window = Window(options.width or size[0], options.height or size[1],
                             vsync=options.vsync)
        self.ctx: moderngl.Context = self.window.ctx
        try:
            create_imgui()
            self.panel = ImguiRenderer(self.ctx)
            self.source = RelitSource(self.ctx, field, options.backend, options.precision,
                                      options.variant)
            self.display = Display(self.ctx, field, depth_texels(field, options.layers))
            if self.ctx.error != "GL_NO_ERROR":
                raise RuntimeError("the viewer's GL set-up left a GL error")
        except BaseException:
            if imgui.get_current_context() is not None:
                imgui.destroy_context()
            self.window.close()
            raise
        self.input = Input(self.state)
        layers = options.layers
        self.info = PanelInfo(renderer=self.ctx.info["GL_RENDERER"], layers="" if layers is None
                              else f"depth layers: {layers.count} ({layers.space})")
        self.player = scripting.frames(options.steps) if options.steps else None
        self.frame = 0
        self.gl_errors: list[dict] = []
        self.probes: list[dict] = []
        self.screenshots: list[str] = []
        self.intervals: deque[float] = deque(maxlen=FPS_WINDOW)
        self._relit_key = None
        self._stats_key = None
        self._layout: Layout | None = None

    # -- events ------------------------------------------------------------------------
    def _handle(self, event: tuple, shots: list) -> None:
        kind = event[0]
        if kind in ("move", "button", "scroll", "key", "char"):
            self.input.dispatch(event)
        elif kind == "action":
            try:
                self.state.apply(event[1], event[2])
            except ActionError as exc:
                raise scripting.ScriptError(f"frame {self.frame}: {exc}") from None
        elif kind == "screenshot":
            shots.append(event[1] or f"frame_{self.frame:06d}.png")
        elif kind == "probe":
            self.probes.append({"label": event[1], "frame": self.frame, "rss_kib": rss_kib(),
                                "gl_errors": len(self.gl_errors), "selected": self.state.selected,
                                "mode": self.state.mode,
                                "lights": [x.as_dict() for x in self.state.lights]})
        elif kind == "resize":
            self.window.resize(event[1], event[2])
        elif kind == "iconify":
            self.window.iconify()
        elif kind == "restore":
            self.window.restore()
        elif kind == "close":  # what the window's close button does
            self.window.request_close()

    # -- per-frame work ----------------------------------------------------------------
    def _update_images(self) -> None:
        s = self.state
        key = s.lights_key()
        if key != self._relit_key:
            try:
                self.source.update(s.rif_lights(), s.policy, [x.key() for x in s.lights])
            except InputError as exc:  # keep showing the last image
                s.message = str(exc)
            self._relit_key = key
        src = self.source
        self.info.path = f"gl ({src.precision}, {src.variant})" if src.path == "gl" else "numpy"
        self.info.note = src.note
        if self.reference is None or s.mode not in ("truth", "error"):
            return
        truth, changed = self.reference.truth(s.rif_lights(), key)
        if changed:
            self.display.set_truth(truth)
        stats_key = (key, s.i_max, s.tolerance)
        if stats_key != self._stats_key:
            self.info.stats = self.reference.stats(self.source.read(), s.i_max, s.tolerance)
            self._stats_key = stats_key

    def _markers(self, layout: Layout) -> None:
        if not self.state.markers or not layout.visible:
            return
        dl = imgui.get_background_draw_list()
        x, y, w, h = layout.image_rect
        sx, sy = layout.fb_scale
        dl.push_clip_rect(imgui.ImVec2(x / sx, y / sy), imgui.ImVec2((x + w) / sx, (y + h) / sy))
        for k, light in enumerate(self.state.lights):
            at = marker_pixel(self.field, light)
            if at is None:
                continue
            p = imgui.ImVec2(*layout.image_to_window(*at))
            col = imgui.IM_COL32(*(int(255 * min(1.0, c)) for c in light.colour), 255)
            dl.add_circle(p, 7.0, col, 0, 2.0)
            if light.kind == "directional":
                dl.add_line(imgui.ImVec2(p.x - 5, p.y), imgui.ImVec2(p.x + 5, p.y), col)
                dl.add_line(imgui.ImVec2(p.x, p.y - 5), imgui.ImVec2(p.x, p.y + 5), col)
            if k == self.state.selected:
                dl.add_circle(p, 10.0, imgui.IM_COL32(255, 255, 255, 255), 0, 1.5)
        dl.pop_clip_rect()

    def _draw(self, layout: Layout, dt: float) -> None:
        io = imgui.get_io()
        ww, wh = self.window.window_size
        io.display_size = imgui.ImVec2(ww, wh)
        io.display_framebuffer_scale = imgui.ImVec2(*layout.fb_scale)
        io.delta_time = max(dt, 1e-4)
        imgui.new_frame()
        draw_panel(self.state, self.info, layout)
        self._markers(layout)
        imgui.render()
        self.ctx.screen.use()
        self.ctx.viewport = (0, 0, layout.fb_width, layout.fb_height)
        self.ctx.clear(*BACKGROUND, 1.0)
        self.display.draw(self.source.texture, self.source.held, layout, self.state)
        self.panel.render(imgui.get_draw_data())

    def _save(self, name: str) -> None:
        path = Path(self.opts.screenshot_dir) / name
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            Image.fromarray(self.window.read_pixels()).save(tmp, format="PNG")
        self.screenshots.append(str(path))

    def step(self, dt: float) -> bool:
        """Run one frame; False when the viewer should stop."""
        if self.window.should_close or self.state.close_requested:
            return False
        self.window.poll()
        events = self.window.drain()
        if self.player is not None:  # a replay owns the input: the real pointer is ignored
            events = [e for e in events if e[0] not in POINTER_AND_KEYS]
            scripted = next(self.player, None)
            if scripted is None:  # the script is done: the window's input counts again
                self.player = None
            events += scripted or []
        shots: list[str] = []
        self._layout = layout = compute_layout(self.window.window_size,
                                               self.window.framebuffer_size, self.display.size)
        self.input.layout = layout
        for event in events:
            self._handle(event, shots)
        if self.window.minimised:
            time.sleep(MINIMISED_WAIT_S)
            return True
        self._update_images()
        if self.reference is not None:
            self.info.bound, self.info.bound_note = self.reference.bound, self.reference.bound_note
        self._draw(layout, dt)
        error = self.ctx.error
        if error != "GL_NO_ERROR":
            self.gl_errors.append({"frame": self.frame, "error": error})
        last = self.window.should_close or self.state.close_requested or (
            self.opts.frames is not None and self.frame + 1 >= self.opts.frames)
        if last and self.opts.screenshot_dir is not None and not shots:
            shots.append("final.png")
        for name in shots:
            self._save(name)
        return True

    def tick(self, dt: float) -> bool:
        """One frame, swapped and counted; False (nothing drawn) when the viewer stops."""
        if not self.step(dt):
            return False
        self.window.swap()
        if self.frame > 0:  # the first interval holds the start-up
            self.intervals.append(dt)
            mean = sum(self.intervals) / len(self.intervals)
            self.info.frame_ms = 1000 * mean
            self.info.fps = 1.0 / mean if mean > 0 else math.inf
        self.frame += 1
        return True

    def run(self) -> dict:
        start = previous = time.perf_counter()
        rss_start = rss_kib()
        while self.opts.frames is None or self.frame < self.opts.frames:
            now = time.perf_counter()
            dt, previous = now - previous, now
            if not self.tick(dt):
                break
        return self.summary(time.perf_counter() - start, rss_start)

    def summary(self, seconds: float, rss_start: int) -> dict:
        lay = self._layout
        return {
            "frames": self.frame, "seconds": seconds,
            "fps": self.frame / seconds if seconds > 0 else None,
            "gl_errors": len(self.gl_errors), "first_gl_errors": self.gl_errors[:5],
            "rss_kib_start": rss_start, "rss_kib_end": rss_kib(), "probes": self.probes,
            "screenshots": self.screenshots, "state": self.state.summary(),
            "relight_path": self.source.path, "precision": self.source.precision,
            "variant": self.source.variant, "renderer": self.ctx.info["GL_RENDERER"],
            "gl_version": self.ctx.info["GL_VERSION"],
            "window_size": list(self.window.window_size),
            "framebuffer_size": list(self.window.framebuffer_size),
            "image_rect": list(lay.image_rect) if lay else None,
            "zoom": lay.zoom if lay else None,
            "stats": self.info.stats.as_dict() if self.info.stats else None,
            "bound": self.reference.wait_bound(BOUND_WAIT_S) if self.reference else None,
            "bound_note": self.reference.bound_note if self.reference else "no --scene",
        }

    def close(self) -> None:
        self.source.release()
        self.display.release()
        self.panel.release()
        imgui.destroy_context()
        self.window.close()


def run_viewer(field: Field, options: ViewerOptions) -> dict:
    """Open the viewer on ``field``; returns the run's summary when it closes."""
    viewer = Viewer(field, options)
    try:
        return viewer.run()
    finally:
        viewer.close()
