"""Regenerate the README's viewer screenshots: ``python -m app.viewer.screenshots --out DIR``.

Two scripted runs of ``rif view`` under a private Xvfb (or ``DISPLAY`` when set), in the
default window of the ``coin`` field (1140x640), whose scripts are also examples of
``--script``:

- the **tour** on ``coin`` (its own 41x41 grid, half precision): two coloured lights,
  one being dragged (``viewer-relit.png``); the light dragged through the panel's qr
  map to each corner of the light grid (``viewer-map-<corner>.png``); the view zoomed
  out to the whole grid and the light dragged through the image area to each corner
  (``viewer-image-<corner>.png``); zoom with nearest and smooth magnification and a
  pan (``viewer-zoom-nearest.png``, ``viewer-zoom-smooth.png``, ``viewer-pan.png``);
  a light wheeled and shift-dragged off the plane (z = -0.75), dragged, then nudged by
  the arrow keys until it leaves the image, with its edge marker
  (``viewer-edge-marker.png``);
- the **modes** on ``glossy-blob-diffuse`` sampled at 0.2 (coarser than its bound, so
  errors show), auto exposure on: every display mode with its legend
  (``viewer-mode-<mode>.png``).

Each drag's probe is checked against the grid corner it aimed at (through the image:
to float rounding; through the map: within one map pixel, as ImGui floors the pointer
to whole window units); a miss fails the run. Corners are named ``tl`` (q min, r min:
top left in the image), ``tr``, ``br``, ``bl``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

WINDOW = (1140, 640)  # rif view's default window for coin (160x120 at zoom 5 + panel)
MODES_SPACING = 0.2  # glossy-blob-diffuse's grid for the mode pictures: above its bound
IMAGE_ATOL = 1e-6  # scene units: a drag through the image lands on the corner (float rounding)
# ImGui floors the pointer to whole window units, so a drag in the map lands within one
# map pixel (1 / scale scene units) of its target.


def corners(grid) -> dict[str, tuple[float, float]]:
    (qa, qb), (ra, rb) = grid.q_range, grid.r_range
    return {"tl": (qa, ra), "tr": (qb, ra), "br": (qb, rb), "bl": (qa, rb)}


def _action(name: str, **args) -> dict:
    return {"type": "action", "name": name, "args": args}


def _shot(name: str) -> list[dict]:
    return [{"type": "wait", "frames": 3}, {"type": "screenshot", "name": name}]


def tour_steps(grid, rect: tuple[int, int, int, int]) -> list[dict]:
    """The coin tour's script (``rect``: the image rectangle of the default view)."""
    x, y, w, h = rect
    centre = [x + 0.5 * w, y + 0.5 * h]
    steps = [
        _action("set_light", index=0, colour=[1.0, 0.8, 0.55], intensity=0.8),
        _action("add_light", position=[1.0, -0.6, 0.0], colour=[0.5, 0.7, 1.0], intensity=0.6),
        _action("select_light", index=0),
        {"type": "drag", "from": centre, "to": [x + 0.3 * w, y + 0.35 * h], "steps": 8},
        {"type": "press", "button": 0, "x": x + 0.3 * w, "y": y + 0.35 * h},  # held
        *_shot("viewer-relit.png"), {"type": "release", "button": 0},
        _action("remove_light", index=1), _action("move_light", q=0.0, r=0.0),
    ]
    start = (0.0, 0.0)
    for name, corner in corners(grid).items():
        steps += [{"type": "drag", "space": "map", "from": list(start), "to": list(corner),
                   "steps": 6}, {"type": "probe", "label": f"map-{name}"},
                  *_shot(f"viewer-map-{name}.png")]
        start = corner
    steps += [_action("fit_grid"), {"type": "wait", "frames": 2}]
    for name, corner in corners(grid).items():
        steps += [{"type": "drag", "space": "plane", "from": list(start), "to": list(corner),
                   "steps": 6}, {"type": "probe", "label": f"image-{name}"},
                  *_shot(f"viewer-image-{name}.png")]
        start = corner
    steps += [
        _action("reset_view"), _action("move_light", q=0.15, r=-0.1),
        {"type": "scroll", "dy": 8, "x": centre[0], "y": centre[1], "mods": ["ctrl"]},
        *_shot("viewer-zoom-nearest.png"),
        _action("set_smooth", on=True), *_shot("viewer-zoom-smooth.png"),
        {"type": "drag", "button": 1, "from": centre, "to": [centre[0] + 220, centre[1] + 120],
         "steps": 6},
        {"type": "probe", "label": "panned"}, *_shot("viewer-pan.png"),
        _action("set_smooth", on=False), _action("reset_view"),
        # The case: five wheel notches and a shift-drag take the light to z = -0.75;
        # dragged towards the image's corner it leaves the image, and its edge marker shows.
        {"type": "scroll", "dy": 5, "x": centre[0], "y": centre[1]},
        {"type": "drag", "from": centre, "to": [centre[0], centre[1] - 50], "steps": 4,
         "mods": ["shift"]},
        {"type": "drag", "from": [centre[0], centre[1] - 50], "to": [x + 0.9 * w, y + 0.9 * h],
         "steps": 4},
        # keyboard nudges (one grid step each) take it out of the image: the edge marker
        *[{"type": "key", "key": key} for key in ("RIGHT", "DOWN") * 3],
        {"type": "probe", "label": "edge"}, *_shot("viewer-edge-marker.png"),
    ]
    return steps


