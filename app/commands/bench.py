"""``rif bench``: benchmarks. Figures, never pass/fail; every time is reported beside a
floor measured in the same run (docs/design.md §6).

Sub-commands live in ``BENCHES`` (name -> register function); each adds its own
parser with ``set_defaults(func=...)``. ``rif bench gpu`` times the GL relighter
against the NumPy reference and the machine's memory-bandwidth floor; ``rif bench
report`` measures error against run time for every configuration (``app.bench.report``) and
writes ``report.md``, ``report.json`` and the plots.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from app.bench.timing import COPY_BYTES, COPY_REPEATS, copy_bandwidth, median_ms
from app.bench.workload import bench_field, bench_lights
from app.commands._common import add_json, emit, integer_type, progress_enabled

GPU_CASES = [(p, v) for p in ("half", "float") for v in ("hardware", "exact")]
LIGHT_COUNTS = (1, 4, 16)
BYTES_PER_SAMPLE = {"half": 2, "float": 4}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "bench", help="benchmarks: GL vs NumPy vs the memory floor",
        description="Benchmarks; figures only (never pass/fail). See `rif bench NAME -h`.",
    )
    benches = parser.add_subparsers(dest="bench_command", title="benchmarks",
                                    metavar="{" + ",".join(BENCHES) + "}")
    benches.required = True
    for add in BENCHES.values():
        add(benches)


# ---------------------------------------------------------------------------- gpu
def _register_gpu(benches: argparse._SubParsersAction) -> None:
    p = benches.add_parser(
        "gpu", help="GL ms/frame (1, 4, 16 lights; half/float; hardware/exact) vs NumPy and "
                    "the memory floor",
        description="Relight glossy-blob at 512x512 RGB with a 16x16 light grid: GL ms per "
                    "frame (median after warm-up, glFinish per frame) and the NumPy reference, "
                    "each as a ratio to the time to stream the bytes one frame must read (four "
                    "samples per light) at the bandwidth measured on the spot.",
    )
    add_json(p)
    p.add_argument("--quick", action="store_true",
                   help="a smoke run: 128x128 and 10 frames (figures not comparable)")
    p.add_argument("--frames", type=integer_type(1, None), default=None, help="timed frames per case (default 50)")
    p.add_argument("--field", choices=("glossy-blob", "synthetic"), default="glossy-blob",
                   help="the field: the glossy-blob preset (synthesised now) or smooth "
                        "synthetic data (no scene code)")
    p.set_defaults(func=run_gpu)


def run_gpu(args: argparse.Namespace) -> int:
    from rif.errors import InputError

    frames = args.frames if args.frames is not None else (10 if args.quick else 50)
    if frames < 1:
        raise InputError(f"--frames must be >= 1, not {frames}")
    size = 128 if args.quick else 512
    warmup = 2 if args.quick else 5
    field, field_name = bench_field(args.field, size, progress_enabled(args))
    load_before = os.getloadavg()[0]
    bandwidth = copy_bandwidth()
    h, w, c = field.shape
    lights_for = {n: bench_lights(field, n) for n in LIGHT_COUNTS}

    def floor(n: int, precision: str) -> tuple[int, float]:
        nbytes = 4 * n * h * w * c * BYTES_PER_SAMPLE[precision]
        return nbytes, nbytes / bandwidth * 1e3

    from rif.gl.context import GLUnavailable

    cases, gl_info = [], {}
    try:
        gl_cases, gl_info = time_gl(field, lights_for, frames, warmup)
    except GLUnavailable as exc:  # still report NumPy; a shader error is a failure
        gl_cases, gl_info = [], {"gl_unavailable": " ".join(str(exc).split())}
    cases += gl_cases
    cases += time_numpy(field, lights_for, frames, warmup)
    for case in cases:
        case["bytes"], case["floor_ms"] = floor(case["lights"], case["precision"])
        case["ratio_to_floor"] = case["ms"] / case["floor_ms"]
    capture = None
    if "gl_unavailable" not in gl_info:  # GL capture: samples/s beside the NumPy truth's
        from rif.gl.capture import capture_benchmark

        capture = capture_benchmark(lights=16 if args.quick else 256,
                                    resolution=(64, 48) if args.quick else None)
    figures = {
        "field": field_name, "resolution": [w, h], "channels": c,
        "grid": [field.grid.nq, field.grid.nr], "quick": bool(args.quick),
        "frames": frames, "warmup": warmup, **gl_info,
        "cpus": os.cpu_count(), "load_average": [load_before, os.getloadavg()[0]],
        "bandwidth_gbs": bandwidth / 1e9,
        "bandwidth_method": f"numpy copy of {COPY_BYTES >> 20} MiB, median of {COPY_REPEATS}, "
                            "counting read + write (STREAM copy)",
        "floor_ms": floor(1, "float")[1],
        "floor_definition": "4 samples per light x H x W x C x bytes per sample, streamed "
                            "at bandwidth_gbs; floor_ms is one light at float32, each case "
                            "has its own",
        "cases": cases,
        "goals": goals(cases),
        "capture": capture,
    }
    emit(args, figures, gpu_table(figures))
    return 0


def time_gl(field, lights_for: dict, frames: int, warmup: int) -> tuple[list, dict]:
    """GL ms/frame per (precision, variant, light count): render + ctx.finish()."""
    from rif.gl.context import create_context
    from rif.gl.relighter import GLRelighter

    ctx = create_context()
    cases = []
    try:
        for precision, variant in GPU_CASES:
            with GLRelighter(field, ctx=ctx, precision=precision, variant=variant) as gl:
                for n, lights in lights_for.items():
                    def step(gl=gl, lights=lights):
                        gl.render(lights)
                        ctx.finish()
                    ms = median_ms(step, frames, warmup)
                    cases.append({"backend": "gl", "variant": variant, "precision": precision,
                                  "lights": n, "ms": ms, "textures": len(gl.chunks)})
        info = {"renderer": ctx.info["GL_RENDERER"], "gl_version": ctx.info["GL_VERSION"]}
    finally:
        ctx.release()
    return cases, info


def time_numpy(field, lights_for: dict, frames: int, warmup: int) -> list:
    """The NumPy reference (float32 arithmetic) for the same lights."""
    from rif.core.relight import NumpyRelighter

    ref = NumpyRelighter(field, dtype=np.float32)
    return [{"backend": "numpy", "variant": "reference", "precision": "float", "lights": n,
             "ms": median_ms(lambda lights=lights: ref.relight(lights), frames, warmup)}
            for n, lights in lights_for.items()]


def goals(cases: list) -> dict:
    """The issue's goals, reported (never asserted)."""
    def find(backend, variant, precision, n):
        return next((c for c in cases if (c["backend"], c["variant"], c["precision"], c["lights"])
                     == (backend, variant, precision, n)), None)

    out = {}
    gl1 = find("gl", "hardware", "half", 1)
    if gl1:
        out["gl_1_light_half_hardware_ratio"] = gl1["ratio_to_floor"]
        out["gl_1_light_half_hardware_within_2x"] = gl1["ratio_to_floor"] <= 2
    np1 = find("numpy", "reference", "float", 1)
    out["numpy_float32_1_light_ratio"] = np1["ratio_to_floor"]
    out["numpy_float32_within_3x"] = all(c["ratio_to_floor"] <= 3 for c in cases
                                         if c["backend"] == "numpy")
    scaling = {}
    for c in cases:
        if c["lights"] == 16:
            one = find(c["backend"], c["variant"], c["precision"], 1)
            scaling[f"{c['backend']}-{c['variant']}-{c['precision']}"] = c["ms"] / one["ms"]
    out["ms_16_over_1_lights"] = scaling
    out["16_lights_no_worse_than_linear"] = all(v <= 16 for v in scaling.values())
    return out


