"""Regenerate the README's viewer screenshots: ``python -m app.viewer.screenshots --out DIR``.

Synthesises the ``coin`` preset's field (RGB, its own light grid, half precision;
and a coarse grid for the error picture), then runs ``rif view`` under a private
Xvfb (or ``DISPLAY`` when set) with one script per picture and keeps the
screenshots: ``viewer-relit.png`` (two coloured lights, one being dragged),
``viewer-error.png`` (the error map against the ground truth with its histogram),
``viewer-offplane.png`` (a light wheeled off the plane and a directional light) and
``viewer-depth.png`` (the depth mode). The scripts are also examples of ``--script``.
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

WINDOW = (820, 700)
SCENE = "coin"
COARSE_SPACING = 0.5  # the error picture's grid: well above coin's bound, errors show


def _shots(rect: tuple[int, int, int, int]) -> dict[str, tuple[str, list[dict]]]:
    """Each picture's field (``fine`` or ``coarse``) and script."""
    x, y, w, h = rect

    def at(fu: float, fv: float) -> dict:  # a point of the image, as fractions
        return {"x": x + fu * w, "y": y + fv * h}

    def action(name: str, **args) -> dict:
        return {"type": "action", "name": name, "args": args}

    def shot(name: str) -> list[dict]:
        return [{"type": "wait", "frames": 3}, {"type": "screenshot", "name": name}]

    warm = action("set_light", index=0, colour=[1.0, 0.8, 0.55], intensity=0.8)
    cool = action("add_light", position=[1.0, -0.6, 0.0], colour=[0.5, 0.7, 1.0], intensity=0.6)
    srgb = action("set_srgb", on=True)
    grab, drop = at(0.5, 0.5), at(0.3, 0.35)
    return {
        "viewer-relit.png": ("fine", [
            srgb, warm, cool, action("select_light", index=0),
            {"type": "drag", "from": [grab["x"], grab["y"]], "to": [drop["x"], drop["y"]],
             "steps": 8},
            {"type": "press", "button": 0, **drop},  # held: the frame shows a drag
            *shot("viewer-relit.png"), {"type": "release", "button": 0}]),
        "viewer-error.png": ("coarse", [
            action("move_light", q=0.25, r=-0.25), action("set_tolerance", greylevels=8.0),
            action("set_mode", mode="error"), *shot("viewer-error.png")]),
        "viewer-offplane.png": ("fine", [
            srgb, warm, {"type": "scroll", "dy": 8, **at(0.5, 0.5)},
            action("add_light", kind="directional", direction=[0.5, -0.3, -1],
                   colour=[0.6, 0.75, 1.0], intensity=0.08),
            *shot("viewer-offplane.png")]),
        "viewer-depth.png": ("fine", [action("set_mode", mode="depth"),
                                      *shot("viewer-depth.png")]),
    }


@contextlib.contextmanager
def _display():
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    from .xvfb import xvfb_display

    with xvfb_display() as display:
        yield display


def _view(field: Path, steps: list[dict], work: Path, display: str) -> None:
    script = work / "script.json"
    script.write_text(json.dumps({"steps": [*steps, {"type": "close"}]}, indent=1))
    cmd = [sys.executable, "-m", "app.cli", "view", str(field), "--scene", SCENE,
           "--script", str(script), "--screenshot-dir", str(work / "shots"),
           "--width", str(WINDOW[0]), "--height", str(WINDOW[1]), "--no-vsync"]
    subprocess.run(cmd, env=dict(os.environ, DISPLAY=display), check=True, timeout=600)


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
    scene = load_scene(SCENE)
    rect = compute_layout(WINDOW, WINDOW, (scene.camera.width, scene.camera.height)).image_rect
    with tempfile.TemporaryDirectory() as tmp, _display() as display:
        work = Path(tmp)
        fields = {"fine": work / "fine.exr", "coarse": work / "coarse.exr"}
        write_field(fields["fine"], synthesize(scene, progress=False), precision="half")
        coarse = LightGrid.covering(scene.grid.q_range, scene.grid.r_range, COARSE_SPACING)
        write_field(fields["coarse"], synthesize(scene, grid=coarse, progress=False))
        for name, (which, steps) in _shots(rect).items():
            _view(fields[which], steps, work, display)
            shutil.copyfile(work / "shots" / name, out / name)
            print(f"wrote {out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
