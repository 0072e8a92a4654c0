"""``rif import CAPTURE -o FIELD.exr``: photographs + a light file -> a field.

CAPTURE is a folder holding one light file (``.lp``, ``.csv`` or ``.json``) and the
images it names, or that light file itself. Lights on a regular lattice become the
field as decoded; scattered lights are resampled onto a regular grid and the
leave-one-out error is reported (``--error-map`` writes it as a PNG).
"""

from __future__ import annotations

import time

import numpy as np

from rif.errors import InputError

from ._common import add_json, emit, progress_enabled


def register(subparsers) -> None:
    p = subparsers.add_parser("import", help="import a capture (photos + light file) as a field",
                              description=__doc__)
    p.add_argument("capture", help="capture folder, or its .lp/.csv/.json light file")
    p.add_argument("-o", "--out", required=True, help="field file to write (.exr)")
    g = p.add_argument_group("lights")
    g.add_argument("--lights", choices=("auto", "positions", "directions"), default="auto",
                   help="what the light file's vectors are (auto: .lp directions, CSV/JSON positions)")
    g.add_argument("--centre", default="0,0,0", metavar="X,Y,Z",
                   help="object centre (world frame): origin of directions, offset of positions")
    g.add_argument("--light-plane", type=float, default=None, metavar="Z",
                   help="directions: point lights where they meet the plane z = Z")
    g.add_argument("--dome-radius", type=float, default=None, metavar="R",
                   help="directions: point lights on a sphere of radius R about --centre")
    g.add_argument("--dome-as", choices=("directions", "tangent"), default="directions",
                   help="a dome becomes a directional field (default) or a grid on its tangent plane")
    r = p.add_argument_group("radiometry")
    r.add_argument("--response", default="srgb", help="srgb (default), linear or gamma:G")
    r.add_argument("--black", type=float, default=0.0, help="black level in the files' codes (default 0)")
    r.add_argument("--saturation", type=float, default=0.98,
                   help="codes at or above this fraction of the top code are saturated (default 0.98)")
    r.add_argument("--exposure", choices=("auto", "exif", "file", "none"), default="auto",
                   help="per-image exposure normalisation (auto: light-file column, else EXIF, else none)")
    r.add_argument("--i-max", type=float, default=1.0,
                   help="the exposure the top code at the first image's exposure stands for (default 1)")
    c = p.add_argument_group("camera (pixel centres at integer coordinates, OpenCV)")
    c.add_argument("--K", default=None, metavar="FX,FY,CX,CY", help="intrinsics in pixels")
    c.add_argument("--fov", type=float, default=None, help="horizontal field of view, degrees")
    c.add_argument("--sensor-width", type=float, default=None, metavar="MM",
                   help="sensor width in mm, with the images' EXIF focal length")
    c.add_argument("--camera-centre", default="0,0,0", metavar="X,Y,Z", help="camera centre (world frame)")
    s = p.add_argument_group("resampling (scattered lights)")
    s.add_argument("--spacing", default="auto",
                   help="grid spacing: a number, or auto (with --brdf/--zmin: the 2D-safe bound, for a "
                        "directional field in (u, v) the bound over z_min; else the capture's density, "
                        "sqrt(hull area / N))")
    s.add_argument("--brdf", default=None, metavar="SPEC", help="the object's BRDF, for --spacing auto")
    s.add_argument("--zmin", type=float, default=None, help="nearest depth from the light plane, with --brdf")
    s.add_argument("--tolerance", type=float, default=16.0, help="greylevels, with --brdf (default 16)")
    s.add_argument("--interpolator", choices=("auto", "linear", "rbf"), default="auto",
                   help="thin-plate RBF (lower leave-one-out error, measured) or Delaunay-linear (streams, "
                        "convex); auto: RBF when its coefficients fit 512 MiB")
    s.add_argument("--resample", choices=("auto", "always"), default="auto",
                   help="auto: a full regular lattice is kept as is; always: resample it too")
    p.add_argument("--error-map", default=None, metavar="PNG",
                   help="write the per-pixel leave-one-out error (greylevels, 1 per level) as a PNG")
    p.add_argument("--saturation-map", default=None, metavar="PNG",
                   help="write how many images saturated each pixel as a PNG")
    add_json(p)
    p.set_defaults(func=run)


def options_from(args):
    from rif.capture.camera import parse_floats
    from rif.capture.importer import ImportOptions
    from rif.capture.radiometry import Radiometry, parse_response

    spacing = None
    if (args.brdf is None) != (args.zmin is None):
        raise InputError("--brdf and --zmin go together (the bound needs both)")
    if args.spacing != "auto":
        try:
            spacing = float(args.spacing)
        except ValueError:
            raise InputError(f"--spacing must be a number or auto, not {args.spacing!r}") from None
    return ImportOptions(
        lights=args.lights, centre=parse_floats(args.centre, 3, "--centre"), light_plane=args.light_plane,
        dome_radius=args.dome_radius, dome_as=args.dome_as,
        radiometry=Radiometry(parse_response(args.response), args.black, args.saturation),
        exposure=args.exposure, i_max=args.i_max,
        K=parse_floats(args.K, 4, "--K") if args.K else None, fov_deg=args.fov,
        sensor_width_mm=args.sensor_width, camera_centre=parse_floats(args.camera_centre, 3, "--camera-centre"),
        spacing=spacing, bound=(args.brdf, args.zmin, args.tolerance) if args.brdf else None,
        interpolator=args.interpolator, resample=args.resample, progress=progress_enabled(args))


def _write_map(path: str, values: np.ndarray) -> None:
    from PIL import Image

    from rif.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        Image.fromarray(np.clip(np.rint(values), 0, 255).astype(np.uint8)).save(tmp, format="PNG")


def run(args) -> int:
    from rif.io.rtiformats import fitted_format

    if fitted_format(args.capture) is not None:  # a .ptm, .rti or relight folder
        from .import_fitted import import_fitted

        return import_fitted(args)
    from rif.capture.importer import import_capture
    from rif.io.fieldfile import write_field

    for name in ("out", "error_map", "saturation_map"):
        value = getattr(args, name)
        if value is not None and not value.lower().endswith((".exr", ".png")[name != "out"]):
            raise InputError(f"--{name.replace('_', '-')} must end in {('.exr', '.png')[name != 'out']}, not {value!r}")
    start = time.perf_counter()
    result = import_capture(args.capture, options_from(args))
    seconds = time.perf_counter() - start
    if args.error_map and result.loo is None:
        raise InputError("--error-map: this capture is a regular lattice (no resampling, no leave-one-out error)")
    write_field(args.out, result.field)
    if args.error_map:
        _write_map(args.error_map, result.loo)
    if args.saturation_map:
        _write_map(args.saturation_map, result.saturated)
    rep = dict(result.report, out=str(args.out), seconds=seconds,
               images_per_second=rep_rate(result.report["images"], seconds))
    g = rep["grid"]
    text = (f"wrote {args.out}: {rep['images']} images -> {rep['light_kind']} field {g['nq']}x{g['nr']} "
            f"({rep['method']}), {rep['saturated_pixels']} saturated pixels masked, {seconds:.1f} s")
    if "loo_max" in rep:
        text += f"; leave-one-out error max {rep['loo_max']:.3g}, rms {rep['loo_rms']:.3g} greylevels"
    emit(args, rep, text)
    return 0


def rep_rate(count: int, seconds: float) -> float | None:
    return count / seconds if seconds > 0 else None
