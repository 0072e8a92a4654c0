"""``rif plan -o lights.lp``: where to put the lights so a capture meets a tolerance.

From a scene (``--scene``) or a BRDF and nearest depth (``--brdf``, ``--zmin``), the
2D-safe sampling bound gives the largest light spacing whose bilinear interpolation
error stays within ``--tolerance`` greylevels; the plan is the grid of at most that
spacing over ``--extent`` (default: the scene's grid), written as an ``.lp`` of
positions and a CSV beside it, with the count and the expected worst error. With
``--budget N``: the finest grid of at most N lights, and the error it buys.
"""

from __future__ import annotations

import math

from ._common import add_json, emit


def register(subparsers) -> None:
    p = subparsers.add_parser("plan", help="plan a capture: light positions for a tolerance or a budget",
                              description=__doc__)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--scene", metavar="S", help="a scene (TOML or built-in name)")
    src.add_argument("--brdf", metavar="SPEC", help="a BRDF spec (as rif bound takes)")
    p.add_argument("--zmin", type=float, help="nearest depth from the light plane (with --brdf)")
    p.add_argument("--imax", type=float, default=None, help="exposure of greylevel 255 (default: scene's, else 1)")
    p.add_argument("--extent", default=None, metavar="Q0,Q1,R0,R1", help="light-plane region to cover")
    p.add_argument("--tolerance", type=float, default=16.0, help="greylevels (default 16)")
    p.add_argument("--budget", type=int, default=None, metavar="N", help="at most N lights")
    p.add_argument("-o", "--out", required=True, help=".lp file to write (a .csv is written beside it)")
    add_json(p)
    p.set_defaults(func=run)


def _bound_spacing(args) -> tuple[float, tuple | None, dict]:
    from rif.errors import InputError
    from rif.theory.sampling import ViewCone, scene_spacing, spacing_for

    if args.scene:
        from rif.scenes.scene import gbuffer, load_scene

        scene = load_scene(args.scene)
        if args.imax is not None:
            from dataclasses import replace

            scene = replace(scene, i_max=args.imax)
        step, why = scene_spacing(scene, gbuffer(scene), tolerance=args.tolerance)
        return step, (scene.grid.q_range, scene.grid.r_range), why
    from rif.theory.brdf import parse_brdf

    if args.zmin is None:
        raise InputError("--brdf needs --zmin Z (the nearest depth from the light plane)")
    views = ViewCone((0.0, 0.0, -1.0), math.radians(25.0))
    imax = 1.0 if args.imax is None else args.imax
    step = spacing_for([parse_brdf(args.brdf)], args.zmin, args.tolerance, imax, views)
    return step, None, {"brdf": args.brdf, "z_min": args.zmin, "i_max": imax,
                        "views": "cone of 25 deg about -z"}


def run(args) -> int:
    from rif.capture.plan import expected_error, grid_for_budget, parse_extent, write_plan
    from rif.core.field import LightGrid
    from rif.errors import InputError

    if not args.out.lower().endswith(".lp"):
        raise InputError(f"-o must end in .lp, not {args.out!r}")
    step, scene_extent, why = _bound_spacing(args)
    if args.extent:
        extent = parse_extent(args.extent)
    elif scene_extent is not None:
        extent = scene_extent
    else:
        raise InputError("give --extent Q0,Q1,R0,R1 (the light-plane region to cover)")
    bound_grid = LightGrid.covering(*extent, step)
    grid = grid_for_budget(*extent, args.budget) if args.budget else bound_grid
    err = expected_error(grid, step, args.tolerance)
    files = write_plan(args.out, grid)
    fig = {"files": files, "bound_spacing": step, "bound_count": bound_grid.count, "count": grid.count,
           "nq": grid.nq, "nr": grid.nr, "dq": grid.dq, "dr": grid.dr, "expected_worst_error": err,
           "tolerance": args.tolerance, "budget": args.budget, "extent": [list(extent[0]), list(extent[1])], **why}
    emit(args, fig, f"wrote {files[0]} and {files[1]}: {grid.count} lights ({grid.nq}x{grid.nr}, dq {grid.dq:.4g}, "
                    f"dr {grid.dr:.4g}); expected worst error {err:.3g} greylevels (the bound asks for "
                    f"{bound_grid.count} lights at spacing {step:.4g} for {args.tolerance:g})")
    return 0
