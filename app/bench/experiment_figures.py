"""PNG figures of ``app.bench.experiments`` (the paper's Figs. 4, 10 and 11, reproduced).

matplotlib with the Agg backend (through ``app.bench.plots``), imported lazily; every writer
returns the list of files it wrote. Histograms use ``app.bench.plots.save_histograms``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rif.io.atomic import atomic_path
from app.bench.plots import pyplot, save_histograms

DPI = 90  # small PNGs (each well under 200 KB)
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple")


def _save(fig, path: Path) -> str:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight", dpi=DPI)
    pyplot().close(fig)
    return str(path)


def _folder(out: Path) -> Path:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def onplane_figures(out: Path, result: dict, errors: dict, images: dict,
                    cov: np.ndarray) -> list[str]:
    """``onplane-hist-paper.png``, ``onplane-hist-2d.png`` (Fig. 10 d/e: error histograms
    over every covered pixel and light) and ``onplane-images.png`` (Fig. 10 a/c: truth,
    relit and error under the worst light of each mode's coarsest field)."""
    out = _folder(out)
    tol = result["tolerance"]
    written = []
    names = {"paper": "Eq. (3), 1D bound", "2d": "2D-safe bound"}
    for mode in names:
        recs = [r for r in result["fields"] if r["mode"] == mode]
        if not recs:
            continue
        curves = {f"{r['factor']:g}x {names[mode]}: dq {r['spacing']:.4g}":
                  errors[(mode, r["factor"])].ravel() for r in recs}
        path = out / f"onplane-hist-{mode}.png"
        save_histograms(path, curves, tol, title=f"{result['scene']}: {len(result['lights'])} "
                        f"random on-plane lights per field (cf. Fig. 10 d/e)")
        written.append(str(path))
    plt = pyplot()
    modes = [m for m in names if any(r["mode"] == m for r in result["fields"])]
    fig, axes = plt.subplots(len(modes), 3, figsize=(9.5, 2.6 * len(modes)), squeeze=False)
    i_max = result["bounds"]["i_max"]
    for row, mode in zip(axes, modes, strict=True):
        f = max(r["factor"] for r in result["fields"] if r["mode"] == mode)
        relit, truth = images[(mode, f)]
        err = np.abs(relit - truth).max(axis=-1) * 255 / i_max
        for ax, im, title in ((row[0], truth, "truth"), (row[1], relit, f"relit, {f:g}x")):
            ax.imshow(np.clip(im[..., 0] / i_max, 0, 1), cmap="gray", vmin=0, vmax=1)
            ax.set_title(f"{names[mode]}: {title}", fontsize=8)
        shown = row[2].imshow(np.where(cov, err, np.nan), cmap="magma", vmin=0,
                              vmax=max(tol, float(np.nanmax(err))))
        row[2].set_title(f"|error|, max {err[cov].max():.1f} greylevels", fontsize=8)
        fig.colorbar(shown, ax=row[2], fraction=0.046)
        for ax in row:
            ax.set_axis_off()
    written.append(_save(fig, out / "onplane-images.png"))
    return written


def fig4_figures(out: Path, result: dict, prefix: str = "fig4") -> list[str]:
    """``<prefix>-map.png`` (Fig. 4a: max error over light positions (q, z), dark = high, for
    the first and last assumed depths) and ``<prefix>-curves.png`` (Fig. 4b: error against
    the light's z at the centre and the right end, every assumed depth); the continuous
    relight (exact ``E(q*)``: the off-plane error alone)."""
    out = _folder(out)
    plt = pyplot()
    q, z, zs = np.array(result["q"]), np.array(result["z"]), result["z_star"]
    shown = [result["assumed"][0], result["assumed"][-1]]
    fig, axes = plt.subplots(1, len(shown), figsize=(4.8 * len(shown), 3.6), squeeze=False,
                             layout="constrained")
    for ax, a in zip(axes[0], shown, strict=True):
        m = np.array(a["map_continuous"])
        im = ax.imshow(m, cmap="gray_r", aspect="auto", origin="upper",
                       extent=(q[0], q[-1], z[-1], z[0]))
        ax.axhline(-zs / 2, color="tab:red", lw=0.8, ls="--", label="-z*/2")
        ax.plot([0], [result["camera_z"]], "v", color="tab:blue", ms=5, label="camera")
        ax.set_xlabel("light q")
        ax.set_ylabel("light z")
        ax.set_title(f"plane at z*={zs:g} assumed at {a['assumed_z']:g}: max {m.max():.1f}",
                     fontsize=8)
        ax.legend(fontsize=7, loc="lower right")
        fig.colorbar(im, ax=ax, label="max error (greylevels)")
    written = [_save(fig, out / f"{prefix}-map.png")]
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 3.4), sharey=True, layout="constrained")
    for ax, where, key in ((axes[0], "centre", "q_centre"), (axes[1], "right end", "q_right")):
        col = int(np.argmin(np.abs(q - result[key])))
        for a in result["assumed"]:
            m = np.array(a["map_continuous"])[:, col]
            top = max(float(m.max()), 1e-12)
            pk = a["peak_centre_continuous" if key == "q_centre" else "peak_right_continuous"]
            ax.plot(z, m / top, label=f"assumed {a['assumed_z']:g}: max {top:.1f} at "
                    f"z={pk['z_refined']:.2f}")
        ax.axvline(-zs / 2, color="tab:red", lw=0.8, ls="--")
        ax.set_xlabel("light z")
        ax.set_title(f"{where} (q = {result[key]:g}), error / its max", fontsize=8)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("max error, normalised")
    written.append(_save(fig, out / f"{prefix}-curves.png"))
    return written


