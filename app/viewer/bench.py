"""``rif bench viewer``: frames per second of the viewer while a light is dragged.

The viewer runs on a 512x512 RGB field (``app.commands.bench.bench_field``, 16x16
lights) in a real window at zoom 1, with the panel. Every timed frame moves the
lights (as a drag does), so every frame relights: the uniforms change, the field
stays where it was uploaded. Reported for 1 and 8 lights (with 8: all of them moving
every frame, and one dragged among 8, where the viewer draws only the moving light
and adds the others' sum it drew once), each beside figures
measured in the same run on the same window: the frame rate with the lights still
(no relighting), the relight alone (``GLRelighter.render`` + ``glFinish``), and the
empty frame (clear + swap), the floor any frame pays. Without ``DISPLAY`` the bench
starts its own Xvfb (software GL: Mesa llvmpipe).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

LIGHT_COUNTS = (1, 8)
GOAL_FPS = 60.0  # the viewer's goal: >= 60 fps at 512x512 with one light on llvmpipe, 2 cores
JITTER = 0.25  # of a grid cell: each timed frame moves every light by this, back and forth


@contextlib.contextmanager
def _display() -> Iterator[str]:
    """The X display to open windows on: ``DISPLAY`` when set, else a private Xvfb."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    from .xvfb import xvfb_display

    with xvfb_display() as display:
        os.environ["DISPLAY"] = display  # this process opens the window itself
        try:
            yield display
        finally:
            del os.environ["DISPLAY"]


def _median_interval(tick, frames: int, warmup: int) -> float:
    """Median seconds per ``tick`` over ``frames`` after ``warmup`` (the GPU bench's timer)."""
    from app.bench.timing import median_ms

    return median_ms(tick, frames, warmup) / 1e3


def _case(viewer, lights: list, frames: int, warmup: int, moving: str = "all") -> dict:
    """``moving``: ``"all"`` lights move every frame, or ``"one"`` (a drag of light 0)."""
    state = viewer.state
    state.lights.clear()
    for light in lights:
        state.add_light(position=list(light.position), intensity=float(light.intensity[0]))
    step = JITTER * state.field.grid.dq
    sign = [1.0]
    movers = range(len(lights)) if moving == "all" else range(1)

    def dragging() -> None:
        for k in movers:
            state.select_light(k)
            q, r, _ = state.lights[k].position
            state.move_light(q + sign[0] * step, r)
        sign[0] = -sign[0]
        viewer.tick(1 / 60)

    dragged = _median_interval(dragging, frames, warmup)
    still = _median_interval(lambda: viewer.tick(1 / 60), frames, warmup)
    ctx, gl = viewer.ctx, viewer.source.gl
    rif_lights = state.rif_lights()

    def relight() -> None:
        gl.render(rif_lights)
        ctx.finish()

    relight_s = _median_interval(relight, frames, warmup) if gl is not None else None
    return {"lights": len(lights), "moving": moving if len(lights) > 1 else "all",
            "fps": 1.0 / dragged, "frame_ms": 1e3 * dragged,
            "still_fps": 1.0 / still, "still_frame_ms": 1e3 * still,
            "relight_ms": None if relight_s is None else 1e3 * relight_s,
            "relight_path": viewer.source.path, "variant": viewer.source.variant}


def _empty_frame_ms(viewer, frames: int, warmup: int) -> float:
    ctx, window = viewer.ctx, viewer.window

    def empty() -> None:
        window.poll()
        ctx.screen.use()
        ctx.clear(0.0, 0.0, 0.0, 1.0)
        window.swap()

    return 1e3 * _median_interval(empty, frames, warmup)


