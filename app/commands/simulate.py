"""``rif simulate SCENE -o FOLDER``: photograph a preset with a simulated camera.

Writes a capture folder (images + ``lights.lp`` or ``lights.csv``) as a real rig would:
shot and read noise, 8/16-bit rounding or float, sRGB/gamma/linear encoding, saturated
highlights, optional exposure brackets. ``--json`` prints the ``rif import`` options
that read it back (camera, response, I_max).
"""

from __future__ import annotations

from pathlib import Path

from rif.errors import InputError

from ._common import add_json, emit, progress_enabled


def register(subparsers) -> None:
    from rif.capture.simulate import FORMATS, KINDS

    p = subparsers.add_parser("simulate", help="photograph a preset as a capture folder", description=__doc__)
    p.add_argument("scene", help="preset name or scene .toml")
    p.add_argument("-o", "--out", required=True, help="capture folder to write")
    p.add_argument("--kind", choices=KINDS, default="grid", help="where the lights are (default grid)")
    p.add_argument("--count", type=int, default=100, help="lights for random, directions, dome (default 100)")
    p.add_argument("--format", choices=tuple(FORMATS), default="png", help="image format (default png)")
    p.add_argument("--bits", type=int, choices=(8, 16, 32), default=None,
                   help="8 or 16 bit codes, 32 = float (default: 8 for jpeg, 32 for exr, else 16)")
    p.add_argument("--response", default="srgb", help="srgb (default), linear or gamma:G")
    p.add_argument("--full-well", type=float, default=20000.0, help="electrons at the top code (shot noise)")
    p.add_argument("--read-noise", type=float, default=2e-4, help="read noise, fraction of the top code")
    p.add_argument("--brackets", default="1", metavar="K1,K2,...",
                   help="relative exposures drawn per image (default 1); recorded in EXIF or the CSV")
    p.add_argument("--light-file", choices=("lp", "csv"), default="lp", help="light file to write")
    p.add_argument("--dome-radius", type=float, default=4.0, help="radius of a dome capture (default 4)")
    p.add_argument("--spacing", type=float, default=None,
                   help="light spacing of the grid (and jittered) kinds (default: the scene's grid)")
    p.add_argument("--resolution", default=None, metavar="WxH", help="image size (default: the scene's)")
    p.add_argument("--seed", type=int, default=0, help="noise and light placement seed (default 0)")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from rif.capture.radiometry import parse_response
    from rif.capture.simulate import CameraModel, simulate_capture

    from .synth import load_with_resolution

    bits = args.bits or {"jpeg": 8, "exr": 32}.get(args.format, 16)
    try:
        brackets = tuple(float(x) for x in args.brackets.split(","))
    except ValueError:
        raise InputError(f"--brackets must be numbers like 0.5,1,2, not {args.brackets!r}") from None
    if not all(b > 0 for b in brackets):
        raise InputError(f"--brackets must all be > 0, not {args.brackets!r}")
    if args.count < 3:
        raise InputError(f"--count must be >= 3, not {args.count}")
    scene = load_with_resolution(args.scene, args.resolution)
    if args.spacing is not None:
        from rif.core.field import LightGrid

        scene = scene.with_grid(LightGrid.covering(scene.grid.q_range, scene.grid.r_range, args.spacing))
    cam = CameraModel(bits=bits, response=parse_response(args.response), full_well=args.full_well,
                      read_noise=args.read_noise)
    desc = simulate_capture(scene, Path(args.out), args.kind, args.format, cam, np.random.default_rng(args.seed),
                            count=args.count, brackets=brackets, light_file=args.light_file,
                            dome_radius=args.dome_radius, progress=progress_enabled(args))
    emit(args, desc, f"wrote {desc['images']} {args.format} images and {desc['light_file']}\n"
                     f"import with: rif import {args.out} -o FIELD.exr {' '.join(desc['import_args'])}")
    return 0
