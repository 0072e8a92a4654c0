"""Pieces every subcommand shares: --json output, light arguments, progress."""

from __future__ import annotations

import argparse
import json
import sys


from rif.io.jsonable import plain
from rif.core.lights import parse_directional, parse_light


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