def run_bench(size: int = 512, light_counts: tuple[int, ...] = LIGHT_COUNTS, frames: int = 200,
              warmup: int = 20, precision: str = "half", variant: str = "auto") -> dict:
    """Viewer fps at ``size`` x ``size`` with each light count; a JSON-ready dict."""
    from app.bench.workload import bench_field, bench_lights
    from app.extras import require

    require("viewer", "rif bench viewer")
    from .loop import PANEL_WIDTH, Viewer, ViewerOptions

    field, field_name = bench_field("synthetic", size, False)
    load_before = os.getloadavg()[0]
    with _display() as display:
        viewer = Viewer(field, ViewerOptions(width=size + PANEL_WIDTH, height=size, vsync=False,
                                             precision=precision, variant=variant))
        try:
            cases = [_case(viewer, bench_lights(field, n), frames, warmup, moving)
                     for n in light_counts for moving in (("all", "one") if n > 1 else ("all",))]
            empty = _empty_frame_ms(viewer, frames, warmup)
            info = {"renderer": viewer.ctx.info["GL_RENDERER"],
                    "gl_version": viewer.ctx.info["GL_VERSION"],
                    "window": list(viewer.window.window_size),
                    "zoom": viewer._layout.zoom if viewer._layout else None,
                    "gl_errors": len(viewer.gl_errors)}
        finally:
            viewer.close()
    for case in cases:
        case["ratio_to_empty_frame"] = case["frame_ms"] / empty
    one = next((c for c in cases if c["lights"] == 1), None)  # the goal's case
    return {
        "bench": "viewer", "field": field_name, "resolution": [size, size], "channels": 3,
        "grid": [field.grid.nq, field.grid.nr], "precision": precision,
        "variant": cases[0]["variant"] if cases else variant, "frames": frames,
        "warmup": warmup, "display": display, **info, "cpus": os.cpu_count(),
        "llvmpipe_threads": os.environ.get("LP_NUM_THREADS", "default (one per CPU)"),
        "load_average": [load_before, os.getloadavg()[0]],
        "empty_frame_ms": empty, "cases": cases,
        "goal": {"fps_1_light": GOAL_FPS, "at": [512, 512],
                 "met": None if one is None or size != 512 else one["fps"] >= GOAL_FPS},
        "method": "median frame interval; every timed frame moves each light (moving "
                  f"'all') or light 0 ('one') by {JITTER} grid cell, so each frame "
                  "relights; still_fps: the "
                  "same frames without moving lights; relight_ms: GLRelighter.render + "
                  "glFinish; empty_frame_ms: clear + swap of the same window",
    }


def format_table(figures: dict) -> str:
    """The human-readable form of :func:`run_bench`'s figures."""
    lines = [f"viewer at {figures['resolution'][0]}x{figures['resolution'][1]} RGB, "
             f"{figures['grid'][0]}x{figures['grid'][1]} lights, {figures['precision']} "
             f"{figures['variant']}, {figures['renderer']}, {figures['cpus']} CPUs, load "
             f"{figures['load_average'][0]:.1f}-{figures['load_average'][1]:.1f}",
             f"empty frame (clear + swap): {figures['empty_frame_ms']:.2f} ms",
             "lights  moving  fps (moving)  frame ms  fps (still)  relight ms  x empty frame"]
    for c in figures["cases"]:
        relight = "-" if c["relight_ms"] is None else f"{c['relight_ms']:.2f}"
        lines.append(f"{c['lights']:6d}  {c['moving']:>6}  {c['fps']:12.1f}  "
                     f"{c['frame_ms']:8.2f}  {c['still_fps']:11.1f}  {relight:>10}  "
                     f"{c['ratio_to_empty_frame']:13.1f}")
    goal = figures["goal"]
    verdict = {True: "met", False: "not met", None: "not measured (another size)"}
    lines.append(f"goal >= {goal['fps_1_light']:g} fps with 1 light at 512x512: "
                 f"{verdict[goal['met']]}")
    return "\n".join(lines)


def add_parser(benches) -> None:
    """Add ``rif bench viewer`` to ``rif bench``'s sub-parsers (app/commands/bench.py)."""
    p = benches.add_parser(
        "viewer", help="viewer fps at 512x512 with 1 and 8 moving lights (own Xvfb without "
                       "DISPLAY)", description=__doc__)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--frames", type=int, default=120, help="timed frames per case (120)")
    p.add_argument("--size", type=int, default=512, help="field width = height (512)")
    p.add_argument("--precision", choices=("half", "float"), default="half")
    p.add_argument("--variant", choices=("auto", "hardware", "exact"), default="auto")
    p.set_defaults(func=run_cli)


def run_cli(args) -> int:
    from app.commands._common import emit
    from rif.errors import InputError

    if args.frames < 1 or args.size < 16:
        raise InputError(f"--frames must be >= 1 and --size >= 16, not {args.frames}, {args.size}")
    figures = run_bench(size=args.size, frames=args.frames, warmup=min(10, args.frames),
                        precision=args.precision, variant=args.variant)
    emit(args, figures, format_table(figures))
    return 0
