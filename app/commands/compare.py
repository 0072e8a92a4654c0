"""``rif compare A.exr B.exr``: greylevel error of image A against reference B."""

from __future__ import annotations

from rif.errors import InputError
from rif.io.images import read_image
from rif.core.metrics import DEFAULT_TOLERANCE, compare

from ._common import TOLERANCE, add_json, emit, number_type


def register(subparsers) -> None:
    p = subparsers.add_parser("compare", help="greylevel error between two EXR images",
                              description=__doc__)
    p.add_argument("a", help="image to judge (.exr)")
    p.add_argument("b", help="reference image (.exr)")
    p.add_argument("--imax", type=number_type(0.0, 1e12, lo_open=True), default=None,
                   help="exposure of greylevel 255 (default: the reference's rif.imax attribute)")
    p.add_argument("--tolerance", type=TOLERANCE, default=DEFAULT_TOLERANCE,
                   help="tolerance in greylevels (default 16)")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    a, imax_a = read_image(args.a)
    b, imax_b = read_image(args.b)
    i_max = args.imax if args.imax is not None else (imax_b or imax_a)
    if i_max is None:
        raise InputError("neither image records rif.imax: give --imax")
    stats = compare(a, b, i_max, tolerance=args.tolerance)
    figures = dict(stats.as_dict(), i_max=i_max)
    text = (f"max {stats.max:.4g}  p99 {stats.p99:.4g}  mean {stats.mean:.4g} greylevels; "
            f"{100 * stats.over_fraction:.2f}% of {stats.pixels} pixels over {args.tolerance:g} "
            f"(I_max {i_max:g}); worst pixel (row, col) {stats.worst_pixel}")
    emit(args, figures, text)
    return 0
