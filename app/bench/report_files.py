"""The benchmark report's files: ``report.json``, ``report.md`` and the PNG plots.

Everything here reads the figures ``app.bench.report.run_report`` measured; nothing is typed in.

``report.json`` keys
--------------------
``options`` (what was measured: scenes, quick, width, max_axis, frames, timing_frames,
warmup, tolerance, seed, spacings, methods, kinds, depths, counts, baselines,
direction_modes, gl), ``machine`` (cpus, bandwidth_gbs, gl_renderer, gl_version,
gl_unavailable, load_average), ``seconds``, ``histogram_edges`` (greylevel bin edges of every
``histogram``; the last bin is open-ended), ``scenes`` (per scene: resolution, channels,
i_max, covered_pixels, grid_range, bounds {dq_2d, dq_paper, z_min, eps, tolerance, views,
materials, ...}, grids {label: bound_mode, factor, bound_spacing, requested_spacing,
stretch, capped, achieved_dq, achieved_dr, nq, nr, lights, achieved_over_bound},
novel_lights, centre, depths {spec: layers, bytes, source}, seconds, pareto_time_p99,
pareto_time_max, pareto_storage_p99, pareto_by_kind {kind: ids}, configurations,
unavailable), ``configs`` (one row per configuration, below) and ``extreme`` (the
stiff/extreme cases: case, would_go_wrong, rif_does, measured, stated, ok, figures).

A ``configs`` row: ``id``, ``scene``, ``spacing``, ``method``, ``family`` (rif, ptm, hsh),
``backend``, ``variant``, ``precision``, ``kind``, ``depth``, ``lights`` (per frame),
``status`` ("ok" or "unavailable") and ``reason``, ``grid`` [nq, nr], ``dq``, ``dr``,
``capped``, ``achieved_over_bound``, ``bound`` (the 2D-safe on-plane error bound at that
spacing, greylevels), and when measured: ``max``, ``p99``, ``mean`` (greylevels),
``over_fraction``, ``max_smooth``, ``smooth_fraction``, ``coverage``, ``nonfinite``, ``pixels``,
``histogram`` (counts per bin of ``histogram_edges``; trailing empty bins left out), ``ms``
(median per frame), ``frame_bytes``, ``floor_ms``, ``ratio_to_floor``,
``storage_bytes``, ``depth_layers``, ``fit_seconds`` (baselines), ``pareto``.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np

from app.bench.plots import pyplot
from rif.io.atomic import atomic_path
from rif.io.jsonable import plain

KIND_ORDER = ("on-plane", "off-plane", "directional")
SPACING_COLOURS = {"0.5x": "#1b9e77", "1x": "#d95f02", "2x": "#7570b3", "paper": "#e7298a",
                   "dir-1x": "#66a61e"}
BASELINE_COLOURS = {"ptm": "#444444", "hsh": "#999999"}
MARKERS = {"numpy": "o", "gl": "s", "ptm": "^", "hsh": "v"}
README_START, README_END = "<!-- report:headline:start -->", "<!-- report:headline:end -->"
NONE = "-"  # a figure that does not exist (unavailable, or not defined for the row)
ERROR_FLOOR = 1e-3  # greylevels: zero errors are drawn here on the log axes


def _fmt(x, spec: str = ".2f") -> str:
    if x is None:
        return NONE
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return format(x, spec)


def _mib(n) -> str:
    return NONE if n is None else f"{n / 2**20:.3g}"


def _pct(x) -> str:
    return NONE if x is None else f"{100 * x:.2f}"


def _by_kind(rows: list[dict]) -> dict[str, list[str]]:
    from app.bench.report import pareto_front

    return {k: pareto_front([r for r in rows if r["kind"] == k]) for k in KIND_ORDER
            if any(r["kind"] == k for r in rows)}


# ----------------------------------------------------------------------------- tables


def _config_table(rows: list[dict]) -> list[str]:
    head = ("| spacing | method | lights | depth | n | max | p99 | mean | % > tol | max smooth "
            "| bound | coverage | ms/frame | floor ms | ratio | storage MiB | status |")
    out = [head, "|" + "---|" * 17]
    for r in rows:
        ok = r["status"] == "ok"
        status = "ok" + (" ★" if r.get("pareto") else "") if ok else f"unavailable: {r['reason']}"
        out.append(
            f"| {r['spacing']} | {r['method']} | {r['kind']} | {r['depth'] or NONE} | "
            f"{r['lights']} | {_fmt(r.get('max'))} | {_fmt(r.get('p99'))} | "
            f"{_fmt(r.get('mean'), '.3f')} | {_pct(r.get('over_fraction'))} | "
            f"{_fmt(r.get('max_smooth'))} | {_fmt(r.get('bound'), '.1f')} | "
            f"{_pct(r.get('coverage'))} | {_fmt(r.get('ms'), '.3f')} | "
            f"{_fmt(r.get('floor_ms'), '.4f')} | {_fmt(r.get('ratio_to_floor'), '.0f')} | "
            f"{_mib(r.get('storage_bytes'))} | {status} |")
    return out


HEADLINE_METHODS = ("numpy-float32", "gl-hardware-half", "gl-exact-float")
HEADLINE_LIGHTS = ((("on-plane", None), ("off-plane", "exact"), ("off-plane", "auto"),
                    ("directional", "exact")))


def headline_rows(report: dict, scene: str) -> list[dict]:
    """The headline selection, one light per frame: at 1x, ``HEADLINE_METHODS`` under
    ``HEADLINE_LIGHTS``; the on-plane spacing sweep of NumPy float32; the baselines on
    on-plane lights (NumPy, both direction modes; GL half per pixel); the directional
    field (``dir-1x``, NumPy float32) under directional and exact-depth off-plane lights."""
    rows = [r for r in report["configs"] if r["scene"] == scene and r["lights"] == 1]
    pick = [r for m in HEADLINE_METHODS for kind, depth in HEADLINE_LIGHTS for r in rows
            if r["spacing"] == "1x" and r["method"] == m and (r["kind"], r["depth"])
            == (kind, depth)]
    pick += [r for lab in ("0.5x", "2x", "paper") for r in rows if r["spacing"] == lab
             and r["method"] == "numpy-float32" and r["kind"] == "on-plane"]
    pick += [r for r in rows if r["spacing"] == "dir-1x" and r["method"] == "numpy-float32"
             and (r["kind"], r["depth"]) in (("directional", None), ("off-plane", "exact"))]
    pick += [r for r in rows if r["family"] != "rif" and r["kind"] == "on-plane"
             and (r["backend"] == "numpy" or (r["variant"] == "per-pixel"
                                               and r["precision"] == "half"))]
    return pick


def headline_table(report: dict, scene: str) -> list[str]:
    """A compact markdown table (the README's) of ``headline_rows``."""
    out = ["| spacing | method | lights | depth | max | p99 | % > tol | ms/frame | ratio to floor "
           "| storage MiB |", "|" + "---|" * 10]
    for r in headline_rows(report, scene):
        if r["status"] != "ok":
            out.append(f"| {r['spacing']} | {r['method']} | {r['kind']} | {r['depth'] or NONE} "
                       f"| unavailable: {r['reason']} |||||")
            continue
        out.append(f"| {r['spacing']} | {r['method']} | {r['kind']} | {r['depth'] or NONE} | "
                   f"{_fmt(r['max'])} | {_fmt(r['p99'])} | {_pct(r['over_fraction'])} | "
                   f"{_fmt(r['ms'], '.3f')} | {_fmt(r['ratio_to_floor'], '.0f')} | "
                   f"{_mib(r['storage_bytes'])} |")
    return out


def _scene_header(name: str, s: dict, report: dict) -> list[str]:
    b = s["bounds"]
    w, h = s["resolution"]
    out = [f"## {name}", "",
           f"{w}x{h} pixels, {s['channels']} channel(s), I_max {s['i_max']:g}, "
           f"{s['covered_pixels']} covered pixels; z_min {b['z_min']:.4g}; tolerance "
           f"{b['tolerance']:g} greylevels (eps {b['eps']:.4g}); materials {b['materials']}.",
           f"Bounds: 2D-safe spacing **{b['dq_2d']:.4g}**, paper Eq. (3) **{b['dq_paper']:.4g}** "
           f"(views: {b['views']}).", "",
           "| spacing | bound | requested | achieved dq x dr | grid | capped (stretch) "
           "| achieved / 2D bound |", "|" + "---|" * 7]
    for lab, g in s["grids"].items():
        capped = f"yes ({g['stretch']:.3g}x)" if g["capped"] else "no"
        out.append(f"| {lab} | {g['bound_mode']} {g['bound_spacing']:.4g} | "
                   f"{g['requested_spacing']:.4g} | {g['achieved_dq']:.4g} x "
                   f"{g['achieved_dr']:.4g} | {g['nq']}x{g['nr']} | {capped} | "
                   f"{max(g['achieved_dq'], g['achieved_dr']) / b['dq_2d']:.3g} |")
    depths = s.get("depths", {})
    if depths:
        out += ["", "Depth: " + "; ".join(
            f"`{k}`: {v['layers'] if v['layers'] else 'float map'} "
            f"({v['bytes']} bytes; {v['source']})" for k, v in depths.items())]
    return out


def _extreme_table(cases: list[dict]) -> list[str]:
    out = ["## Stiff and extreme cases", "",
           "Each row is also a test (`tests/test_extreme.py`), asserting the same figures.", "",
           "| case | what would go wrong | what rif does | measured | stated error | ok |",
           "|---|---|---|---|---|---|"]
    for c in cases:
        out.append(f"| {c['case']} | {c['would_go_wrong']} | {c['rif_does']} | {c['measured']} "
                   f"| {c['stated']} | {'yes' if c['ok'] else '**NO**'} |")
    return out


def markdown(report: dict) -> str:
    """``report.md``: the reading guide, per scene the grids, headline, plots and every row."""
    o, m = report["options"], report["machine"]
    lines = [
        "# rif benchmark report", "",
        f"`rif bench report{' --quick' if o['quick'] else ''}`: scenes "
        f"{', '.join(o['scenes'])}; {o['frames']} random novel lights per configuration "
        f"(seed {o['seed']}); times are the median of {o['timing_frames']} frames after "
        f"{o['warmup']} warm-up. Machine: {m['cpus']} CPUs, copy bandwidth "
        f"{m['bandwidth_gbs']:.2f} GB/s, load {m['load_average'][0]:.2f} -> "
        f"{m['load_average'][1]:.2f}; GL: {m['gl_renderer'] or m['gl_unavailable']}. "
        f"Total {report['seconds']:.0f} s.", "",
        "How to read: errors are greylevels of an 8-bit display (255 = I_max) against the "
        "float64 ground truth, over the pixels a method covers (out-of-grid queries are "
        "excluded under the `zero` policy and counted in *coverage*); *max smooth* leaves out "
        "the pixels whose four samples straddle a shadow edge (there the error is O(dq), "
        "docs/design.md §3); *bound* is the 2D-safe on-plane bound at the achieved spacing; *floor* "
        "is the time to stream the bytes one frame must read (4 samples per light and pixel, "
        "plus depth; the coefficients for a baseline) at the measured bandwidth; ★ marks the "
        "error-vs-time Pareto front of its light kind. The spacing sweep runs one light per "
        "frame; superposition of 4 and 16 lights (intensity 1/n each) runs at 1x.",
        "",
        "Baselines (PTM RGB/LRGB, HSH orders 2/3) are fitted per pixel by least squares to "
        "the 1x samples and **assume directional light**: the light direction is taken from "
        "each pixel's surface point (`per-pixel`, needs depth) or from the object's centre "
        "(`centre`), and a point light's 1/d^2 from the same point. They are evaluated in "
        "NumPy float64 and in GLSL (`/gl-float`, `/gl-half`: coefficient storage).", "",
    ]
    for name, s in report["scenes"].items():
        rows = [r for r in report["configs"] if r["scene"] == name]
        lines += _scene_header(name, s, report)
        lines += ["", f"![error vs run time](error_vs_time_{name}.png)",
                  f"![error vs storage](error_vs_storage_{name}.png)",
                  f"![error histograms](histograms_{name}.png)", "",
                  "### Headline", "", *headline_table(report, name)]
        lines += ["", f"<details><summary>All {len(rows)} configurations "
                      f"({s['unavailable']} unavailable)</summary>", ""]
        lines += [*_config_table(rows), "", "</details>", ""]
    if report.get("extreme"):
        lines += _extreme_table(report["extreme"])
    return "\n".join(lines) + "\n"


def readme_block(report: dict, scene: str = "glossy-blob", prefix: str = "docs/report/") -> str:
    """The README's headline (between the ``README_START`` / ``README_END`` markers)."""
    if scene not in report["scenes"]:
        return ""
    s = report["scenes"][scene]
    b = s["bounds"]
    w, h = s["resolution"]
    return "\n".join([
        README_START,
        f"![{scene}: error vs run time]({prefix}error_vs_time_{scene}.png)", "",
        f"`{scene}` at {w}x{h}, tolerance {b['tolerance']:g} greylevels, 2D-safe spacing "
        f"{b['dq_2d']:.4g} (paper Eq. (3): {b['dq_paper']:.4g}); {report['options']['frames']} "
        f"random novel lights per row; GL on {report['machine']['gl_renderer'] or 'none'}.",
        "", *headline_table(report, scene), "",
        f"Generated by `rif bench report` ({'quick' if report['options']['quick'] else 'full'}"
        f" run); every configuration is in [{prefix}report.md]({prefix}report.md).",
        README_END])


def update_readme(path: str | os.PathLike, block: str) -> bool:
    """Replace the marked block of ``path`` with ``block``; False if the markers are absent."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    pattern = re.compile(re.escape(README_START) + ".*?" + re.escape(README_END), re.S)
    if not pattern.search(text):
        return False
    with atomic_path(path) as tmp:
        Path(tmp).write_text(pattern.sub(lambda _: block, text), encoding="utf-8")
    return True


# ----------------------------------------------------------------------------- plots


def _style(r: dict) -> tuple[str, str]:
    if r["family"] == "rif":
        return MARKERS[r["backend"]], SPACING_COLOURS.get(r["spacing"], "k")
    return MARKERS[r["family"]], BASELINE_COLOURS[r["family"]]


def _scatter(path: Path, rows: list[dict], x: str, xlabel: str, title: str, tolerance: float,
             scale: float = 1.0) -> None:
    """One panel per light kind: p99 error against ``x`` (log-log), one marker per
    configuration (shape: backend or baseline; colour: spacing; size: lights per frame),
    the panel's Pareto front as a step line and the tolerance as a dashed line."""
    plt = pyplot()
    kinds = [k for k in KIND_ORDER if any(r["kind"] == k for r in rows)]
    fig, axes = plt.subplots(1, len(kinds), figsize=(4.6 * len(kinds), 4.2), dpi=110,
                             squeeze=False)
    for ax, kind in zip(axes[0], kinds, strict=True):
        ok = [r for r in rows if r["kind"] == kind and r["status"] == "ok"
              and r.get("p99") is not None]
        for r in ok:
            marker, colour = _style(r)
            size = _marker_area(r["lights"])
            hollow = r["family"] != "rif" and r["backend"] == "gl"  # a baseline in GLSL
            ax.scatter(r[x] * scale, max(r["p99"], ERROR_FLOOR), marker=marker, s=size,
                       facecolors="none" if hollow else colour, edgecolors=colour, alpha=0.75,
                       linewidths=1.0 if hollow else 0.0)
        from app.bench.report import pareto_front

        by_id = {r["id"]: r for r in ok}
        ids = pareto_front(ok, x, "p99")
        if ids:
            px = [by_id[i][x] * scale for i in ids]
            py = [max(by_id[i]["p99"], ERROR_FLOOR) for i in ids]
            ax.step(px, py, where="post", color="k", lw=1, alpha=0.7)
        ax.axhline(tolerance, color="red", ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"{kind} lights", fontsize=9)
        ax.set_xlabel(xlabel)
        ax.grid(True, which="both", alpha=0.2)
    axes[0][0].set_ylabel("p99 error (greylevels)")
    _legend(axes[0][-1], tolerance)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)


