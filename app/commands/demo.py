"""``rif demo [--out DIR]``: the main job end to end on an embedded scene.

Synthesises ``glossy-blob-diffuse``'s field (the glossy blob with a diffuse term, so
its shape shows and not only its highlights) at the 2D-safe sampling bound, relights
it under a few novel on-plane lights, compares each with the float64 ground truth, and
writes PNGs (truth, relit, error map), an error histogram and ``report.md``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from rif.errors import InputError
from rif.io.atomic import atomic_path
from rif.io.images import write_image
from rif.progress import ticking
from rif.core.lights import PointLight
from rif.core.metrics import compare, greylevel_error

from ._common import SEED, TOLERANCE, add_json, emit, integer_type, progress_enabled
from .relight import make_relighter
from .synth import grid_for


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="synthesise, relight and check a scene end to end",
                              description=__doc__)
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--scene", default="glossy-blob-diffuse",
                   help="preset or TOML (default glossy-blob-diffuse)")
    p.add_argument("--lights", type=integer_type(1, 1000), default=4, help="number of novel lights (default 4)")
    p.add_argument("--tolerance", type=TOLERANCE, default=16.0, help="greylevels (default 16)")
    p.add_argument("--backend", choices=("gl", "numpy"), default=None,
                   help="relighting backend (default gl when available)")
    p.add_argument("--seed", type=SEED, default=2002, help="seed of the novel lights")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from app.bench import plots
    from rif.scenes.scene import gbuffer, load_scene
    from rif.scenes.truth import exposure, synthesize

    if args.lights < 1:
        raise InputError(f"--lights must be >= 1, not {args.lights}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with ticking("rif demo: scene and sampling bound", progress_enabled(args)):
        scene = load_scene(args.scene)
        gbuf = gbuffer(scene)
        grid, why = grid_for(scene, "auto", args.tolerance, gbuf)
    t1 = time.perf_counter()
    field = synthesize(scene, grid=grid, gbuf=gbuf, progress=progress_enabled(args))
    t2 = time.perf_counter()
    relighter, backend = make_relighter(field, args.backend, "hardware", "float", "float32")
    rng = np.random.default_rng(args.seed)
    (qa, qb), (ra, rb) = grid.q_range, grid.r_range
    rows, errors = [], {}
    for k in range(args.lights):
        light = PointLight((rng.uniform(qa, qb), rng.uniform(ra, rb), 0.0))
        truth = exposure(scene, gbuf, [light])
        relit = relighter.relight([light]).image
        stats = compare(relit, truth, scene.i_max, mask=gbuf.coverage, tolerance=args.tolerance)
        err = greylevel_error(relit, truth, scene.i_max)
        errors[f"light {k}"] = err[gbuf.coverage]
        # sRGB for viewing; every error figure stays in linear greylevels.
        write_image(out / f"truth_{k}.png", truth, scene.i_max, display="srgb")
        write_image(out / f"relit_{k}.png", relit, scene.i_max, display="srgb")
        plots.save_error_map(out / f"error_{k}.png", err, args.tolerance, gbuf.coverage,
                             f"light ({light.position[0]:.3f}, {light.position[1]:.3f}): "
                             f"max {stats.max:.2f} greylevels")
        rows.append({"light": list(light.position), "max": stats.max, "p99": stats.p99,
                     "mean": stats.mean, "over_fraction": stats.over_fraction})
    t3 = time.perf_counter()
    plots.save_histograms(out / "histogram.png", errors, args.tolerance,
                          f"{scene.name}: relit vs truth, dq = {grid.dq:.4g}")
    figures = {"out": str(out), "scene": scene.name, "backend": backend,
               "grid": {"nq": grid.nq, "nr": grid.nr, "dq": grid.dq, "dr": grid.dr},
               "tolerance": args.tolerance, "i_max": scene.i_max, "lights": rows,
               "max_error": max(r["max"] for r in rows),
               "seconds": {"bound": t1 - t0, "synth": t2 - t1, "relight_and_check": t3 - t2},
               **{k: v for k, v in why.items() if isinstance(v, (int, float, str))}}
    _write_report(out / "report.md", figures)
    emit(args, figures, f"{scene.name}: {grid.nq}x{grid.nr} lights at dq {grid.dq:.4g}; "
                        f"max error {figures['max_error']:.2f} greylevels over {len(rows)} novel "
                        f"lights (tolerance {args.tolerance:g}); wrote {out}/report.md and PNGs")
    return 0


def _write_report(path: Path, f: dict) -> None:
    lines = [
        f"# rif demo: {f['scene']}", "",
        f"Field: {f['grid']['nq']}x{f['grid']['nr']} lights, dq = {f['grid']['dq']:.5g}, "
        f"dr = {f['grid']['dr']:.5g} (2D-safe sampling bound for {f['tolerance']:g} greylevels, "
        f"I_max = {f['i_max']:g}). Relit with the {f['backend']} backend.", "",
        "| light (q, r) | max | p99 | mean | % over tolerance |", "|---|---|---|---|---|",
    ]
    for r in f["lights"]:
        lines.append(f"| ({r['light'][0]:.3f}, {r['light'][1]:.3f}) | {r['max']:.2f} | "
                     f"{r['p99']:.2f} | {r['mean']:.3f} | {100 * r['over_fraction']:.2f} |")
    s = f["seconds"]
    lines += ["", f"Errors in greylevels over covered pixels. Time: bound {s['bound']:.1f} s, "
                  f"synthesis {s['synth']:.1f} s, relight + check {s['relight_and_check']:.1f} s.",
              "", "Images: `truth_K.png`, `relit_K.png` (sRGB-encoded for viewing), `error_K.png` "
              "(linear greylevels), `histogram.png`.", ""]
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines))