def _hist(ax, curves: dict, tol: float, title: str) -> None:
    top = max(float(np.max(v)) for v in curves.values())
    edges = np.linspace(0, max(top, tol) * 1.05 + 1e-9, 70)
    for label, v in curves.items():
        ax.hist(v, bins=edges, histtype="step", log=True, label=f"{label} (max {np.max(v):.1f})")
    ax.axvline(tol, color="red", ls="--", lw=0.8, label=f"tolerance {tol:g}")
    ax.set_xlabel("absolute error (greylevels)")
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=6)


def fig11_figures(out: Path, result: dict, hists: dict, scan: dict) -> list[str]:
    """``fig11-hist.png`` (Fig. 11 d/e: field-relight histograms at ``-z_min/2``, light on
    the axis and at the worst lateral position), ``fig11-sweep.png`` (max error against
    the light's z, with the paper's points) and ``fig11-scan.png`` (max error over the
    light's lateral position at ``-z_min/2``, continuous relight)."""
    out = _folder(out)
    plt = pyplot()
    tol, cols = result["tolerance"], result["columns"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4), sharey=True, layout="constrained")
    for ax, name in zip(axes, cols, strict=True):
        curves = {f"{f:.3g}x modified, {'+' if s > 0 else '-'}": v
                  for (f, s), v in sorted(hists[name].items(), key=lambda x: (x[0][0], -x[0][1]))
                  if f >= 1}
        q, r = cols[name]["light_qr"]
        _hist(ax, curves, tol, f"light ({q:.3g}, {r:.3g}, {result['light_z_half']:.4g}), "
              "field relight")
    axes[0].set_ylabel("pixels")
    written = [_save(fig, out / "fig11-hist.png")]
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.4), sharey=True, layout="constrained")
    for row, name in zip(axes, cols, strict=True):
        rows = cols[name]["rows"]
        z = np.array([x["z"] for x in rows])
        for ax, kind in zip(row, ("continuous", "field"), strict=True):
            for f, color in zip([f for f in result["factors"] if f >= 1], COLORS, strict=False):
                for s, ls in ((1, "-"), (-1, "--")):
                    y = [next(c for c in x["cases"] if c["factor"] == f and c["sign"] == s)
                         [f"{kind}_max"] for x in rows]
                    ax.plot(z, y, ls, color=color,
                            label=f"{f:.3g}x modified, {'+' if s > 0 else '-'}")
            if kind == "field":
                ax.plot(z, [x["floor_max"] for x in rows], ":", color="grey",
                        label="exact depth (interpolation only)")
            p = result["paper"]
            ax.plot(p["sweep_z"] + [p["light_z"]], p["sweep_error"] + [p["max_error_2x"]],
                    "ko", ms=4, label="paper (2x modified)")
            ax.axhline(tol, color="red", lw=0.8)
            ax.axvline(result["light_z_half"], color="tab:red", lw=0.8, ls=":")
            q, r = cols[name]["light_qr"]
            ax.set_title(f"{kind} relight, light at ({q:.3g}, {r:.3g}, z)", fontsize=8)
            ax.set_xlabel("light z")
            ax.legend(fontsize=6)
        row[0].set_ylabel("max error (greylevels)")
    written.append(_save(fig, out / "fig11-sweep.png"))
    sc = result["scan"]
    fs = [f for f in sorted(scan) if f >= 1]
    fig, axes = plt.subplots(1, len(fs), figsize=(4.6 * len(fs), 3.6), squeeze=False,
                             layout="constrained")
    for ax, f in zip(axes[0], fs, strict=True):
        im = ax.imshow(scan[f], cmap="gray_r", origin="upper",
                       extent=(sc["q"][0], sc["q"][-1], sc["r"][-1], sc["r"][0]))
        ax.set_title(f"depth error {f:.3g}x modified: max {scan[f].max():.1f}", fontsize=8)
        ax.set_xlabel("light q")
        ax.set_ylabel("light r")
        fig.colorbar(im, ax=ax, label="max error (greylevels)")
    written.append(_save(fig, out / "fig11-scan.png"))
    return written
