"""``rif export FIELD --format ptm|rti|relight -o PATH``: a field as the files RTI viewers read.

The field is fitted with a basis (``--basis``): PTM (``ptm-lrgb``, ``ptm-rgb``), HSH
(``hsh2``, ``hsh3``), or for relight folders also ``bilinear`` (the field resampled on an
octahedral grid of ``--grid`` x ``--grid`` directions, compressed to ``--planes``
principal components). Light directions come from each pixel's surface point when the
field has depth (``--directions per-pixel``, the default then), else from the object
centre (``centre``; ``--centre-depth`` places it without depth), and from the capture's
own directions for a directional field.

The file's values are display greylevels: ``gain = 255 / (I_max d_ref^2)``, ``d_ref`` the
object centre's distance to the qr plane (1 for a directional field), so a viewer's
unit directional light shows the field lit from ``d_ref``. Every export reads its file
back and reports the error it adds (greylevels): the basis and the file against the
field on its own samples, the file against the basis (8-bit quantisation, with the
declared bound), and against the scene's truth when the field records its preset.
"""

from __future__ import annotations

import math
import time

import numpy as np

from rif.errors import InputError
from rif.io.fieldfile import read_field
from rif.io.rtiformats import BASES, FORMATS, read_fitted, size_bytes, write_fitted

from ._common import add_json, emit, progress_enabled

QUANTISATION_LIGHTS = 20  # random directional lights the file is compared to its basis at
TRUTH_LIGHTS = 8  # random directional lights rendered exactly for the truth comparison
SEED = 11  # fixed: the export's figures are reproducible


def register(subparsers) -> None:
    p = subparsers.add_parser("export", help="write a field as .ptm, .rti or a relight folder",
                              description=__doc__)
    p.add_argument("field", help="field file (.exr)")
    p.add_argument("--format", required=True, choices=FORMATS, help="file format")
    p.add_argument("-o", "--out", required=True, help=".ptm / .rti file or relight folder")
    p.add_argument("--basis", default=None,
                   help="ptm: ptm-lrgb (default), ptm-rgb; rti: hsh3 (default), hsh2; relight: "
                        "hsh3 (default), hsh2, ptm-lrgb, ptm-rgb, bilinear")
    p.add_argument("--directions", choices=("per-pixel", "centre"), default=None,
                   help="light directions from each pixel's surface point (default with "
                        "depth) or from the object centre")
    p.add_argument("--centre-depth", type=float, default=None, metavar="A",
                   help="without depth: the object centre's distance along the optical axis")
    p.add_argument("--grid", type=int, default=8, metavar="R",
                   help="bilinear: octahedral grid of R x R directions (default 8)")
    p.add_argument("--planes", type=int, default=9, metavar="N",
                   help="bilinear: principal components stored (default 9)")
    add_json(p)
    p.set_defaults(func=run)


def _basis(field, args):
    """The fitted basis and how its directions were found."""
    from rif.recover.baselines import fit
    from rif.recover.octahedral import resample_field

    model = args.basis or BASES[args.format][0]
    if model not in BASES[args.format]:
        raise InputError(f"--format {args.format} holds --basis {', '.join(BASES[args.format])}, "
                         f"not {model!r}")
    if field.light_kind == "directional":
        how = "capture lights (directional field: the grid over (u, v) = (w_x/-w_z, w_y/-w_z))"
    else:
        mode = args.directions or ("per-pixel" if field.depth is not None else "centre")
        how = {"per-pixel": "per pixel, from the field's depth",
               "centre": "from the object centre"}[mode]
    if model == "bilinear":
        if args.planes < 1 or args.planes > 3 * args.grid ** 2:
            raise InputError(f"--planes must be in 1..{3 * args.grid ** 2}, not {args.planes}")
        return resample_field(field, args.grid), model, how
    if field.light_kind == "directional":
        return fit(field, model, centre_depth=args.centre_depth), model, how
    return fit(field, model, direction_mode=mode, centre_depth=args.centre_depth), model, how


def _field_units(back, gain: float) -> float:
    """Factor from a read-back file's coefficients to the field's exposure units."""
    return 1.0 if back.details.get("units") == "rif" else 255.0 / gain


def _truth(field, lights):
    """Exact images of the field's preset under ``lights``, or None when unknown."""
    name = field.meta.get("scene")
    if not name:
        return None
    from rif.scenes.scene import gbuffer, load_scene
    from rif.scenes.truth import exposure

    try:
        scene = load_scene(field.meta.get("source") or name)
    except InputError:
        scene = load_scene(name)
    scene = scene.with_resolution(field.camera.width, field.camera.height)
    gbuf = gbuffer(scene)
    return [exposure(scene, gbuf, [x]) for x in lights]


