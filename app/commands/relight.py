"""``rif relight FIELD --light Q,R[,Z][:I] --directional X,Y,Z[:E] ... -o OUT``: relight a
field under novel lights.

Lights on the qr plane (``Z`` = 0 or left out) need nothing but the field. Lights off
it (``Z`` != 0) and directional lights are relit from depth: the field's own ``Z``
channel or ``--depth`` (an EXR depth map, channel ``Z`` or ``Y``, distance along each
pixel's ray), used as it is (``--layers exact``, the default) or quantised into depth
layers (``--layers auto``: the paper's Eq. (6)/(7) for B0/B1 of the field's scene, or
of ``--brdf``, at ``--tolerance`` greylevels; ``--layers N``: N layers uniform in
radiometric depth).

On a directional field (``rif info`` says ``directional``; ``rif synth
--light-kind directional``) the roles swap: directional lights need nothing but the
field (interpolation at their ``(u, v)``), every point light is relit from depth (the
direction from the surface point to the light, gain ``1/|AL|^2``).

Batch: ``--lights FILE`` (.lp, .csv, .json) or ``--path orbit:N[,ELEV]|circle:N,RADIUS[,Z]``
with ``--out-dir DIR`` writes one image per light in one process (all or nothing;
``--animation OUT.gif|OUT.mp4`` too). FIELD may also be a ``.ptm``, ``.rti`` or relight
folder: it is relit from its fitted basis.

Backends: ``gl`` (3D textures + GLSL, the default when an OpenGL 3.3 context can be
made) or ``numpy`` (the float64/float32 reference). PNG output is sRGB-encoded for
viewing unless ``--display linear`` (greylevels ``255 * E / I_max``, for measurement).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rif.errors import InputError
from rif.io.fieldfile import read_field
from rif.io.images import DISPLAYS, read_exr_channels, write_image
from rif.core.lights import DirectionalLight, PointLight, needs_depth, needs_depth_message
from rif.core.metrics import DEFAULT_TOLERANCE
from rif.core.relight import POLICIES, NumpyRelighter, outside_grid

from ._common import TOLERANCE, add_json, add_lights, emit, lights_from
from .relight_batch import add_batch_options, run_batch, wants_batch_or_fitted

if TYPE_CHECKING:
    from rif.core.layers import LayeredDepth


LAYER_NOTE = ("depth layers bound the error of point lights behind the qr plane (Eq. (5): "
              "I x the tolerance); directional lights and lights in front of the plane are "
              "relit from the layer depth without that guarantee: use --layers exact for them")

DIRECTIONAL_LAYER_NOTE = ("on a directional field the depth layers' Eq. (5) guarantee (derived "
                          "for point fields) does not apply: point lights are relit from the "
                          "layer depth without it; use --layers exact for a bounded error")


def register(subparsers) -> None:
    p = subparsers.add_parser("relight", help="relight a field (or a .ptm/.rti/relight file) under novel lights",
                              description=__doc__)
    p.add_argument("field", help="field file (.exr, or a compressed .rifz from rif compress), "
                                 "or a .ptm, .rti or relight folder")
    add_lights(p)
    p.add_argument("-o", "--out", default=None,
                   help="output image (.exr linear float32 or .png); batch: --out-dir")
    p.add_argument("--backend", choices=("gl", "numpy"), default=None,
                   help="gl (default when OpenGL 3.3 is available) or numpy")
    p.add_argument("--variant", choices=("hardware", "exact"), default="hardware",
                   help="gl: hardware-filtered q interpolation or exact texelFetch+mix")
    p.add_argument("--precision", choices=("half", "float"), default="float",
                   help="gl: texture storage precision")
    p.add_argument("--dtype", choices=("float32", "float64"), default="float32",
                   help="numpy: arithmetic precision")
    p.add_argument("--policy", choices=POLICIES, default="clamp",
                   help="lights outside the grid: clamp to the edge sample, or zero (+ coverage)")
    p.add_argument("--depth", default=None, metavar="PATH",
                   help="depth map for off-plane/directional lights (.exr, channel Z or Y: "
                        "distance along each pixel's ray; default the field's Z channel)")
    p.add_argument("--layers", default="exact", metavar="auto|N|exact",
                   help="depth as it is (exact, the default), the paper's depth layers (auto) "
                        "or N layers uniform in radiometric depth")
    p.add_argument("--brdf", default=None, metavar="SPEC",
                   help="BRDF whose B0/B1 set --layers auto (default: the materials of the "
                        "scene the field was made from, else Lambertian rho = 1/pi)")
    p.add_argument("--tolerance", type=TOLERANCE, default=DEFAULT_TOLERANCE,
                   help="greylevels of off-plane error the auto layers allow (default 16)")
    p.add_argument("--display", choices=DISPLAYS, default="srgb",
                   help="PNG encoding: srgb (default, for viewing) or linear (greylevels "
                        "255 E / I_max, the unit every error is measured in)")
    add_batch_options(p)
    add_json(p)
    p.set_defaults(func=run)


def make_relighter(field, backend: str | None, variant: str, precision: str, dtype: str):
    """The relighter the options ask for, and the backend actually used.

    With no explicit backend, GL is tried and NumPy used (with a note) if no context
    can be made; an explicit ``--backend gl`` that cannot run is an error.
    """
    if hasattr(field, "coded"):  # a compressed field (rif.store): NumPy from the coded form
        if backend == "gl":
            raise InputError("a compressed field is relit by the NumPy backend (no GL path for "
                             "coded fields yet): use --backend numpy or decompress it")
        return field.relighter(dtype=np.dtype(dtype)), "numpy"
    if backend in (None, "gl"):
        try:
            from rif.gl.context import GLUnavailable
            from rif.gl.relighter import GLRelighter
        except ImportError as exc:
            if backend == "gl":
                raise RuntimeError(f"the GL backend is not available: {exc}") from None
        else:
            try:
                return GLRelighter(field, precision=precision, variant=variant), "gl"
            except GLUnavailable as exc:
                if backend == "gl":
                    raise
                print(f"rif relight: note: {exc}; using --backend numpy", file=sys.stderr)
    return NumpyRelighter(field, dtype=np.dtype(dtype)), "numpy"


def load_field(path: str | Path):
    """A field file: an OpenEXR field, or a compressed field (``rif compress``) kept coded."""
    from rif.io.packfile import is_pack_file

    if is_pack_file(path):
        from rif.store.file import read_compressed

        return read_compressed(path)
    return read_field(path)


def read_depth_map(path: str | Path, shape: tuple[int, int]) -> np.ndarray:
    """An EXR depth map: channel ``Z`` (or ``Y``), float ``(H, W)`` of ``shape``."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"--depth {path}: no such file")
    try:
        channels, _ = read_exr_channels(path, "depth map")
    except InputError as exc:
        raise InputError(f"--depth {exc}") from None
    name = next((n for n in ("Z", "Y") if n in channels), None)
    if name is None:
        raise InputError(f"--depth {path}: needs a channel Z or Y, has {sorted(channels)[:6]}")
    depth = np.asarray(channels[name], np.float32)
    if np.any(np.isnan(depth)) or np.any(depth <= 0):
        raise InputError(f"--depth {path}: channel {name} must be > 0 (or inf where nothing is seen), no NaN")
    if depth.shape != shape:
        raise InputError(f"--depth {path}: the map is {depth.shape[1]}x{depth.shape[0]} but the "
                         f"field is {shape[1]}x{shape[0]} pixels")
    return depth


