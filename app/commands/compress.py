"""``rif compress FIELD -o OUT.rifz --codec dct|lowrank --max-added-error G``: compress a
field with a certified added error.

The samples are coded by a per-pixel block DCT over (q, r) (``dct``, ``--block``
lights per block side) or a per-tile low rank over the lights (``lowrank``,
``--tile`` pixels per tile side); the writer decodes the result and measures the
added error on every sample, re-coding until its maximum is at most G greylevels
(``g = 255 E / I_max``). The file records the codec, its parameters and the measured
max, p99 and mean. ``rif relight`` relights a ``.rifz`` file from its coded form.
"""

from __future__ import annotations

import os
import time

from app.commands._common import add_json, emit, progress_enabled
from rif.io.fieldfile import read_field

DEFAULT_MAX_ADDED_ERROR = 1.0


def add_codec_options(parser, *, required: bool) -> None:
    """``--codec`` (required or optional), ``--max-added-error``, ``--block``, ``--tile``."""
    from rif.store.certify import CODECS

    parser.add_argument("--codec", choices=tuple(CODECS), required=required, default=None,
                        help="dct (per-pixel block DCT over q, r) or lowrank (per-tile SVD)"
                             + ("" if required else "; writes a compressed .rifz field"))
    parser.add_argument("--max-added-error", type=float, default=DEFAULT_MAX_ADDED_ERROR, metavar="G",
                        help=f"greylevels of added error allowed on any sample (default "
                             f"{DEFAULT_MAX_ADDED_ERROR:g})")
    parser.add_argument("--block", type=int, default=None, help="dct: block side in lights (default 16)")
    parser.add_argument("--tile", type=int, default=None, help="lowrank: tile side in pixels (default 8)")


def codec_options(args) -> dict:
    """The codec options given on the command line (only those the codec takes)."""
    from rif.errors import InputError

    given = {name: getattr(args, name) for name in ("block", "tile") if getattr(args, name) is not None}
    wanted = {"dct": "block", "lowrank": "tile"}[args.codec]
    extra = set(given) - {wanted}
    if extra:
        raise InputError(f"--{extra.pop()} does not apply to --codec {args.codec} (it takes --{wanted})")
    return given


def compress_and_write(field, args, out: str) -> dict:
    """Compress ``field`` as the options say, write ``out`` and return the figures."""
    from rif.store.compressed import CompressedField
    from rif.store.file import write_compressed

    start = time.perf_counter()
    cf = CompressedField.from_field(field, args.codec, args.max_added_error,
                                    progress=progress_enabled(args), **codec_options(args))
    seconds = time.perf_counter() - start
    write_compressed(out, cf)
    file_bytes = os.path.getsize(out)
    return {"out": str(out), "codec": cf.coded.codec,
            "block": cf.coded.params.get("block"), "tile": cf.coded.params.get("tile"),
            "certificate": cf.certificate.as_dict(), "payload_bytes": cf.coded.nbytes,
            "file_bytes": file_bytes, "raw_half_bytes": cf.raw_half_bytes,
            "ratio_to_half": cf.ratio_to_half, "file_ratio_to_half": cf.raw_half_bytes / file_bytes,
            "reader_bytes": int(cf.reader.nbytes), "compress_seconds": seconds}


def describe(figures: dict) -> str:
    c = figures["certificate"]
    return (f"wrote {figures['out']}: {figures['codec']}, {figures['payload_bytes']} bytes of samples "
            f"({figures['ratio_to_half']:.1f}x smaller than raw half), added error max "
            f"{c['measured_max']:.3f} / p99 {c['measured_p99']:.3f} greylevels (certified <= "
            f"{c['max_added_error']:g}), {figures['compress_seconds']:.1f} s")


def register(subparsers) -> None:
    p = subparsers.add_parser("compress", help="compress a field with a certified added error",
                              description=__doc__)
    p.add_argument("field", help="field file (.exr)")
    p.add_argument("-o", "--out", required=True, help="compressed field to write (.rifz)")
    add_codec_options(p, required=True)
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    field = read_field(args.field)
    figures = compress_and_write(field, args, args.out)
    figures["field"] = str(args.field)
    emit(args, figures, describe(figures))
    return 0