def _marker_area(lights: int) -> float:
    """Scatter marker area (points^2) of a configuration with ``lights`` per frame."""
    return 14 + 10 * math.log2(lights)


def _legend(ax, tolerance: float) -> None:
    """The scatter's legend, right of ``ax`` (outside every panel: it never hides a point
    or the Pareto front)."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="", marker=MARKERS["numpy"], color="k", label="NumPy"),
               Line2D([], [], ls="", marker=MARKERS["gl"], color="k", label="GL"),
               Line2D([], [], ls="", marker=MARKERS["ptm"], color=BASELINE_COLOURS["ptm"],
                      label="PTM (1x)"),
               Line2D([], [], ls="", marker=MARKERS["hsh"], color=BASELINE_COLOURS["hsh"],
                      label="HSH (1x)"),
               Line2D([], [], ls="", marker=MARKERS["hsh"], mfc="none",
                      color=BASELINE_COLOURS["hsh"], label="baseline in GLSL")]
    handles += [Line2D([], [], ls="", marker="o", color=c, label=f"spacing {k}")
                for k, c in SPACING_COLOURS.items()]
    handles += [Line2D([], [], color="k", lw=1, label="Pareto front"),
                Line2D([], [], color="red", ls="--", lw=0.8, label=f"tolerance {tolerance:g}")]
    handles += [Line2D([], [], ls="", marker="o", color="grey", ms=math.sqrt(_marker_area(n)),
                       label=f"{n} light{'s' if n > 1 else ''} per frame") for n in (1, 4, 16)]
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0),
              borderaxespad=0.0, framealpha=0.9)


def plot_histograms(path: Path, rows: list[dict], edges: list[float], tolerance: float,
                    title: str) -> None:
    """Paper Fig. 10/11 style: pixel counts per greylevel of absolute error (log counts),
    on-plane one light at every spacing (NumPy float32), off-plane exact/auto and the
    per-pixel baselines at 1x. ``edges``: the bins' greylevel edges (the last bin open)."""
    plt = pyplot()
    want = [r for r in rows if r["status"] == "ok" and r["lights"] == 1 and r.get("histogram")
            and ((r["method"] == "numpy-float32" and r["kind"] == "on-plane")
                 or (r["method"] == "numpy-float32" and r["spacing"] == "1x"
                     and r["kind"] == "off-plane" and r["depth"] in ("exact", "auto"))
                 or (r["family"] != "rif" and r["kind"] == "on-plane"
                     and r["method"].endswith("per-pixel")))]
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    edges = np.asarray(edges, np.float64)
    centres = 0.5 * (edges[:-1] + edges[1:])
    for r in want:
        counts = np.asarray(r["histogram"], float)
        top = len(counts)
        label = (f"{r['spacing']} {r['method']} {r['kind']}"
                 + (f" depth {r['depth']}" if r["depth"] else "") + f" (max {r['max']:.1f})")
        ax.step(centres[:top], np.where(counts[:top] > 0, counts[:top], np.nan), where="mid",
                label=label, lw=1.2)
    ax.axvline(tolerance, color="red", ls="--", lw=1, label=f"tolerance {tolerance:g}")
    ax.set_yscale("log")
    ax.set_xlabel(f"absolute error (greylevels, bins of {edges[1] - edges[0]:g}; the last, "
                  f"{edges[-2]:g}+, open)")
    ax.set_ylabel("pixels (all frames)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)


# ----------------------------------------------------------------------------- writing




def finish(report: dict) -> dict:
    """Add the per-kind Pareto fronts to each scene's figures (in place); the report."""
    for name, s in report["scenes"].items():
        s["pareto_by_kind"] = _by_kind([r for r in report["configs"] if r["scene"] == name])
    return report


def write_report(report: dict, out: str | os.PathLike, readme: str | None = None) -> list[Path]:
    """Write ``report.json``, ``report.md`` and the plots under ``out``; optionally refresh
    the README's marked headline block. Returns the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    finish(report)
    written = []
    for name in report["scenes"]:
        rows = [r for r in report["configs"] if r["scene"] == name]
        w, h = report["scenes"][name]["resolution"]
        sub = f"{name}, {w}x{h}"
        p = out / f"error_vs_time_{name}.png"
        tol = report["options"]["tolerance"]
        _scatter(p, rows, "ms", "run time (ms per frame, median)", f"{sub}: error vs run time",
                 tol)
        written.append(p)
        p = out / f"error_vs_storage_{name}.png"
        _scatter(p, rows, "storage_bytes", "storage (MiB)", f"{sub}: error vs storage", tol,
                 scale=2.0**-20)
        written.append(p)
        p = out / f"histograms_{name}.png"
        plot_histograms(p, rows, report["histogram_edges"], report["options"]["tolerance"],
                        f"{sub}: error histograms ({report['options']['frames']} novel lights)")
        written.append(p)
    p = out / "report.json"
    with atomic_path(p) as tmp:
        Path(tmp).write_text(json.dumps(report, default=plain, separators=(",", ":")),
                             encoding="utf-8")
    written.append(p)
    p = out / "report.md"
    with atomic_path(p) as tmp:
        Path(tmp).write_text(markdown(report), encoding="utf-8")
    written.append(p)
    if readme is not None:
        prefix = os.path.relpath(out, Path(readme).resolve().parent).replace(os.sep, "/") + "/"
        update_readme(readme, readme_block(report, prefix=prefix))
    return written