def _depth_for(args, field, lights) -> tuple[np.ndarray | LayeredDepth | None, dict]:
    """The depth the lights need (none for on-plane lights) and its JSON figures."""
    depth_needed = needs_depth(lights, field.light_kind)
    if not depth_needed and args.layers == "exact":  # the default: nothing to import
        return None, {"depth": None, "layers": None, "notes": []}
    from rif.core.layers import LayeredDepth, layer_depth, parse_layers

    mode = parse_layers(args.layers)
    directional = field.light_kind == "directional"
    if not depth_needed:
        return None, {"depth": None, "layers": None, "notes": []}
    depth = read_depth_map(args.depth, field.shape[:2]) if args.depth else None
    if depth is None and field.depth is None:
        raise InputError(needs_depth_message(field.light_kind))
    chosen = layer_depth(field, mode, depth=depth, brdf=args.brdf, tolerance=args.tolerance)
    notes = []
    if isinstance(chosen, LayeredDepth) and directional:
        notes.append(DIRECTIONAL_LAYER_NOTE)
    elif isinstance(chosen, LayeredDepth) and any(
            isinstance(x, DirectionalLight) or x.position[2] > 0 for x in lights):
        notes.append(LAYER_NOTE)
    figures = {"depth": str(args.depth) if args.depth else "field",
               "layers": chosen.summary() if isinstance(chosen, LayeredDepth) else "exact",
               "notes": notes}
    return chosen, figures


