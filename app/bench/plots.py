"""PNG figures people would rather see than numbers: error maps and histograms.

matplotlib with the Agg backend only (no display needed); imported lazily so the
core never pays for it.
"""

from __future__ import annotations

import os

import numpy as np

from rif.io.atomic import atomic_path


def pyplot():
    """matplotlib's pyplot on the Agg backend (``rif[bench]``)."""
    from app.extras import require

    require("bench", "PNG plots")
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_error_map(path: str | os.PathLike, error: np.ndarray, tolerance: float,
                   mask: np.ndarray | None = None, title: str = "") -> None:
    """Greylevel error map ``(H, W)``; pixels over the tolerance are drawn in red."""
    plt = pyplot()
    err = np.where(mask, error, np.nan) if mask is not None else error
    fig, ax = plt.subplots(figsize=(5, 4), dpi=100)
    shown = ax.imshow(np.minimum(err, tolerance), cmap="viridis", vmin=0, vmax=tolerance)
    over = np.ma.masked_where(~(err > tolerance), np.ones_like(err))
    ax.imshow(over, cmap="autumn", vmin=0, vmax=1, alpha=0.9)
    fig.colorbar(shown, ax=ax, label=f"greylevels (red: > {tolerance:g})")
    ax.set_title(title or f"error, max {np.nanmax(err):.2f} greylevels", fontsize=9)
    ax.set_axis_off()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)


def save_histograms(path: str | os.PathLike, errors: dict[str, np.ndarray], tolerance: float,
                    title: str = "") -> None:
    """Error histograms (the paper's Fig. 10 d/e style): one curve per labelled set."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    top = max(float(np.max(v)) for v in errors.values()) if errors else 1.0
    edges = np.linspace(0, max(top, tolerance) * 1.05 + 1e-9, 80)
    for label, values in errors.items():
        ax.hist(values, bins=edges, histtype="step", log=True, label=f"{label} (max {np.max(values):.1f})")
    ax.axvline(tolerance, color="red", linestyle="--", label=f"tolerance {tolerance:g}")
    ax.set_xlabel("absolute error (greylevels)")
    ax.set_ylabel("pixels")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)
