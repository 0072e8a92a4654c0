"""``rif synth SCENE -o FIELD.exr``: render a scene's reflected irradiance field.

The light grid is the scene's own unless ``--spacing`` changes it: a number (scene
units), ``auto`` (the 2D-safe sampling bound of the scene's materials at its z_min
and tolerance), or ``paper`` (the paper's 1D bound, Eq. 3).

``--light-kind directional`` renders a directional field instead: lights at infinity on
a grid over ``(u, v) = (w_x / -w_z, w_y / -w_z)`` (``w`` the unit direction towards the
light), unit irradiance. Its ``(u, v)`` range is ``--uv-range`` or the directions of the
scene's grid lights seen from the centroid of the seen surface; its spacing defaults to
``auto``, the 2D-safe bound on ``|d2E/du2|`` of the scene's materials (``rif bound
--light-kind directional``); its I_max follows the presets' rule over its own samples.

With ``--codec dct|lowrank`` the field is written compressed (``.rifz``) within
``--max-added-error`` greylevels, as by ``rif compress``.
"""

from __future__ import annotations

import re
import sys
import time

from rif.errors import InputError
from rif.core.field import LightGrid
from rif.io.fieldfile import PRECISIONS, SPACING_RANGE, write_field
from rif.limits import check_count
from rif.numbers import parse_number, parse_numbers

from ._common import TOLERANCE, add_json, emit, progress_enabled
from .compress import add_codec_options, compress_and_write, describe

# bytes per light-pixel-channel a synth run holds: the float32 samples, the writer's copy
# of each channel and the float64 exposure of the light being rendered
SYNTH_BYTES = 4 + 4 + 8
MAX_UV = 1e6  # (u, v) = (w_x, w_y) / -w_z: 1e6 is a direction 1e-6 rad from the plane


def add_resolution(parser) -> None:
    parser.add_argument("--resolution", default=None, metavar="WxH",
                        help="image resolution (default: the scene's)")


def parse_resolution(text: str | None) -> tuple[int, int] | None:
    """``WxH`` in plain digits, each >= 1, within the memory budget (rif.scenes.scene)."""
    if text is None:
        return None
    m = re.fullmatch(r"([0-9]+)[xX]([0-9]+)", text, re.ASCII)
    if not m or int(m[1]) < 1 or int(m[2]) < 1:
        raise InputError(f"--resolution must look like 256x192 (two whole numbers >= 1), not {text!r}")
    from rif.scenes.scene import check_resolution

    w, h = int(m[1]), int(m[2])
    check_resolution(w, h, f"--resolution {text}")
    return w, h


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
    p.add_argument("--tolerance", type=TOLERANCE, default=16.0,
                   help="tolerance in greylevels for --spacing auto|paper (default 16)")
    p.add_argument("--light-kind", choices=("point", "directional"), default="point",
                   help="point (lights on the qr plane, the default) or directional (lights "
                        "at infinity over a (u, v) grid; default spacing auto)")
    p.add_argument("--uv-range", default=None, metavar="U0,U1,V0,V1",
                   help="directional: the (u, v) extent of the grid (default: the directions "
                        "of the scene's grid lights from the surface's centroid)")
    add_resolution(p)
    p.add_argument("--precision", choices=PRECISIONS, default="float", help="sample storage")
    p.add_argument("--backend", choices=("numpy", "gl"), default="numpy",
                   help="numpy (float64 truth) or gl (GLSL BRDFs, float32)")
    add_codec_options(p, required=False)
    add_json(p)
    p.set_defaults(func=run)


def parse_uv_range(text: str | None) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """``U0,U1,V0,V1`` as ``((u0, u1), (v0, v1))``, or None."""
    if text is None:
        return None
    u0, u1, v0, v1 = parse_numbers(text, "--uv-range U0,U1,V0,V1", (4,), -MAX_UV, MAX_UV)
    if not (u1 > u0 and v1 > v0):
        raise InputError(f"--uv-range needs U1 > U0 and V1 > V0, not {text!r}")
    return (u0, u1), (v0, v1)


def directional_scene(scene, gbuf, ranges):
    """The scene with the I_max of its directional lights over ``ranges``."""
    from dataclasses import replace

    from rif.scenes.truth import directional_i_max

    return replace(scene, i_max=directional_i_max(scene, gbuf, *ranges))


def grid_for(scene, spacing: str | None, tolerance: float, gbuf, light_kind: str = "point",
             ranges: tuple | None = None, bound: tuple[float, dict] | None = None
             ) -> tuple[LightGrid, dict]:
    """The light grid a synth run uses, and how its spacing was chosen. A directional
    field's grid spans ``ranges`` (its ``(u, v)`` extent) and defaults to ``auto``.
    ``bound``: the 2D-safe ``scene_spacing`` already computed, reused by ``auto``."""
    if light_kind == "directional":
        spacing = "auto" if spacing is None else spacing
    else:
        ranges = (scene.grid.q_range, scene.grid.r_range)
    if spacing is None:
        return scene.grid, {"spacing_rule": "scene"}
    if spacing in ("auto", "paper"):
        from rif.theory.sampling import scene_spacing

        if spacing == "auto" and bound is not None:
            step, why = bound
        else:
            step, why = scene_spacing(scene, gbuf, tolerance=tolerance,
                                      mode="2d" if spacing == "auto" else "paper",
                                      light_kind=light_kind)
    else:
        try:
            step = parse_number(spacing, "--spacing", *SPACING_RANGE)
        except InputError:
            raise InputError(f"--spacing must be a number in [{SPACING_RANGE[0]:g}, {SPACING_RANGE[1]:g}], "
                             f"'auto' or 'paper', not {spacing!r}") from None
        why = {}
    (qa, qb), (ra, rb) = ranges
    lights = ((qb - qa) / step + 2) * ((rb - ra) / step + 2)  # a float: never overflows
    h, w = scene.camera.height, scene.camera.width
    check_count(lights, w * h * scene.channels * SYNTH_BYTES, f"--spacing {spacing} ({lights:.3g} lights "
                f"of {w}x{h} pixels)")
    grid = LightGrid.covering(*ranges, step)
    return grid, dict(why, spacing_rule=spacing, requested_spacing=step)


