"""``rif experiment NAME``: the paper's experiments, reproduced (``docs/experiments.md``).

NAME is ``onplane`` (Sec. 6, Fig. 10: fields at 0.9x and 1.8x the Eq. (3) and 2D-safe
spacing on glossy-blob, random on-plane lights), ``offplane-fig4`` (Sec. 3.2, Fig. 4: a
plane relit with a wrong constant depth under off-plane lights), ``offplane-fig11``
(Sec. 6, Fig. 11: glossy-blob with every depth wrong by the modified Eq. (5) bound) or
``all``. PNG figures go to ``--out``; the text output is the markdown tables of
``docs/experiments.md``; ``--json`` prints every figure instead.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rif.errors import InputError

from ._common import SEED, add_json, emit, progress_enabled

NAMES = ("onplane", "offplane-fig4", "offplane-fig11", "all")
DEFAULT_OUT = "rif-experiments"

EPILOG = """\
example: rif experiment all --out docs/figures      (the full run of docs/experiments.md)
         rif experiment onplane --quick --json       (a smoke run, under a minute)
"""


def register(subparsers) -> None:
    """Add ``rif experiment`` to the CLI's subparsers."""
    p = subparsers.add_parser(
        "experiment", help="reproduce the paper's experiments (Figs. 4, 10, 11)",
        description=__doc__, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("name", choices=NAMES, help="which experiment")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR",
                   help=f"folder for the PNG figures (default {DEFAULT_OUT}; made if missing)")
    p.add_argument("--quick", action="store_true",
                   help="small sizes (lower resolution, fewer lights): a smoke run")
    p.add_argument("--seed", type=SEED, default=0,
                   help="seed of the random on-plane lights (default 0)")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the experiment(s), write the figures, print the tables (or JSON)."""
    from app.bench import experiments as ex

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out must be a folder, not the file {out}")
    config = ex.QUICK if args.quick else ex.FULL
    progress = progress_enabled(args)
    if args.name == "onplane":
        res = {"onplane": ex.onplane(config, seed=args.seed, out=out, progress=progress)}
    elif args.name == "offplane-fig4":
        res = {"offplane-fig4": ex.fig4_pair(config, out=out, progress=progress)}
    elif args.name == "offplane-fig11":
        res = {"offplane-fig11": ex.offplane_fig11(config, out=out, progress=progress)}
    else:
        res = ex.run_all(config, out=out, seed=args.seed, progress=progress)
    emit(args, res, tables(res))  # --json: {NAME: figures}, one key per experiment run
    return 0


# --------------------------------------------------------------------------- markdown


def _f(x, digits: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{digits}g}"


def _row(cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def tables(res: dict) -> str:
    """The markdown tables of every experiment in ``res``."""
    parts = []
    if "onplane" in res:
        parts.append(onplane_table(res["onplane"]))
    if "offplane-fig4" in res:
        parts.append(fig4_table(res["offplane-fig4"]))
    if "offplane-fig11" in res:
        parts.append(fig11_table(res["offplane-fig11"]))
    secs = res.get("seconds")
    if secs is not None:
        parts.append(f"total time: {secs:.1f} s")
    return "\n\n".join(parts)


def onplane_table(r: dict) -> str:
    b = r["bounds"]
    lines = [
        f"### On-plane ({r['scene']}, {r['resolution'][0]}x{r['resolution'][1]}, "
        f"{len(r['lights'])} lights per field, seed {r['seed']}, {r['seconds']:.1f} s)",
        "",
        f"z_min {b['z_min']:.4f}; I_max {b['i_max']:g}; eps {b['eps']:.5g}; view cone "
        f"half-angle {_f(b['views'] and b['views']['half_angle_deg'])} deg; "
        f"B2_q {b['B2_q']:.4g}, B2_r {b['B2_r']:.4g}; Eq. (3) dq {b['dq_paper']:.4g}; "
        f"2D-safe dq {b['dq_2d']:.4g}. I_max for an Eq. (3) bound of 0.103: "
        f"{b['imax_for_0103']:.3g} at our z_min, {b['imax_for_0103_at_z2']:.3g} at z = 2"
        + (f"; any view: {b['imax_for_0103_any_view']:.3g} / {b['imax_for_0103_at_z2_any_view']:.3g}"
           if "imax_for_0103_any_view" in b else "") + ".",
        "",
        _row(["bound", "factor", "dq", "lights in grid", "worst case 1D / 2D", "max", "p99",
              "max, smooth cells", "max, terminator cells (share)", "within 16?", "paper"]),
        _row(["---"] * 11),
    ]
    paper = dict(zip((0.9, 1.8), zip(r["paper"]["spacings"], r["paper"]["within_tolerance"],
                                     strict=True), strict=True))
    for f in r["fields"]:
        t = f["terminator"]
        ps, pw = paper.get(f["factor"], (None, None))
        lines.append(_row([
            "Eq. (3)" if f["mode"] == "paper" else "2D-safe", f"{f['factor']:g}x",
            f"{f['spacing']:.4g}", f["lights_in_grid"],
            f"{f['predicted_max_1d']:.1f} / {f['predicted_max_2d']:.1f}",
            f"{f['all']['max']:.2f}", f"{f['all']['p99']:.3f}", f"{f['smooth']['max']:.2f}",
            "none" if t is None else f"{t['max']:.2f} ({100 * f['terminator_fraction']:.2f}%)",
            "yes" if f["all"]["max"] <= r["tolerance"] else "no",
            "" if ps is None else f"dq {ps}: {'within' if pw else 'over'} 16"]))
    return "\n".join(lines)


def fig4_table(pair: dict) -> str:
    lines = ["### Fig. 4 (a plane at z* = 1, wrong constant depth)", "",
             _row(["scene", "assumed z", "max (field / continuous)", "centre: peak z, max",
                   "right end: peak z, max", "paper"]), _row(["---"] * 6)]
    for r in pair.values():
        for a in r["assumed"]:
            c, e = a["peak_centre_continuous"], a["peak_right_continuous"]
            cf, ef = a["peak_centre"], a["peak_right"]
            lines.append(_row([
                r["scene"], f"{a['assumed_z']:g}",
                f"{a['max']:.1f} / {max(max(x) for x in a['map_continuous']):.1f}",
                f"{c['z_refined']:.2f} ({cf['z_refined']:.2f}), {c['max']:.1f}",
                f"{e['z_refined']:.2f} ({ef['z_refined']:.2f}), {e['max']:.1f}"
                + ("" if e["interior"] else " (at the end)"),
                "peak near -0.5; right end above centre"]))
    for r in pair.values():
        lines.append(f"\n{r['scene']}: {r['resolution'][0]}x{r['resolution'][1]}, lights "
                     f"q {r['q'][0]:g}..{r['q'][-1]:g} x z 0..{r['z'][-1]:g} "
                     f"({len(r['q'])}x{len(r['z'])}); field floor (exact depth) max "
                     f"{r['floor_max']:.2f}; lost pixels {r['uncovered_pixel_lights']}; "
                     f"{r['seconds']:.1f} s. Peak z: continuous relight (field relight).")
    return "\n".join(lines)


def _case(row: dict, f: float, s: int) -> dict:
    return next(c for c in row["cases"] if abs(c["factor"] - f) < 1e-12 and c["sign"] == s)


def fig11_table(r: dict) -> str:
    d = r["depth_error_modified"]
    lines = [
        f"### Fig. 11 ({r['scene']}, {r['resolution'][0]}x{r['resolution'][1]}, "
        f"{r['seconds']:.1f} s)", "",
        f"B0 {r['B0']:.4g}, B1 {r['B1']:.4g} (numeric, the camera's view cone); eps "
        f"{r['eps']:.5g}; modified depth error per pixel {d['min']:.4g}..{d['max']:.4g} "
        f"({d['at_z_min']:.4g} at z_min); field dq {r['field_spacing']:.4g} "
        f"({r['field_factor']:g}x Eq. (3)). Cells: max over pixels, continuous / field "
        "relight, depth error sign + / -.", ""]
    zs = [r["light_z_half"], *r["paper_z"]]
    paper = dict(zip(r["paper_z"], r["paper"]["sweep_error"], strict=True))
    paper[r["light_z_half"]] = r["paper"]["max_error_2x"]
    for name, col in r["columns"].items():
        q, rr = col["light_qr"]
        lines += [f"light at ({q:.3g}, {rr:.3g}, z) ({name}):", "",
                  _row(["light z", "paper (2x)", *[f"{f:.3g}x modified" for f in r["factors"]],
                        "exact depth (field)"]), _row(["---"] * (3 + len(r["factors"])))]
        rows = {round(x["z"], 9): x for x in col["rows"]}
        for z in sorted(zs, reverse=True):
            x = rows[round(z, 9)]
            cells = []
            for f in r["factors"]:
                p, m = _case(x, f, 1), _case(x, f, -1)
                cells.append(f"{p['continuous_max']:.1f}/{p['field_max']:.1f} , "
                             f"{m['continuous_max']:.1f}/{m['field_max']:.1f}")
            lines.append(_row([f"{z:.4g}", _f(paper.get(z)), *cells, f"{x['floor_max']:.1f}"]))
        lines.append("")
        for f in r["factors"]:
            if f < 1:
                continue
            for s in (1, -1):
                for kind in ("continuous", "field"):
                    ys = [_case(x, f, s)[f"{kind}_max"] for x in col["rows"]]
                    k = max(range(len(ys)), key=ys.__getitem__)
                    lines.append(f"- {f:g}x, sign {'+' if s > 0 else '-'}, {kind}: peak "
                                 f"{ys[k]:.1f} at z = {col['rows'][k]['z']:.3f}")
        lines.append("")
    return "\n".join(lines)
