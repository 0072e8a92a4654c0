"""``rif bound``: how many light samples are enough (paper Sec. 4, 5, 7, App. A-E).

For a BRDF and the scene's nearest depth ``z_min`` (distance to the qr plane): the
numeric B2 = max |d2 Phi / dq2| (certified search), the analytic bounds (Lambert exact,
Eq. (2), Eq. (4), App. D's B0 and B1), the light spacing by Eq. (3) and the 2D-safe
bilinear bound, the directional-source angle, the depth-error bound Eq. (5) and the
depth layers of Sec. 5.1.

With ``--light-kind directional``: the grid spacing of a directional field (lights at
infinity over ``(u, v) = (w_x / -w_z, w_y / -w_z)``, unit irradiance), depth-free: the
certified B2_u = max |d2E/du2| of its samples ``E = rho N·w``, the 2D-safe ``du = dv``
(what ``rif synth --light-kind directional`` uses) and the paper's Sec. 7 ``dtheta``.
"""

from __future__ import annotations

import argparse
import math
import sys

from rif.errors import InputError

from ._common import SEED, TOLERANCE, add_json, emit, integer_type, number_type

DEFAULT_IMAX = 1.0  # greylevel 255 = exposure 1 (a unit light at distance 1 on rho*N.L = 1)
DEFAULT_VIEW_CONE_DEG = 25.0  # without a scene: views within 25 deg of the -z axis
# Depths (scene units) the search handles in float64: B2 grows as 1/z^4.
MIN_ZMIN, MAX_ZMIN = 1e-6, 1e6
MAX_IMAX = 1e12  # exposures beyond this overflow the float32 images
MAX_LIST_LAYERS = 10**6  # a listing longer than this is not a listing

EPILOG = """\
BRDF specs: lambert[:RHO] (RHO is the BRDF value, default 1/pi),
  lafortune:CX,CY,CZ,K[;CX,CY,CZ,K...][+d:RHO], glossy[+d:RHO] (the paper's Note 1
  material, Cx = Cy = -C_i1, Cz = C_i3), blinn:KS,N[+d:RHO], ward:RHO_D,RHO_S,AX,AY,
  oren-nayar:RHO,SIGMA_DEG.
Views: with --scene, the directions from the camera to the covered points (their bounding
  cone); with --brdf, a cone of --view-cone degrees about the -z axis (a camera at z <= 0
  looking along +z); --any-view: every view in the normal's hemisphere.
I_max (the exposure of greylevel 255): the scene's with --scene, else --imax, default 1.0.

example: rif bound --brdf glossy --zmin 1.8 --json
"""


class BoundArgsError(InputError):
    """Arguments of ``rif bound`` that do not go together."""