def _outside_figures(field, lights, depth, policy: str) -> dict:
    """How many pixels query the field outside its light grid, and a note saying so."""
    mask = outside_grid(field, lights, depth)
    pixels = int(mask.sum())
    seen = int(mask.size if field.mask is None else field.mask.sum())
    from rif.core.directional import grid_query

    g = field.grid
    (qa, qb), (ra, rb) = g.q_range, g.r_range
    at = [grid_query(x, field.light_kind) for x in lights]
    names = [p for p in at if p is not None and not (qa <= p[0] <= qb and ra <= p[1] <= rb)]
    a, b = ("u", "v") if field.light_kind == "directional" else ("q", "r")
    fate = ("read the grid's edge samples (--policy clamp)" if policy == "clamp"
            else "are left unlit and uncovered (--policy zero)")
    lead = (f"light(s) at {a}, {b} = {', '.join(f'({p:g}, {q:g})' for p, q in names)} lie "
            "outside " if names else "the lights' queries fall outside ")
    note = (f"{lead}the light grid {a} [{qa:g}, {qb:g}] x {b} [{ra:g}, {rb:g}]: {pixels} of "
            f"{seen} pixels ({100 * pixels / max(seen, 1):.1f}%) {fate}")
    return {"pixels": pixels, "fraction": pixels / max(seen, 1), "policy": policy,
            "note": note if pixels else ""}


def run(args) -> int:
    if wants_batch_or_fitted(args):
        return run_batch(args, _depth_for, make_relighter)
    if not args.out:
        raise InputError("give -o OUT (one image) or --out-dir DIR with --lights/--path")
    lights = lights_from(args)
    field = load_field(args.field)
    depth, depth_figures = _depth_for(args, field, lights)
    relighter, backend = make_relighter(field, args.backend, args.variant, args.precision,
                                        args.dtype)
    relit = relighter.relight(lights, policy=args.policy, depth=depth)
    write_image(args.out, relit.image, field.i_max, display=args.display)
    covered = float(np.mean(relit.coverage))
    kinds = {"on_plane": sum(isinstance(x, PointLight) and x.on_plane for x in lights),
             "off_plane": sum(isinstance(x, PointLight) and not x.on_plane for x in lights),
             "directional": sum(isinstance(x, DirectionalLight) for x in lights)}
    figures = {"out": str(args.out), "backend": backend, "lights": len(lights),
               "light_kinds": kinds, "field_kind": field.light_kind, "coverage": covered,
               "max_exposure": float(relit.image.max()), "i_max": field.i_max, **depth_figures}
    outside = _outside_figures(field, lights, depth, args.policy)
    figures["outside_grid"] = outside
    layers = depth_figures["layers"]
    note = f", {layers['layers']} depth layers" if isinstance(layers, dict) else ""
    if not args.json:
        for text in depth_figures["notes"]:
            print(f"rif relight: note: {text}", file=sys.stderr)
    if outside["pixels"]:
        print(f"rif relight: note: {outside['note']}", file=sys.stderr)
    emit(args, figures, f"wrote {args.out} ({backend}, {len(lights)} light(s){note}, "
                        f"{100 * covered:.1f}% of pixels covered)")
    return 0
