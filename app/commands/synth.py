"""``rif synth SCENE -o FIELD.exr``: render a scene's reflected irradiance field.

The light grid is the scene's own unless ``--spacing`` changes it: a number (scene
units), ``auto`` (the 2D-safe sampling bound of the scene's materials at its z_min
and tolerance), or ``paper`` (the paper's 1D bound, Eq. 3).
"""

from __future__ import annotations

import re
import time

from rif.errors import InputError
from rif.core.field import LightGrid
from rif.io.fieldfile import PRECISIONS, write_field

from ._common import add_json, emit, progress_enabled


def add_resolution(parser) -> None:
    parser.add_argument("--resolution", default=None, metavar="WxH",
                        help="image resolution (default: the scene's)")


def parse_resolution(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m or int(m[1]) < 1 or int(m[2]) < 1:
        raise InputError(f"--resolution must look like 256x192, not {text!r}")
    return int(m[1]), int(m[2])


def load_with_resolution(name: str, resolution: str | None):
    from rif.scenes.scene import load_scene

    scene = load_scene(name)
    size = parse_resolution(resolution)
    return scene.with_resolution(*size) if size else scene


def register(subparsers) -> None:
    p = subparsers.add_parser("synth", help="render a scene's field", description=__doc__)
    p.add_argument("scene", help="preset name or scene .toml")
    p.add_argument("-o", "--out", required=True, help="field file to write (.exr)")
    p.add_argument("--spacing", default=None,
                   help="light spacing: a number, 'auto' (2D-safe bound) or 'paper' (Eq. 3)")
    p.add_argument("--tolerance", type=float, default=16.0,
                   help="tolerance in greylevels for --spacing auto|paper (default 16)")
    add_resolution(p)
    p.add_argument("--precision", choices=PRECISIONS, default="float", help="sample storage")
    p.add_argument("--backend", choices=("numpy", "gl"), default="numpy",
                   help="numpy (float64 truth) or gl (GLSL BRDFs, float32)")
    add_json(p)
    p.set_defaults(func=run)


def grid_for(scene, spacing: str | None, tolerance: float, gbuf) -> tuple[LightGrid, dict]:
    """The light grid a synth run uses, and how its spacing was chosen."""
    if spacing is None:
        return scene.grid, {"spacing_rule": "scene"}
    if spacing in ("auto", "paper"):
        from rif.theory.sampling import scene_spacing

        step, why = scene_spacing(scene, gbuf, tolerance=tolerance,
                                  mode="2d" if spacing == "auto" else "paper")
    else:
        try:
            step = float(spacing)
        except ValueError:
            raise InputError(f"--spacing must be a number, 'auto' or 'paper', not {spacing!r}") from None
        why = {}
        if not step > 0:
            raise InputError(f"--spacing must be > 0, not {spacing}")
    grid = LightGrid.covering(scene.grid.q_range, scene.grid.r_range, step)
    return grid, dict(why, spacing_rule=spacing, requested_spacing=step)


def run(args) -> int:
    from rif.scenes.scene import gbuffer
    from rif.scenes.truth import synthesize

    scene = load_with_resolution(args.scene, args.resolution)
    gbuf = gbuffer(scene)
    grid, why = grid_for(scene, args.spacing, args.tolerance, gbuf)
    if grid.count > 40000:
        raise InputError(f"the grid would hold {grid.count} lights ({grid.nq}x{grid.nr}); "
                         "give a larger --spacing or a smaller scene grid")
    start = time.perf_counter()
    if args.backend == "gl":
        from rif.gl.capture import synthesize_gl

        field = synthesize_gl(scene, grid=grid, gbuf=gbuf, progress=progress_enabled(args))
    else:
        field = synthesize(scene, grid=grid, precision=args.precision, gbuf=gbuf,
                           progress=progress_enabled(args))
    seconds = time.perf_counter() - start
    write_field(args.out, field, precision=args.precision)
    figures = {"out": str(args.out), "scene": scene.name, "backend": args.backend,
               "grid": {"q0": grid.q0, "dq": grid.dq, "nq": grid.nq,
                        "r0": grid.r0, "dr": grid.dr, "nr": grid.nr},
               "samples": grid.count, "seconds": seconds,
               "samples_per_second": grid.count / seconds if seconds > 0 else None,
               "precision": args.precision, **why}
    emit(args, figures, f"wrote {args.out}: {scene.name}, {grid.nq}x{grid.nr} lights "
                        f"(dq {grid.dq:.4g}, dr {grid.dr:.4g}), {scene.camera.width}x"
                        f"{scene.camera.height}, {seconds:.1f} s")
    return 0