def register(subparsers) -> None:
    """Add ``rif bound`` to the CLI's subparsers."""
    p = subparsers.add_parser(
        "bound", help="sampling bounds: B2, light spacing, depth error, depth layers",
        description=__doc__, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--scene", metavar="S", help="a scene (TOML or built-in name)")
    src.add_argument("--brdf", metavar="SPEC", help="a BRDF spec (see below)")
    p.add_argument("--zmin", type=number_type(MIN_ZMIN, MAX_ZMIN), metavar="Z",
                   help="nearest depth of the scene from the qr plane (required with --brdf)")
    p.add_argument("--tolerance", type=TOLERANCE, default=16.0, metavar="N",
                   help="error tolerance in greylevels (default 16)")
    p.add_argument("--imax", type=number_type(0.0, MAX_IMAX, lo_open=True), metavar="I",
                   help=f"exposure of greylevel 255 (default: the scene's, else {DEFAULT_IMAX})")
    p.add_argument("--any-view", action="store_true",
                   help="search every view direction, not only the camera's")
    p.add_argument("--view-cone", type=number_type(0.0, 89.999), default=DEFAULT_VIEW_CONE_DEG, metavar="DEG",
                   help="with --brdf: half-angle of the view cone about -z (default "
                        f"{DEFAULT_VIEW_CONE_DEG:g})")
    p.add_argument("--modified", action="store_true",
                   help="use the paper's empirical 3x depth-error bound (Sec. 6)")
    p.add_argument("--max-layers", type=integer_type(1, MAX_LIST_LAYERS), default=10000, metavar="N",
                   help="most depth layers to list (default 10000)")
    p.add_argument("--seed", type=SEED, default=0, help="seed of the search (default 0)")
    p.add_argument("--light-kind", choices=("point", "directional"), default="point",
                   help="point (a qr-plane grid, the default) or directional (a (u, v) grid "
                        "at infinity: du, dv and dtheta; no --zmin needed)")
    add_json(p)
    p.set_defaults(func=run)


def _from_scene(args) -> tuple[list, float, float, object]:
    """``([(brdf, scale)], z_min, i_max, views)`` of a scene from its G-buffer."""
    try:
        from rif.scenes import scene as scene_mod
    except ModuleNotFoundError:
        raise BoundArgsError("--scene needs rif.scenes.scene, which this build lacks; use --brdf SPEC "
                             "--zmin Z") from None
    from rif.theory.sampling import scene_inputs

    if args.zmin is not None:
        raise BoundArgsError("--zmin goes with --brdf; with --scene z_min comes from the scene")
    sc = scene_mod.load_scene(args.scene)
    gbuf = scene_mod.gbuffer(sc)
    mats, z_min, views = scene_inputs(sc, gbuf, args.any_view)
    i_max = args.imax if args.imax is not None else float(sc.i_max)
    if args.imax is None and args.light_kind == "directional":  # what `rif synth` uses
        from rif.scenes.truth import directional_defaults, directional_i_max

        i_max = directional_i_max(sc, gbuf, *directional_defaults(sc, gbuf))
    return mats, z_min, i_max, views


def _inputs(args) -> tuple[list, float, float, object]:
    from rif.theory.brdf import parse_brdf
    from rif.theory.sampling import ViewCone

    if args.scene is not None:
        return _from_scene(args)
    if args.zmin is None and args.light_kind == "point":
        raise BoundArgsError("--brdf needs --zmin Z (the nearest depth from the qr plane, > 0)")
    if args.zmin is not None and not (math.isfinite(args.zmin) and args.zmin > 0):
        raise BoundArgsError(f"--zmin must be a finite depth > 0, not {args.zmin}")
    if not 0 <= args.view_cone < 90:
        raise BoundArgsError(f"--view-cone must be in [0, 90) degrees, not {args.view_cone}; "
                             "use --any-view for every view")
    views = None if args.any_view else ViewCone((0.0, 0.0, -1.0), math.radians(args.view_cone))
    i_max = DEFAULT_IMAX if args.imax is None else args.imax
    return [(parse_brdf(args.brdf), 1.0)], args.zmin, i_max, views


def run(args) -> int:
    """Compute and print the bounds; 0 on success (a non-converged search warns)."""
    from rif.theory.sampling import bound

    for name in ("tolerance", "imax"):
        x = getattr(args, name)
        if x is not None and not (math.isfinite(x) and x > 0):
            raise BoundArgsError(f"--{name} must be a finite number > 0, not {x}")
    if args.max_layers < 1:
        raise BoundArgsError(f"--max-layers must be >= 1, not {args.max_layers}")
    brdfs, z_min, i_max, views = _inputs(args)
    if args.light_kind == "directional":
        return _run_directional(args, brdfs, i_max, views)
    reports, seen = [], set()
    for b, scale in brdfs:  # one report per distinct (BRDF, colour factor)
        if (b.spec(), scale) not in seen:
            seen.add((b.spec(), scale))
            reports.append(bound(b, z_min, args.tolerance, i_max, views, args.modified,
                                 max_layers=args.max_layers, seed=args.seed, scale=scale))
    worst = min(reports, key=lambda r: r.dq_2d)
    figures = worst.to_dict()
    figures["seconds"] = sum(r.seconds for r in reports)
    if len(reports) > 1:
        figures["materials"] = [{k: r.to_dict()[k] for k in (
            "brdf", "scale", "B2_numeric", "B2_r_numeric", "B2_analytic", "dq_paper", "dq_2d")}
            for r in reports]
    emit(args, figures, _text(figures, args.imax is None and args.scene is None))
    if not all(r.converged for r in reports):
        print("rif bound: warning: the search did not converge; see notes", file=sys.stderr)
    return 0


def _run_directional(args, brdfs: list, i_max: float, views) -> int:
    """``rif bound --light-kind directional``: the (u, v) spacing per material, the
    smallest first."""
    from rif.theory.sampling import directional_bound, eps_from_tolerance
    from rif.theory.phi import ViewCone

    reports = {}
    for b, scale in brdfs:
        if (b.spec(), scale) not in reports:
            reports[b.spec(), scale] = dict(
                directional_bound(b, args.tolerance, i_max, views, args.seed, scale),
                brdf=b.spec(), scale=scale)
    worst = min(reports.values(), key=lambda r: r["du_2d"])
    vc = views if views is None or isinstance(views, ViewCone) else ViewCone.from_directions(views)
    figures = dict(worst, light_kind="directional", tolerance=args.tolerance, i_max=i_max,
                   eps=eps_from_tolerance(args.tolerance, i_max),
                   views="any view" if vc is None else
                   f"cone about ({', '.join(f'{x:.4g}' for x in vc.axis)}), half-angle "
                   f"{math.degrees(vc.half_angle):.4g} deg",
                   seconds=sum(r["seconds"] for r in reports.values()))
    if len(reports) > 1:
        figures["materials"] = [{k: r[k] for k in ("brdf", "scale", "B2_u", "B2_v", "du_2d")}
                                for r in reports.values()]
    rows = [("BRDF", figures["brdf"]), ("views", figures["views"]),
            ("tolerance", f"{_g(args.tolerance)} greylevels; I_max {_g(i_max)}; "
                          f"eps {_g(figures['eps'])}"),
            ("B2_u, B2_v (d2E/du2)", f"{_g(worst['B2_u'])}, {_g(worst['B2_v'])}  "
                                     f"(converged: {worst['converged']})"),
            ("du = dv, 2D-safe", _g(worst["du_2d"])), ("du, 1D", _g(worst["du_paper"])),
            ("dtheta (Sec. 7, rad)", f"{_g(worst['dtheta_paper'])}  (B2~ = "
                                     f"{_g(worst['B2_tilde'])}, the point B2 at depth 1)"),
            ("time", f"{figures['seconds']:.2f} s")]
    width = max(len(k) for k, _ in rows)
    emit(args, figures, "\n".join(f"{k:<{width}}  {v}" for k, v in rows))
    if not worst["converged"]:
        print("rif bound: warning: the search did not converge", file=sys.stderr)
    return 0


def _g(x) -> str:
    return "n/a" if x is None else f"{x:.6g}"


def _text(f: dict, default_imax: bool) -> str:
    layers = f["depth_layers"]
    imax = f"{_g(f['i_max'])}" + (" (default: greylevel 255 = exposure 1.0)" if default_imax
                                 else "")
    rows = [
        ("BRDF", f["brdf"]), ("views", f["views"]), ("z_min", _g(f["z_min"])),
        ("tolerance", f"{_g(f['tolerance'])} greylevels; I_max {imax}; eps {_g(f['eps'])}"),
        ("B2 numeric (q, r)", f"{_g(f['B2_numeric'])}, {_g(f['B2_r_numeric'])}  "
                              f"(converged: {f['converged']}, {f['iterations']} rounds)"),
        (f"B2 analytic ({f['B2_analytic_kind']})", _g(f["B2_analytic"])),
        ("B2 Eq. (2), Eq. (4)", f"{_g(f['B2_eq2'])}, {_g(f['B2_eq4'])}"),
        ("arg-max", f"axis {f['argmax']['axis']}, offset/z "
                    f"({', '.join(f'{x:.4g}' for x in f['argmax']['offset_over_z'])}), normal "
                    f"({', '.join(f'{x:.3g}' for x in f['argmax']['normal'])})"),
        ("dq, Eq. (3) (1D)", _g(f["dq_paper"])),
        ("dq = dr, 2D-safe", _g(f["dq_2d"])),
        ("dtheta (Sec. 7, rad)", _g(f["dtheta"])),
        ("B0, B1 analytic (App. D)", f"{_g(f['B0'])}, {_g(f['B1'])}"),
        ("B0, B1 numeric", f"{_g(f['B0_numeric'])}, {_g(f['B1_numeric'])}"),
        (f"depth error at z_min{' (3x)' if f['modified'] else ''}",
         f"{_g(f['depth_error_bound'])}  (|cos phi| = {_g(f['cos_phi'])}, numeric B0, B1)"),
        ("depth layers", f"{len(layers)}" + (
            f", z from {_g(layers[0]['z'])}; last from {_g(layers[-1]['z'])} to infinity"
            if layers else "")),
        ("time", f"{f['seconds']:.2f} s"),
    ]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    lines += [f"note: {n}" for n in f["notes"]]
    return "\n".join(lines)
