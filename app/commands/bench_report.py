"""``rif bench report``: error against run time and storage of every configuration.

The parser and the run function of the ``report`` benchmark (``app.commands.bench``
registers it in ``BENCHES``). The measuring is ``app.bench.report``; the files are
``app.bench.report_files``; timing and the bandwidth floor are ``rif bench gpu``'s helpers.
"""

from __future__ import annotations

import argparse

from app.commands._common import SEED, TOLERANCE, add_json, emit, integer_type, progress_enabled


def add_parser(benches: argparse._SubParsersAction) -> None:
    p = benches.add_parser(
        "report", help="error vs run time vs storage of every configuration, per scene preset",
        description="For each scene preset: light-grid spacings 0.5x/1x/2x the 2D-safe bound "
                    "and the paper's Eq. (3) bound; NumPy float64/float32 and GL hardware/exact "
                    "with half/float storage; on-plane, off-plane (depth exact, auto, N layers) "
                    "and directional lights; 1, 4 and 16 lights per frame; the PTM and HSH "
                    "baselines. Each: error against the float64 truth over random novel lights, "
                    "median ms per frame against the memory floor, storage. Writes report.md, "
                    "report.json and PNG plots into --out; prints the headline (or --json).",
    )
    add_json(p)
    p.add_argument("--scene", action="append", default=[], metavar="S",
                   help="a preset (repeat for several; default every preset, glossy-blob "
                        "with --quick)")
    p.add_argument("--out", default="out/report", help="output folder (default out/report)")
    p.add_argument("--quick", action="store_true",
                   help="a small subset (one scene, 64 px wide, fewer depth modes, counts and "
                        "baselines; under 3 minutes on 2 cores)")
    p.add_argument("--width", type=integer_type(1, None), default=None,
                   help="report image width in pixels (default half the scene's; 64 quick)")
    p.add_argument("--max-axis", type=integer_type(2, None), default=None,
                   help="most light samples per grid axis (default 151; 101 quick): finer "
                        "spacings are widened together and reported as capped")
    p.add_argument("--frames", type=integer_type(1, None), default=50,
                   help="random novel lights (frames) per configuration (>= 50)")
    p.add_argument("--timing-frames", type=integer_type(1, None), default=None,
                   help="timed frames per configuration (default 20; 5 quick)")
    p.add_argument("--tolerance", type=TOLERANCE, default=16.0, help="greylevels (default 16)")
    p.add_argument("--seed", type=SEED, default=2002, help="seed of the novel lights")
    p.add_argument("--no-gl", action="store_true",
                   help="leave the GL methods out (kept in the tables as unavailable)")
    p.add_argument("--no-extreme", action="store_true", help="skip the extreme-case section")
    p.add_argument("--readme", default=None, metavar="README.md",
                   help="also refresh the headline block between the report markers of this "
                        "file (glossy-blob)")
    p.set_defaults(func=run)


def options(args: argparse.Namespace):
    """The ``ReportOptions`` the arguments ask for."""
    from rif.errors import InputError
    from app.bench.report import ReportOptions
    from rif.scenes.scene import list_presets

    scenes = tuple(args.scene) or (("glossy-blob",) if args.quick else tuple(list_presets()))
    known = set(list_presets())
    for name in scenes:
        if name not in known:
            raise InputError(f"--scene {name!r} is not a preset; choose from {sorted(known)}")
    kw = {"frames": args.frames, "tolerance": args.tolerance, "seed": args.seed,
          "gl": not args.no_gl, "progress": progress_enabled(args)}
    for key, value in (("width", args.width), ("max_axis", args.max_axis),
                       ("timing_frames", args.timing_frames)):
        if value is not None:
            kw[key] = value
    if args.quick:
        return ReportOptions.quick_subset(scenes, **kw)
    return ReportOptions(scenes=scenes, **kw)


def run(args: argparse.Namespace) -> int:
    from app.bench.timing import copy_bandwidth, median_ms
    from app.bench.report import run_report
    from app.bench.report_files import headline_table, write_report

    opts = options(args)
    figures = run_report(opts, timer=median_ms, bandwidth=copy_bandwidth,
                         extreme=not args.no_extreme)
    files = write_report(figures, args.out, readme=args.readme)
    lead = "glossy-blob" if "glossy-blob" in figures["scenes"] else opts.scenes[0]
    text = "\n".join([
        f"rif bench report: {len(figures['configs'])} configurations over "
        f"{len(opts.scenes)} scene(s) in {figures['seconds']:.0f} s; wrote "
        + ", ".join(str(f) for f in files), "", f"{lead}:", *headline_table(figures, lead)])
    emit(args, {"out": str(args.out), "files": [str(f) for f in files], **figures}, text)
    return 0