def modes_steps() -> list[dict]:
    """The modes run's script: every display mode, the display tab showing its legend."""
    steps = [_action("move_light", q=0.55, r=-0.45), _action("auto_exposure"),
             _action("set_panel_tab", tab="display")]
    for mode in ("relit", "truth", "error", "coverage", "depth"):
        if mode == "coverage":  # a light whose queries leave the grid on part of the image
            steps += [_action("set_policy", policy="zero"),
                      _action("add_light", position=[3.0, 1.0, -0.9], intensity=0.5)]
        steps += [_action("set_mode", mode=mode), *_shot(f"viewer-mode-{mode}.png")]
    steps += [_action("set_panel_tab", tab="error"), _action("set_mode", mode="error"),
              *_shot("viewer-error-tab.png")]
    return steps


@contextlib.contextmanager
def _display():
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    from .xvfb import xvfb_display

    with xvfb_display() as display:
        yield display


def _view(field: Path, scene: str, steps: list[dict], work: Path, display: str) -> dict:
    script = work / "script.json"
    script.write_text(json.dumps({"steps": [*steps, {"type": "close"}]}, indent=1))
    cmd = [sys.executable, "-m", "app.cli", "view", str(field), "--scene", scene,
           "--script", str(script), "--screenshot-dir", str(work / "shots"),
           "--width", str(WINDOW[0]), "--height", str(WINDOW[1]), "--no-vsync", "--json"]
    out = subprocess.run(cmd, env=dict(os.environ, DISPLAY=display), check=True, timeout=900,
                         capture_output=True, text=True)
    return json.loads(out.stdout)


def check_corners(summary: dict, grid) -> list[str]:
    """Each corner drag's probe against its corner; returns the misses (empty: all hit)."""
    probes = {p["label"]: p["lights"][p["selected"]]["position"] for p in summary["probes"]}
    map_atol = 1.0 / summary["panel"]["map_frame"][2] + IMAGE_ATOL
    misses = []
    for how, atol in (("map", map_atol), ("image", IMAGE_ATOL)):
        for name, (q, r) in corners(grid).items():
            got = probes[f"{how}-{name}"]
            if max(abs(got[0] - q), abs(got[1] - r)) > atol:
                misses.append(f"{how} drag to {name} ({q:g}, {r:g}) reached ({got[0]:.6g}, "
                              f"{got[1]:.6g})")
    return misses


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m app.viewer.screenshots",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs/img", help="folder for the PNGs (docs/img)")
    args = parser.parse_args(argv)
    from rif.core.field import LightGrid
    from rif.io.fieldfile import write_field
    from rif.scenes.scene import load_scene
    from rif.scenes.truth import synthesize

    from .mapping import compute_layout

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    coin, blob = load_scene("coin"), load_scene("glossy-blob-diffuse")
    rect = compute_layout(WINDOW, WINDOW, (coin.camera.width, coin.camera.height)).image_rect
    with tempfile.TemporaryDirectory() as tmp, _display() as display:
        work = Path(tmp)
        write_field(work / "coin.exr", synthesize(coin), precision="half")
        grid = LightGrid.covering(blob.grid.q_range, blob.grid.r_range, MODES_SPACING)
        write_field(work / "blob.exr", synthesize(blob, grid=grid), precision="half")
        tour = _view(work / "coin.exr", "coin", tour_steps(coin.grid, rect), work, display)
        modes = _view(work / "blob.exr", "glossy-blob-diffuse", modes_steps(), work, display)
        for summary in (tour, modes):
            if summary["gl_errors"]:
                raise SystemExit(f"the viewer reported GL errors: {summary['first_gl_errors']}")
        for path in sorted((work / "shots").glob("viewer-*.png")):
            shutil.copyfile(path, out / path.name)
            print(f"wrote {out / path.name}")
    misses = check_corners(tour, coin.grid)
    if misses:
        raise SystemExit("corner drags missed: " + "; ".join(misses))
    return 0


if __name__ == "__main__":
    sys.exit(main())