# A grid this much coarser than the bound (relative) still counts as at the bound:
# LightGrid.covering rounds the spacing down to fit the extent, so it is never coarser
# by more than float rounding.
BOUND_SLACK = 1e-9


def sampling_check(grid: LightGrid, bound: float, tolerance: float, light_kind: str = "point"
                   ) -> dict:
    """Whether ``grid`` is sampled coarser than the 2D-safe ``bound``: JSON-ready figures,
    with a ``warning`` sentence when it is (empty otherwise)."""
    worst = max(grid.dq, grid.dr)
    coarser = worst > bound * (1 + BOUND_SLACK)
    a, b = ("du", "dv") if light_kind == "directional" else ("dq", "dr")
    warning = (f"the light grid ({a} {grid.dq:.4g}, {b} {grid.dr:.4g}) is {worst / bound:.2f}x "
               f"coarser than the 2D-safe sampling bound {bound:.4g} for {tolerance:g} "
               "greylevels: novel lights may err by more than the tolerance; use --spacing "
               "auto (or a spacing <= the bound)") if coarser else ""
    return {"bound": bound, "bound_mode": "2d", "tolerance": tolerance, "dq": grid.dq,
            "dr": grid.dr, "ratio": worst / bound, "coarser_than_bound": coarser,
            "warning": warning}


def run(args) -> int:
    import dataclasses

    from rif.progress import ticking
    from rif.scenes.truth import synthesize

    show = progress_enabled(args)
    start = time.perf_counter()
    scene = load_with_resolution(args.scene, args.resolution)
    ranges = _check(args)  # bad input: one line, before any progress
    with ticking("rif synth: scene and sampling bound", show):
        scene, gbuf, grid, why, bound = _plan(args, scene, ranges)
    check_count(grid.count, scene.camera.width * scene.camera.height * scene.channels * SYNTH_BYTES,
                f"{scene.name}'s {grid.nq}x{grid.nr} light grid")
    kind = args.light_kind
    check = sampling_check(grid, bound[0], args.tolerance, kind)
    if check["warning"]:
        print(f"rif synth: warning: {check['warning']}", file=sys.stderr)
    t_bound = time.perf_counter()
    if args.backend == "gl":
        from rif.gl.capture import synthesize_gl

        field = synthesize_gl(scene, grid=grid, gbuf=gbuf, progress=show)
    else:
        field = synthesize(scene, grid=grid, precision=args.precision, gbuf=gbuf,
                           progress=show, light_kind=kind)
    t_render = time.perf_counter()
    field = dataclasses.replace(field, meta={**field.meta, "sampling": check})
    compression = None
    with ticking(f"rif synth: writing {args.out}", show):
        if args.codec is None:
            write_field(args.out, field, precision=args.precision)
        else:
            compression = compress_and_write(field, args, args.out)
    end = time.perf_counter()
    seconds = end - start
    figures = {"out": str(args.out), "scene": scene.name, "backend": args.backend,
               "grid": {"q0": grid.q0, "dq": grid.dq, "nq": grid.nq,
                        "r0": grid.r0, "dr": grid.dr, "nr": grid.nr},
               "samples": grid.count, "seconds": seconds,
               "stage_seconds": {"bound": t_bound - start, "render": t_render - t_bound,
                                 "write": end - t_render},
               "samples_per_second": grid.count / (t_render - t_bound)
               if t_render > t_bound else None,
               "precision": args.precision, "sampling": check, **why, "light_kind": kind,
               "i_max": field.i_max, "compression": compression}
    axes = ("du", "dv") if kind == "directional" else ("dq", "dr")
    emit(args, figures, f"wrote {args.out}: {scene.name}, {grid.nq}x{grid.nr} {kind} lights "
                        f"({axes[0]} {grid.dq:.4g}, {axes[1]} {grid.dr:.4g}), {scene.camera.width}x"
                        f"{scene.camera.height}, {seconds:.1f} s"
                        + (f"\n{describe(compression)}" if compression else ""))
    return 0


def _check(args):
    """The options' own checks; returns ``--uv-range`` parsed (or None)."""
    if args.light_kind == "directional" and args.backend == "gl":
        raise InputError("--backend gl synthesises point fields only; use --backend numpy "
                         "for --light-kind directional")
    ranges = parse_uv_range(args.uv_range)
    if args.light_kind != "directional" and ranges is not None:
        raise InputError("--uv-range goes with --light-kind directional")
    return ranges


def _plan(args, scene, ranges):
    """The scene (a directional field's I_max), its G-buffer, the grid, how its spacing
    was chosen, and the 2D-safe bound ``(spacing, why)`` the grid is checked against."""
    from rif.scenes.scene import gbuffer
    from rif.theory.sampling import scene_spacing

    gbuf = gbuffer(scene)
    kind = args.light_kind
    if kind == "directional":
        from rif.scenes.truth import directional_defaults

        ranges = ranges or directional_defaults(scene, gbuf)
        scene = directional_scene(scene, gbuf, ranges)
    bound = scene_spacing(scene, gbuf, tolerance=args.tolerance, mode="2d", light_kind=kind)
    grid, why = grid_for(scene, args.spacing, args.tolerance, gbuf, kind, ranges, bound)
    return scene, gbuf, grid, why, bound