def covered_angle(field, centre) -> float:
    """Degrees off the camera axis within which a directional light stays inside the
    capture's grid as seen from the object centre (the directions the samples cover)."""
    from rif.core.directional import directions_seen

    g = field.grid
    if field.light_kind == "directional":  # the grid is over (u, v) already
        (ua, ub), (va, vb) = g.q_range, g.r_range
    else:
        (ua, ub), (va, vb) = directions_seen(g, centre)
    return math.degrees(math.atan(max(min(ub, -ua, vb, -va), 1e-6)))


def _truth_errors(field, basis, quantised, irradiance: float, angle: float) -> dict | None:
    from rif.core.lights import needs_depth
    from rif.core.relight import relight
    from rif.recover.basis_error import image_error, random_directions

    lights = random_directions(np.random.default_rng(SEED + 1), TRUTH_LIGHTS, irradiance, angle)
    truth = _truth(field, lights)
    if truth is None:
        return None
    out = {"lights": f"{TRUTH_LIGHTS} random directional lights within {angle:.1f} deg of "
                     "the axis (the capture's coverage), irradiance 1 / d_ref^2",
           "basis": image_error([basis.evaluate(x) for x in lights], truth, field.i_max,
                                field.mask),
           "file": image_error([quantised.evaluate(x) for x in lights], truth, field.i_max,
                               field.mask)}
    if field.depth is not None or not needs_depth(lights, field.light_kind):
        rif_images = [relight(field, [x], dtype=np.float64).image for x in lights]
        out["rif_relight"] = image_error(rif_images, truth, field.i_max, field.mask)
    return out


def _measure(field, basis, written, back, gain, args) -> dict:
    from rif.io.rtifile import with_coefficients
    from rif.recover.basis_error import pair_error, random_directions, sample_error

    reference = written.pop("compressed", None) or basis
    quantised = with_coefficients(reference, back.fit.coefficients * _field_units(back, gain),
                                  back.fit.chroma)
    if back.fit.coefficients.shape[2:] != reference.coefficients.shape[2:]:  # RGB of 1 channel
        quantised = with_coefficients(reference, back.fit.coefficients[:, :, :1] *
                                      _field_units(back, gain), None)
    bar = None
    if progress_enabled(args):
        from tqdm import tqdm

        def bar(items):
            return tqdm(items, desc="measuring", unit="light", leave=False)
    # The viewer's unit light: irradiance 1 / d_ref^2 in the field's units (see gain).
    irradiance = gain * field.i_max / 255.0
    angle = covered_angle(field, basis.centre)
    lights = random_directions(np.random.default_rng(SEED), QUANTISATION_LIGHTS, irradiance,
                               angle)
    errors = {"basis_vs_field": sample_error(basis, field, progress=bar),
              "file_vs_field": sample_error(quantised, field, progress=bar),
              "file_vs_basis": dict(pair_error(quantised, reference, lights, field.i_max,
                                               field.mask),
                                    declared=written.pop("declared_error"))}
    if reference is not basis:
        errors["compressed_vs_field"] = sample_error(reference, field, progress=bar)
    truth = _truth_errors(field, basis, quantised, irradiance, angle)
    if truth is not None:
        errors["truth"] = truth
    return errors


def run(args) -> int:
    from rif.recover.baselines import capture_directions
    from rif.io.relight_web import local_capture_directions

    start = time.perf_counter()
    field = read_field(args.field)
    basis, model, how = _basis(field, args)
    directional = field.light_kind == "directional"
    d_ref = 1.0 if directional else float(basis.centre[2])
    gain = 255.0 / (field.i_max * d_ref ** 2)
    lights = local_capture_directions(capture_directions(field), None) if directional else \
        local_capture_directions(field.grid.positions().reshape(-1, 3), basis.centre)
    written = write_fitted(args.out, args.format, basis, gain, i_max=field.i_max,
                           lights=lights, planes=args.planes)
    back = read_fitted(args.out)
    errors = _measure(field, basis, written, back, gain, args)
    figures = {"out": str(args.out), "format": args.format, "basis": model,
               "directions": how, "reference_distance": d_ref, "gain": gain,
               "size_bytes": size_bytes(args.out), "field_bytes": field.nbytes,
               "width": field.camera.width, "height": field.camera.height,
               "file": {k: v for k, v in written.items() if k not in ("scale", "bias")},
               "errors": errors, "seconds": time.perf_counter() - start}
    q = errors["file_vs_basis"]
    emit(args, figures, f"wrote {args.out} ({args.format}, {model}, {figures['size_bytes']} "
                        f"bytes): basis vs field max {errors['basis_vs_field']['max']:.3g}, "
                        f"file vs field max {errors['file_vs_field']['max']:.3g}, 8-bit "
                        f"quantisation max {q['max']:.3g} (declared <= {q['declared']:.3g}) "
                        "greylevels")
    return 0
