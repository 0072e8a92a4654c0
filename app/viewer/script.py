"""Scripted input: a JSON file of steps replayed frame by frame (``rif view --script``).

The file is ``{"steps": [...]}`` (or the bare list). Every step takes exactly one
frame, except ``wait`` (``frames`` frames), ``drag`` (``steps + 2``: press, moves,
release) and ``repeat`` (its steps, ``count`` times), so the frame a step runs in is
the sum of the frames before it. A step's events are delivered at the start of its
frame, before the panel is built; a ``screenshot`` is taken after its frame is drawn.

Steps (``x``, ``y`` are window coordinates, origin top left; ``button`` 0 is left)::

    {"type": "move", "x": 120, "y": 80}
    {"type": "press", "button": 0, "x": 120, "y": 80}        # x, y optional
    {"type": "release", "button": 0}
    {"type": "click", "x": 120, "y": 80}                      # press + release: 2 frames
    {"type": "drag", "from": [10, 10], "to": [90, 40], "steps": 10, "mods": ["shift"]}
    {"type": "drag", "space": "map", "from": [0, 0], "to": [2, -2]}  # qr points, in the map
    {"type": "drag", "space": "plane", "from": [0, 0], "to": [2, -2]}  # qr points, on the image
    {"type": "scroll", "dy": 1, "x": 120, "y": 80}            # dy > 0: wheel up; "mods"
    {"type": "key", "key": "DELETE", "mods": []}              # a glfw KEY_ name
    {"type": "action", "name": "set_mode", "args": {"mode": "error"}}
    {"type": "screenshot", "name": "relit.png"}               # under --screenshot-dir
    {"type": "probe", "label": "after-warmup"}                # RSS, GL errors, lights -> --json
    {"type": "resize", "width": 800, "height": 500}
    {"type": "iconify"}  {"type": "restore"}  {"type": "close"}
    {"type": "wait", "frames": 30}
    {"type": "repeat", "count": 100, "steps": [...]}

A drag's ``space`` says what ``from`` and ``to`` are: ``window`` (the default) window
coordinates; ``map`` qr points, where the panel's qr map draws them (last frame);
``plane`` qr points on the selected light's plane ``z = z_L`` where the camera sees
them in the image area. Either way the viewer receives ordinary pointer events at
those window coordinates (resolved when the step runs), so the drag goes through the
same input path as a person's.

Actions are the names in ``app.viewer.state.ACTIONS`` with their keyword arguments.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator
from pathlib import Path

from rif.errors import InputError

from .state import ACTIONS

MODIFIERS = ("shift", "ctrl", "alt", "super")
STEP_KEYS = {
    "move": {"x", "y"}, "press": {"button", "x", "y", "mods"},
    "release": {"button", "x", "y", "mods"}, "click": {"button", "x", "y", "mods"},
    "drag": {"from", "to", "steps", "button", "mods", "space"}, "scroll": {"dx", "dy", "x", "y", "mods"},
    "key": {"key", "mods"}, "action": {"name", "args"}, "screenshot": {"name"},
    "probe": {"label"}, "resize": {"width", "height"}, "iconify": set(), "restore": set(),
    "close": set(), "wait": {"frames"}, "repeat": {"count", "steps"},
}
REQUIRED = {"move": {"x", "y"}, "drag": {"from", "to"}, "key": {"key"}, "action": {"name"},
            "resize": {"width", "height"}, "wait": {"frames"}, "repeat": {"count", "steps"},
            "click": {"x", "y"}}
MAX_DEPTH = 8  # nested repeats
SPACES = ("window", "map", "plane")  # what a drag's from/to are


class ScriptError(InputError):
    """A script that cannot be replayed; the message names the step and what is wrong."""


def load_script(path: str | os.PathLike) -> list[dict]:
    """Read and check a script file; returns its steps."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScriptError(f"script {path} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScriptError(f"script {path} is not readable JSON: {exc}") from None
    steps = data.get("steps") if isinstance(data, dict) else data
    if not isinstance(steps, list):
        raise ScriptError(f"script {path} must be a list of steps or {{\"steps\": [...]}}")
    check_steps(steps, f"{path.name}")
    return steps


def check_steps(steps: list, where: str, depth: int = 0) -> None:
    """Check every step (recursively); raises ``ScriptError`` naming the first bad one."""
    if depth > MAX_DEPTH:
        raise ScriptError(f"{where}: repeats nest deeper than {MAX_DEPTH}")
    for n, step in enumerate(steps):
        at = f"{where} step {n}"
        if not isinstance(step, dict) or step.get("type") not in STEP_KEYS:
            raise ScriptError(f"{at}: needs \"type\" one of {', '.join(STEP_KEYS)}, not {step!r}")
        kind = step["type"]
        extra = set(step) - STEP_KEYS[kind] - {"type"}
        missing = REQUIRED.get(kind, set()) - set(step)
        if extra:
            raise ScriptError(f"{at} ({kind}): unknown keys {sorted(extra)}; it takes "
                              f"{sorted(STEP_KEYS[kind]) or 'no keys'}")
        if missing:
            raise ScriptError(f"{at} ({kind}): missing {sorted(missing)}")
        _check_values(step, at)
        if kind == "repeat":
            if not isinstance(step["steps"], list):
                raise ScriptError(f"{at}: repeat steps must be a list")
            check_steps(step["steps"], f"{at} repeat", depth + 1)