def gpu_table(f: dict) -> str:
    w, h = f["resolution"]
    lines = [
        f"rif bench gpu: {f['field']} {w}x{h} C={f['channels']}, {f['grid'][0]}x{f['grid'][1]} "
        f"lights, median of {f['frames']} frames",
        f"GL: {f.get('renderer', f.get('gl_unavailable'))}",
        f"memory bandwidth {f['bandwidth_gbs']:.2f} GB/s ({f['bandwidth_method']}); "
        f"load average {f['load_average'][0]:.2f} -> {f['load_average'][1]:.2f} "
        f"on {f['cpus']} CPUs",
        "",
        f"{'backend':8} {'variant':10} {'precision':9} {'lights':>6} {'ms':>9} {'floor ms':>9} "
        f"{'ratio':>7}",
    ]
    for c in f["cases"]:
        lines.append(f"{c['backend']:8} {c['variant']:10} {c['precision']:9} {c['lights']:>6} "
                     f"{c['ms']:>9.3f} {c['floor_ms']:>9.3f} {c['ratio_to_floor']:>7.2f}")
    g = f["goals"]
    lines.append("")
    if "gl_1_light_half_hardware_ratio" in g:
        lines.append(f"goal GL 1 light half hardware <= 2x floor: "
                     f"{g['gl_1_light_half_hardware_ratio']:.2f}x")
    lines.append(f"goal NumPy float32 <= 3x floor: {g['numpy_float32_1_light_ratio']:.2f}x "
                 "(1 light)")
    worst = max(g["ms_16_over_1_lights"].values())
    lines.append(f"goal 16 lights <= 16x one light: worst {worst:.2f}x")
    cap = f.get("capture")
    if cap:
        lines.append(f"GL capture ({cap['scene']} {cap['width']}x{cap['height']}, {cap['lights']} "
                     f"lights): {cap['gl_samples_per_second']:.0f} samples/s vs NumPy truth "
                     f"{cap['numpy_samples_per_second']:.0f} samples/s ({cap['speedup']:.2f}x), "
                     f"max error {cap['max_error_over_i_max']:.2e} I_max")
    return "\n".join(lines)


def _register_viewer(benches: argparse._SubParsersAction) -> None:
    from app.viewer.bench import add_parser  # no glfw/imgui import until it runs

    add_parser(benches)


def _register_report(benches: argparse._SubParsersAction) -> None:
    from app.commands.bench_report import add_parser  # rif bench report (app.bench.report)

    add_parser(benches)


def _register_compress(benches: argparse._SubParsersAction) -> None:
    from app.commands.bench_compress import add_parser  # rif bench compress (app.bench.compress)

    add_parser(benches)


BENCHES = {"gpu": _register_gpu, "viewer": _register_viewer, "report": _register_report,
           "compress": _register_compress}
