"""``rif bench compress``: storage, certified added error and relight time of the
compressed-field codecs per preset (the measuring is ``app.bench.compress``)."""

from __future__ import annotations

import argparse
import os

from app.commands._common import add_json, emit, progress_enabled

DEFAULT_PRESETS = ("glossy-blob", "lambert-sphere", "coin", "steel-plate", "stiff")


def add_parser(benches: argparse._SubParsersAction) -> None:
    p = benches.add_parser(
        "compress", help="compressed fields: ratio vs half, certified error, relight ms",
        description="For each preset at its 2D-safe spacing: every codec's storage against the "
                    "raw half samples (and plain zstd of them), the certified added error (max, "
                    "p99) and relight ms per frame from the coded form beside the uncompressed "
                    "field, measured in the same run.",
    )
    add_json(p)
    p.add_argument("--scene", action="append", default=[], metavar="S",
                   help=f"a preset (repeat; default {', '.join(DEFAULT_PRESETS)})")
    p.add_argument("--codec", action="append", default=[], metavar="C",
                   help="a codec (repeat; default dct and lowrank)")
    p.add_argument("--resolution", default="96x72", metavar="WxH", help="image size (default 96x72)")
    p.add_argument("--max-added-error", type=float, default=1.0, metavar="G",
                   help="certified greylevels of added error (default 1)")
    p.add_argument("--frames", type=int, default=20, help="timed frames per case (default 20)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from app.bench.compress import measure_preset, table
    from app.commands.synth import parse_resolution
    from rif.errors import InputError
    from rif.store.certify import CODECS

    codecs = args.codec or list(CODECS)
    unknown = [c for c in codecs if c not in CODECS]
    if unknown:
        raise InputError(f"--codec must be one of {', '.join(CODECS)}, not {unknown[0]!r}")
    if args.frames < 1:
        raise InputError(f"--frames must be >= 1, not {args.frames}")
    if not args.max_added_error > 0:
        raise InputError(f"--max-added-error must be > 0, not {args.max_added_error}")
    resolution = parse_resolution(args.resolution)
    presets = args.scene or list(DEFAULT_PRESETS)
    load = os.getloadavg()[0]
    results = [measure_preset(name, resolution, codecs, args.max_added_error, args.frames, False)
               for name in tqdm(presets, desc="presets", disable=not progress_enabled(args))]
    figures = {"max_added_error": args.max_added_error, "resolution": list(resolution),
               "frames": args.frames, "cpus": os.cpu_count(),
               "load_average": [load, os.getloadavg()[0]], "presets": results}
    emit(args, figures, table(figures))
    return 0
