"""``rif depth FIELD -o OUT.exr``: recover per-pixel depth by a layer search (paper Sec. 5.1).

Per pixel, every candidate depth along the viewing ray is scored by how well a
near-light Lambertian model (albedo times normal, fitted by least squares, shadowed
samples as one-sided constraints) explains the pixel's samples; the best layer wins.
The output is the input field with its depth channel (Z) set, plus a confidence map.

Point-light fields only: a directional field's samples ``E = rho N·w`` do not depend
on where along its ray a pixel's surface lies (the scene scaled about the camera gives
the same field), so no depth can be recovered from one; the command says so (exit 2).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

from rif.core.layers import MAX_LAYERS
from rif.errors import InputError
from rif.numbers import parse_integer, parse_number
from rif.io.atomic import atomic_paths, check_target
from rif.io.fieldfile import PRECISIONS

from ._common import TOLERANCE, add_json, emit, integer_type, number_type, progress_enabled

Z_RANGE = (1e-6, 1e6)  # distances (scene units) the layer formulas handle in float64


def register(subparsers) -> None:
    p = subparsers.add_parser("depth", help="recover depth for a field by a layer search",
                              description=__doc__)
    p.add_argument("field", help="a field file (.exr) written by `rif synth`")
    p.add_argument("-o", "--out", required=True, help="field file to write, with depth (.exr)")
    p.add_argument("--layers", default="auto", metavar="auto|N",
                   help="depth layers searched: 'auto' (Eq. 6/7 for a Lambertian bound, or "
                        "the --brdf given) or a count N of equal layers in z over --zrange")
    p.add_argument("--zrange", default=None, metavar="ZMIN,ZMAX",
                   help="distances to the qr plane the surface lies within (default: the "
                        "range the field records, if any)")
    p.add_argument("--brdf", default=None, metavar="SPEC",
                   help="the material's BRDF for --layers auto (default: Lambertian, rho = 1/pi)")
    p.add_argument("--tolerance", type=TOLERANCE, default=16.0,
                   help="relighting tolerance in greylevels that sets the auto layers (default 16)")
    p.add_argument("--subdivide", type=integer_type(1, None), default=None,
                   help="depths searched inside each layer (default 3)")
    p.add_argument("--shadow", type=number_type(0.0, 255.0), default=None, metavar="GREYLEVELS",
                   help="samples at or below this are dark (default 1; ~3x the noise for captures)")
    p.add_argument("--trim", type=number_type(0.0, 0.4999), default=0.0,
                   help="fraction of each pixel's lit samples with the largest residuals left "
                        "out (glossy highlights), in [0, 0.5); default 0")
    p.add_argument("--confidence", default=None, metavar="PATH",
                   help="also write the confidence map in [0, 1] (.exr float, or .png x255)")
    p.add_argument("--precision", choices=PRECISIONS, default=None,
                   help="sample storage of the output (default: the input's)")
    add_json(p)
    p.set_defaults(func=run)


def parse_layers(text: str) -> int | str:
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return parse_integer(text, "--layers count", 1, MAX_LAYERS)
    except InputError:
        raise InputError(f"--layers must be 'auto' or a layer count in [1, {MAX_LAYERS}], not {text!r}") from None


def parse_zrange(text: str | None) -> tuple[float, float] | None:
    """``ZMIN,ZMAX``: distances to the qr plane in [1e-6, 1e6], ``ZMAX`` may be ``inf``."""
    if text is None:
        return None
    parts = text.split(",")
    if len(parts) != 2:
        raise InputError(f"--zrange must be ZMIN,ZMAX (two plain numbers, ZMAX may be inf), not {text!r}")
    lo = parse_number(parts[0], "--zrange ZMIN", *Z_RANGE)
    hi = math.inf if parts[1] in ("inf", "+inf") else parse_number(parts[1], "--zrange ZMAX", *Z_RANGE)
    if not lo < hi:
        raise InputError(f"--zrange needs ZMIN < ZMAX (distances to the qr plane; ZMAX may be inf "
                         f"for --layers auto), not {text!r}")
    return lo, hi


def _check_outputs(args) -> None:
    out = Path(args.out)
    if out.suffix.lower() != ".exr":
        raise InputError(f"{out}: the output field must end in .exr")
    if args.confidence is not None and Path(args.confidence).suffix.lower() not in (".exr", ".png"):
        raise InputError(f"{args.confidence}: the confidence map must end in .exr or .png")
    for path in _outputs(args):
        check_target(path)


def _outputs(args) -> list[str]:
    return [args.out] + ([args.confidence] if args.confidence is not None else [])


def _reference(field, result) -> dict | None:
    """How the recovered depth compares with a depth the input already had."""
    import numpy as np

    if field.depth is None:
        return None
    seen = np.isfinite(field.depth) & (result.layer >= 0)
    if not np.any(seen):
        return None
    rays = field.camera.rays()[..., 2]
    z = field.camera.C[2] + field.depth.astype(np.float64) * rays
    true_layer = result.candidates.layer_of(z, rays)
    err = np.abs(result.depth[seen].astype(np.float64) - field.depth[seen])
    return {"layer_agreement": float(np.mean(result.layer[seen] == true_layer[seen])),
            "depth_error_median": float(np.median(err)), "depth_error_max": float(err.max())}


def run(args) -> int:
    from rif.recover.depth import (
        DEFAULT_SUBDIVIDE, DIRECTIONAL_UNIDENTIFIABLE, SHADOW_GREYLEVELS, candidate_depths,
        recover_depth,
    )
    from rif.io.fieldfile import read_field, write_field
    from rif.io.images import write_image

    layers_arg, zrange = parse_layers(args.layers), parse_zrange(args.zrange)
    _check_outputs(args)
    field = read_field(args.field)
    if field.light_kind == "directional":
        raise InputError(DIRECTIONAL_UNIDENTIFIABLE)
    layers = candidate_depths(field, layers_arg, zrange, brdf=args.brdf,
                              tolerance=args.tolerance)
    bar = None
    if progress_enabled(args):
        from tqdm import tqdm

        bar = tqdm(total=field.shape[0] * field.shape[1], unit="px", desc="depth", leave=False)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    subdivide = DEFAULT_SUBDIVIDE if args.subdivide is None else args.subdivide
    shadow = SHADOW_GREYLEVELS if args.shadow is None else args.shadow
    t0 = time.perf_counter()
    result = recover_depth(field, layers, subdivide=subdivide, shadow_greylevels=shadow,
                           trim=args.trim, progress=progress if bar else None)
    seconds = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    summary = result.summary(field.mask)
    settings = {"method": "layer search, Lambertian near-light fit (paper Sec. 5.1)",
                "layers": layers.as_dict(), "subdivide": subdivide,
                "shadow_greylevels": shadow, "trim": args.trim}
    meta = dict(field.meta, depth_confidence={k: summary[k] for k in summary if
                                              k.startswith("confidence")},
                depth_recovery=dict(settings, undetermined=summary["undetermined"]))
    meta.pop("precision", None)
    precision = args.precision or field.meta.get("precision", "float")
    with atomic_paths(_outputs(args)) as staged:  # both written before either is replaced
        write_field(staged[0], replace(field, depth=result.depth, meta=meta), precision=precision)
        if args.confidence is not None:
            write_image(staged[1], result.confidence, 1.0)
    figures = {"field": str(args.field), "out": str(args.out), "confidence_map": args.confidence,
               **summary, "seconds": seconds, "layer_source": layers.source,
               "subdivide": subdivide, "shadow_greylevels": shadow, "trim": args.trim,
               "reference": _reference(field, result)}
    ref = figures["reference"]
    text = (f"wrote {args.out}: depth from {layers.count} layers ({layers.source}), "
            f"{summary['covered']} covered pixels, {summary['undetermined']} undetermined, "
            f"confidence mean {summary['confidence_mean']:.3f} "
            f"(p10 {summary['confidence_p10']:.3f}), {seconds:.2f} s")
    if ref:
        text += (f"\nagainst the input's depth: layer agreement {ref['layer_agreement']:.1%}, "
                 f"median |error| {ref['depth_error_median']:.4g}")
    emit(args, figures, text)
    return 0
