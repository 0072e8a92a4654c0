"""Fuzzing scene files: every value of a small scene replaced, removed or mangled.

Each mutated TOML is rendered by `rif truth` in a forked child (tests/fuzz.py): it
must give an image of the scene's size (exit 0) or one line (exit 2), within the
memory margin and the timeout. Plus the known traps: strings inside `balls`, a
`.npy` of strings, an OBJ vertex with two coordinates, nothing visible.
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest
from PIL import Image

from tests.fuzz import Fuzzer, cases
from tests.helpers import fresh_rng

BASE = {
    "name": "fuzz", "i_max": 0.06, "channels": 1,
    "camera": {"width": 24, "height": 18, "fov_deg": 40.0, "position": [0.0, 0.0, -1.0]},
    "grid": {"q": [-1.0, 1.0], "r": [-1.0, 1.0], "spacing": 0.5},
    "materials": [{"name": "m", "color": [1.0, 1.0, 1.0], "brdf": {"model": "lambert", "rho": 0.25}},
                  {"name": "g", "color": [1.0, 1.0, 1.0], "brdf": {"model": "glossy"}}],
    "objects": [
        {"kind": "sphere", "material": "m", "center": [0.0, 0.0, 3.0], "radius": 1.0},
        {"kind": "blob", "material": "g", "threshold": 0.5,
         "balls": [[0.5, 0.0, 2.7, 0.4, 1.0], [0.9, 0.2, 2.6, 0.3, 0.9]]},
        {"kind": "plane", "material": "m", "center": [0.0, 0.0, 5.0], "normal": [0.0, 0.0, -1.0],
         "size": [4.0, 4.0]},
    ],
}
NASTY = ["", "text", True, 0, -1, 1, 2**63 - 1, -(2**63), 1e308, -1e308, 1e-320, math.inf, -math.inf,
         math.nan, 0.5, [], [1], [1.0, 2.0], [1.0, 2.0, 3.0, 4.0], ["a", "b", "c"], [[1.0]], {}, {"x": 1},
         [0.0, 0.0, 0.0], [1e300, 1e300, 1e300], 100000, 3, 179.5]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def to_toml(scene: dict) -> str:
    """A scene dict as TOML (tables, arrays of tables, inline values)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in scene.items() if not isinstance(v, dict | list)
             or (isinstance(v, list) and not (v and all(isinstance(x, dict) for x in v)))]
    for k, v in scene.items():
        if isinstance(v, dict):
            lines += [f"[{k}]", *(f"{kk} = {_toml_value(x)}" for kk, x in v.items())]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                lines += [f"[[{k}]]", *(f"{kk} = {_toml_value(x)}" for kk, x in item.items())]
    return "\n".join(lines) + "\n"


def _paths(node, prefix=()):
    """Every (path) to a value in the nested scene dict."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        yield (*prefix, k)
        yield from _paths(v, (*prefix, k))


def _mutate(scene: dict, path: tuple, value, remove: bool) -> dict:
    out = json.loads(json.dumps(scene))
    node = out
    for k in path[:-1]:
        node = node[k]
    if remove:
        node.pop(path[-1])
    else:
        node[path[-1]] = value
    return out


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz-scene")
    path = folder / "base.toml"
    path.write_text(to_toml(BASE))
    assert tomllib.loads(path.read_text()) == BASE  # the writer is faithful
    fuzzer = Fuzzer("scene")
    fuzzer.calibrate(["truth", str(path), "--light", "0,0", "-o", str(folder / "ref.png")])
    return {"folder": folder, "peak": fuzzer.reference_peak}


def _render(fz: Fuzzer, base: dict, name: str, text: str | bytes, must_fail: bool = False,
            size: tuple[int, int] | None = None) -> None:
    scene = base["folder"] / "scene.toml"
    scene.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = base["folder"] / "out.png"

    def check(res) -> str | None:
        got = np.asarray(Image.open(out))
        return None if size is None or got.shape[:2] == size else f"image {got.shape} for {size}"

    fz.run(name, ["truth", str(scene), "--light", "0,0", "-o", str(out)], outputs=(out,), check=check,
           must_fail=must_fail)


def test_every_value_replaced_removed_or_mangled(base):
    rng = fresh_rng("fuzz scene")
    fz = Fuzzer("scene values", reference_peak=base["peak"])
    paths = list(_paths(BASE))
    for k in range(cases(70)):
        path = paths[int(rng.integers(len(paths)))]
        remove = rng.random() < 0.15
        value = NASTY[int(rng.integers(len(NASTY)))]
        scene = _mutate(BASE, path, value, remove)
        cam = scene.get("camera") if isinstance(scene.get("camera"), dict) else {}
        size = (cam.get("height"), cam.get("width"))
        if k % 5 == 4:  # a few as mangled text: flipped or cut bytes
            text = bytearray(to_toml(scene).encode())
            for i in rng.integers(0, len(text), 3):
                text[i] ^= int(rng.integers(1, 256))
            _render(fz, base, f"{'/'.join(map(str, path))} mangled", bytes(text))
            continue
        _render(fz, base, f"{'/'.join(map(str, path))} {'removed' if remove else f'= {value!r}'}",
                to_toml(scene), size=size)
    fz.assert_clean()


def test_known_scene_traps(base, tmp_path):
    fz = Fuzzer("scene traps", reference_peak=base["peak"])
    far = _mutate(BASE, ("objects",), [BASE["objects"][0]], False)
    far["objects"][0]["center"] = [100.0, 0.0, 3.0]
    _render(fz, base, "nothing visible", to_toml(far), must_fail=True)
    balls = _mutate(BASE, ("objects", 1, "balls", 0, 2), "2.7", False)
    _render(fz, base, "a string inside balls", to_toml(balls), must_fail=True)
    np.save(tmp_path / "strings.npy", np.array([["a", "b"], ["c", "d"]]))
    relief = _mutate(BASE, ("objects",), [{"kind": "heightfield", "material": "m", "z_base": 3.0,
                                           "size": [2.0, 2.0], "file": str(tmp_path / "strings.npy")}], False)
    _render(fz, base, "a .npy of strings", to_toml(relief), must_fail=True)
    (tmp_path / "flat.obj").write_text("v 0 0 3\nv 1 0\nv 0 1 3\nf 1 2 3\n")
    (tmp_path / "back.obj").write_text("v -1 -1 3\nv -1 1 3\nv 1 -1 3\nf 1 3 2\n")
    for name, obj, fail in (("an OBJ vertex with 2 coordinates", "flat.obj", True),
                            ("a back-facing mesh", "back.obj", True)):
        mesh = _mutate(BASE, ("objects",), [{"kind": "mesh", "material": "m", "file": str(tmp_path / obj)}],
                       False)
        _render(fz, base, name, to_toml(mesh), must_fail=fail)
    big = _mutate(BASE, ("camera", "width"), 10**6, False)
    big["camera"]["height"] = 10**6
    _render(fz, base, "a 10^6 x 10^6 camera", to_toml(big), must_fail=True)
    fz.assert_clean()
