"""Pieces every subcommand shares: --json output, light arguments, number options,
progress."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable

from rif.core.lights import parse_directional, parse_light
from rif.io.jsonable import plain
from rif.numbers import NumberError, parse_integer, parse_number

# Greylevel tolerances beyond this are not a tolerance any more (255 is the whole range).
MAX_TOLERANCE = 1000.0


def number_type(lo: float | None = None, hi: float | None = None,
                lo_open: bool = False) -> Callable[[str], float]:
    """An argparse ``type=`` for a plain decimal in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``).

    argparse prints its message joined to the option: ``argument --tolerance: the
    value must be in (0, 1000], not '1e300'``.
    """
    def convert(text: str) -> float:
        try:
            return parse_number(text, "the value", lo, hi, lo_open)
        except NumberError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    convert.__name__ = "number"
    return convert


def integer_type(lo: int | None = None, hi: int | None = None) -> Callable[[str], int]:
    """An argparse ``type=`` for a whole number in ``[lo, hi]``."""
    def convert(text: str) -> int:
        try:
            return parse_integer(text, "the value", lo, hi)
        except NumberError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    convert.__name__ = "integer"
    return convert


TOLERANCE = number_type(0.0, MAX_TOLERANCE, lo_open=True)  # greylevels
SEED = integer_type(0, 2**32 - 1)  # what numpy's default_rng and Python's random take


def add_json(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def add_lights(parser: argparse.ArgumentParser, required: bool = True) -> None:
    parser.add_argument(
        "--light", action="append", default=[], metavar="Q,R[,Z][:I]",
        help="a point light at (q, r, z) (z = 0 on the qr plane, z < 0 behind it); I is a "
             "scalar or R,G,B intensity (default 1). Repeat for several lights.",
    )
    parser.add_argument(
        "--directional", action="append", default=[], metavar="X,Y,Z[:E]",
        help="a directional light: direction from the surface towards the light (z < 0), "
             "E its irradiance scale. Repeat for several.",
    )
    parser.set_defaults(_lights_required=required)


def lights_from(args: argparse.Namespace) -> list:
    from rif.errors import InputError

    lights = [parse_light(s) for s in args.light] + [parse_directional(s) for s in args.directional]
    if not lights and getattr(args, "_lights_required", True):
        raise InputError("give at least one --light Q,R[,Z][:I] or --directional X,Y,Z[:E]")
    return lights


def emit(args: argparse.Namespace, figures: dict, text: str) -> None:
    """Print ``figures`` as one JSON object with --json, else the human text."""
    if getattr(args, "json", False):
        json.dump(figures, sys.stdout, default=plain, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print(text)


def progress_enabled(args: argparse.Namespace) -> bool:
    """Progress goes to stderr (``rif.progress``: a bar on a terminal, periodic lines
    elsewhere), never with --json."""
    return not getattr(args, "json", False)
