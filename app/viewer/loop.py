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
import numpy as np
from imgui_bundle import imgui
from PIL import Image

from rif.errors import InputError
from rif.core.field import Field
from rif.io.atomic import atomic_path
from rif.core.lights import Light

from . import script as scripting
from .display import COVERAGE_CLASSES, Display, coverage_classes, depth_range, depth_texels
from .imgui_renderer import ImguiRenderer
from .input import Input
from .mapping import PANEL_WIDTH, Layout, compute_layout, edge_marker, grid_view, light_pixel, marker_pixel
from .panel import PanelInfo, col32, draw_panel
from .reference import Reference
from .source import RelitSource
from .state import ActionError, LightState, ViewerState, auto_exposure_stops, light_state_from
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
    layers: object = None  # rif.core.layers.LayeredDepth shown by the depth mode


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
        self.info = PanelInfo(renderer=self.ctx.info["GL_RENDERER"], depth_range=depth_range(field),
                              layers=0 if layers is None else layers.count,
                              sampling_warning=str(field.meta.get("sampling", {}).get("warning", "")))
        self.player = scripting.frames(options.steps) if options.steps else None
        self.frame = 0
        self.gl_errors: list[dict] = []
        self.probes: list[dict] = []
        self.screenshots: list[str] = []
        self.intervals: deque[float] = deque(maxlen=FPS_WINDOW)
        self._relit_key = None
        self._stats_key = None
        self._coverage_key = None
        self._layout: Layout | None = None

    # -- events ------------------------------------------------------------------------
    def _handle(self, event: tuple, shots: list) -> None:
        kind = event[0]
        if kind in ("move", "button", "scroll", "key", "char"):
            self.input.dispatch(event)
        elif kind == "move_to":
            at = self._window_point(event[1], event[2], event[3])
            if at is None:
                raise scripting.ScriptError(f"frame {self.frame}: qr point ({event[2]}, "
                                            f"{event[3]}) has no window position in the "
                                            f"{event[1]} (off the map, or behind the camera)")
            self.input.dispatch(("move", *at))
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
        if s.mode == "coverage" and key != self._coverage_key:
            classes = coverage_classes(self.field, s.rif_lights(), s.policy)
            self.display.set_coverage(classes)
            counts = np.bincount(classes.ravel(), minlength=len(COVERAGE_CLASSES))
            self.info.coverage = [int(n) for n in counts]
            self._coverage_key = key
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

    def _requests(self, layout: Layout) -> Layout:
        """Complete the actions that need the relit image or the layout; returns the
        layout of the (possibly changed) view."""
        s = self.state
        if "auto_exposure" in s.requests:
            relit = self.source.read()
            s.set_exposure(auto_exposure_stops(relit.image, s.i_max, relit.coverage))
        if "fit_grid" in s.requests and self.field.light_kind == "directional":
            s.message = ("fit grid: a directional field's grid is of directions, and a drag "
                         "over the image already reaches all of it")
        elif "fit_grid" in s.requests:
            s.view = grid_view(self.field.camera, self.field.grid, layout)
        s.requests.clear()
        return self._lay_out()

    def _lay_out(self) -> Layout:
        return compute_layout(self.window.window_size, self.window.framebuffer_size,
                              self.display.size, view=self.state.view)

    def _window_point(self, space: str, q: float, r: float) -> tuple[float, float] | None:
        """Window coordinates of the qr point ``(q, r)`` in the panel's map (``map``) or on
        the selected light's plane as the image area shows it (``plane``)."""
        if space == "map":
            return self.info.map_to_window(q, r)
        light = self.state.selected_light()
        z = light.position[2] if light is not None and light.kind == "point" else 0.0
        at = light_pixel(self.field.camera, LightState("point", [q, r, z]))
        return None if at is None else self.input.layout.image_to_window(*at)

    def _grid_outline(self, dl, layout: Layout) -> None:
        """The light grid's outline on the qr plane, as the camera sees it (dashed corners
        of a drag's reach)."""
        if self.field.light_kind == "directional":  # its grid is of directions, not on z = 0
            return
        g, cam = self.field.grid, self.field.camera
        (qa, qb), (ra, rb) = g.q_range, g.r_range
        corners = [(qa, ra), (qb, ra), (qb, rb), (qa, rb)]
        pts = []
        for q, r in corners:
            at = light_pixel(cam, LightState("point", [q, r, 0.0]))
            if at is None:
                return
            pts.append(imgui.ImVec2(*layout.image_to_window(*at)))
        col = imgui.IM_COL32(120, 170, 255, 160)
        for a, b in zip(pts, pts[1:] + pts[:1], strict=True):
            dl.add_line(a, b, col, 1.0)
        for p in pts:
            dl.add_circle_filled(p, 3.0, col)

    def _markers(self, layout: Layout) -> None:
        if not self.state.markers or not layout.visible:
            return
        dl = imgui.get_background_draw_list()
        x, y, w, h = layout.area_rect
        sx, sy = layout.fb_scale
        dl.push_clip_rect(imgui.ImVec2(x / sx, y / sy), imgui.ImVec2((x + w) / sx, (y + h) / sy))
        self._grid_outline(dl, layout)
        behind = []
        for k, light in enumerate(self.state.lights):
            at = marker_pixel(self.field, light)
            if at is None:  # at or behind the camera's plane: no direction to point at
                behind.append(f"light {k} (z = {light.position[2]:.3g}) is at or behind the "
                              "camera: it has no marker")
                continue
            col = col32(light.colour)
            p = imgui.ImVec2(*layout.image_to_window(*at))
            edge = edge_marker(layout, (p.x, p.y))
            if edge is not None:
                _edge_arrow(dl, edge, col, k == self.state.selected)
                continue
            dl.add_circle(p, 7.0, col, 0, 2.0)
            if light.kind == "directional":
                dl.add_line(imgui.ImVec2(p.x - 5, p.y), imgui.ImVec2(p.x + 5, p.y), col)
                dl.add_line(imgui.ImVec2(p.x, p.y - 5), imgui.ImVec2(p.x, p.y + 5), col)
            if k == self.state.selected:
                dl.add_circle(p, 10.0, imgui.IM_COL32(255, 255, 255, 255), 0, 1.5)
        for n, text in enumerate(behind):
            dl.add_text(imgui.ImVec2(x / sx + 8, y / sy + 8 + 16 * n),
                        imgui.IM_COL32(255, 140, 50, 255), text)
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
        self.input.layout = self._lay_out()
        for event in events:
            self._handle(event, shots)
            self.input.layout = self._lay_out()  # a zoom or pan event moves the image
        if self.window.minimised:
            time.sleep(MINIMISED_WAIT_S)
            return True
        self._update_images()
        self._layout = layout = self._requests(self.input.layout)
        self.input.layout = layout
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
            "panel": {"content_height": self.info.content_height,
                      "window_height": self.window.window_size[1],
                      "tabs_fit": dict(self.info.tabs_fit),
                      "map_frame": list(self.info.map_frame) if self.info.map_frame else None},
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


def _edge_arrow(dl, edge, col, selected: bool) -> None:
    """A triangle on the image area's border pointing at a light outside it."""
    (x, y), (dx, dy) = edge
    tip = imgui.ImVec2(x + 12 * dx, y + 12 * dy)
    left = imgui.ImVec2(x - 8 * dy - 6 * dx, y + 8 * dx - 6 * dy)
    right = imgui.ImVec2(x + 8 * dy - 6 * dx, y - 8 * dx - 6 * dy)
    dl.add_triangle_filled(tip, left, right, col)
    if selected:
        dl.add_triangle(tip, left, right, imgui.IM_COL32(255, 255, 255, 255), 2.0)


def run_viewer(field: Field, options: ViewerOptions) -> dict:
    """Open the viewer on ``field``; returns the run's summary when it closes."""
    viewer = Viewer(field, options)
    try:
        return viewer.run()
    finally:
        viewer.close()