def _check_values(step: dict, at: str) -> None:
    kind = step["type"]
    for key in ("x", "y", "dx", "dy"):
        if key in step and not _finite(step[key]):
            raise ScriptError(f"{at}: {key} must be a finite number, not {step[key]!r}")
    for key in ("from", "to"):
        if key in step and not (isinstance(step[key], list) and len(step[key]) == 2
                                and all(_finite(v) for v in step[key])):
            raise ScriptError(f"{at}: {key} must be [x, y], not {step[key]!r}")
    for key, lo in (("steps", 1), ("frames", 0), ("count", 0), ("button", 0),
                    ("width", 1), ("height", 1)):
        if key in step and not (kind == "repeat" and key == "steps"):
            v = step[key]
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= lo):
                raise ScriptError(f"{at}: {key} must be an integer >= {lo}, not {v!r}")
    if step.get("space", "window") not in SPACES:
        raise ScriptError(f"{at}: space must be one of {SPACES}, not {step['space']!r}")
    bad = [m for m in step.get("mods", []) if m not in MODIFIERS]
    if bad:
        raise ScriptError(f"{at}: modifiers must be among {MODIFIERS}, not {bad}")
    if kind == "key" and key_code(step["key"]) is None:
        raise ScriptError(f"{at}: unknown key {step['key']!r}: use a glfw KEY_ name such as "
                          "DELETE, TAB, A, UP")
    if kind == "action":
        if step["name"] not in ACTIONS:
            raise ScriptError(f"{at}: unknown action {step['name']!r}; actions are "
                              f"{', '.join(ACTIONS)}")
        if not isinstance(step.get("args", {}), dict):
            raise ScriptError(f"{at}: action args must be an object")
    if kind == "screenshot" and "name" in step:
        name = step["name"]
        if not (isinstance(name, str) and name.endswith(".png") and Path(name).name == name):
            raise ScriptError(f"{at}: screenshot name must be a plain file name ending in "
                              f".png, not {name!r}")


def _finite(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def key_code(name: str) -> int | None:
    """The glfw key code of ``KEY_<name>``, or None."""
    import glfw

    code = getattr(glfw, f"KEY_{name}", None) if isinstance(name, str) else None
    return code if isinstance(code, int) and code >= 0 else None


def frames(steps: list[dict]) -> Iterator[list[tuple]]:
    """The events of each frame, one list per frame, lazily (repeats are not unrolled).

    Events: ``("move", x, y)``, ``("move_to", space, q, r)`` (a drag in qr), ``("button", b, pressed, mods)``,
    ``("scroll", dx, dy, mods)``, ``("key", code, pressed, mods)``, ``("action", name, args)``,
    ``("screenshot", name)``,
    ``("probe", label)``, ``("resize", w, h)``, ``("iconify",)``, ``("restore",)``,
    ``("close",)``.
    """
    for step in steps:
        yield from _step_frames(step)


def _step_frames(step: dict) -> Iterator[list[tuple]]:
    kind = step["type"]
    mods = tuple(step.get("mods", ()))
    at = [("move", step["x"], step["y"])] if "x" in step and "y" in step else []
    button = step.get("button", 0)
    if kind == "move":
        yield at
    elif kind in ("press", "release"):
        yield [*at, ("button", button, kind == "press", mods)]
    elif kind == "click":
        yield [*at, ("button", button, True, mods)]
        yield [("button", button, False, mods)]
    elif kind == "drag":
        (x0, y0), (x1, y1), n = step["from"], step["to"], step.get("steps", 10)
        space = step.get("space", "window")

        def move(x, y):
            return ("move", x, y) if space == "window" else ("move_to", space, x, y)

        yield [move(x0, y0), ("button", button, True, mods)]
        for k in range(1, n + 1):
            yield [move(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n)]
        yield [("button", button, False, mods)]
    elif kind == "scroll":
        yield [*at, ("scroll", step.get("dx", 0.0), step.get("dy", 0.0), mods)]
    elif kind == "key":
        code = key_code(step["key"])
        yield [("key", code, True, mods), ("key", code, False, mods)]
    elif kind == "action":
        yield [("action", step["name"], dict(step.get("args", {})))]
    elif kind == "screenshot":
        yield [("screenshot", step.get("name"))]
    elif kind == "probe":
        yield [("probe", step.get("label", ""))]
    elif kind == "resize":
        yield [("resize", step["width"], step["height"])]
    elif kind in ("iconify", "restore", "close"):
        yield [(kind,)]
    elif kind == "wait":
        for _ in range(step["frames"]):
            yield []
    elif kind == "repeat":
        for _ in range(step["count"]):
            yield from frames(step["steps"])


def takes_screenshots(steps: list[dict]) -> bool:
    """Whether any step (in any repeat) is a screenshot."""
    return any(s["type"] == "screenshot" or (s["type"] == "repeat" and s["count"] > 0
                                             and takes_screenshots(s["steps"])) for s in steps)
