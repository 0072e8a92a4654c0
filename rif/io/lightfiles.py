"""Light lists from files: RTI ``.lp``, ``.csv`` and ``.json``.

Every reader checks every line before returning, so a caller that writes one image per
light can refuse a bad file before writing anything. Errors name the file and line.

``.lp`` (RTIBuilder / relight light positions): the first line is the count, then one
line per image ``name x y z``. Their frame is x right, y *up*, z *towards the camera*,
so ``(x, y, z)`` there is ``(x, -y, -z)`` here. The vectors are taken as directions from
the object (normalised: some tools write positions); each becomes a directional light
of irradiance ``intensity``. Decimal commas (``0,25``) are accepted.

``.csv``: one light per row ``kind,x,y,z[,I]`` or ``kind,x,y,z,R,G,B``, ``kind`` being
``point`` (position ``q, r, z`` in rif's world frame) or ``directional`` (direction towards
the light, ``z < 0``). Blank lines, ``#`` comments and a header row starting with
``kind`` are skipped.

``.json``: a list of objects ``{"point": [q, r, z]}`` or ``{"directional": [x, y, z]}``,
each with an optional ``"intensity"`` (a number or ``[R, G, B]``).
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np

from rif.capture import lightfile as capture_lightfile
from rif.core.lights import DirectionalLight, Light, LightError, PointLight

SUFFIXES = (".lp", ".csv", ".json")


class LightFileError(LightError):
    """A light file that cannot be read; the message names the file and line."""


def _number(text: str, where: str) -> float:
    """The capture light files' number grammar (``rif.capture.lightfile.read_decimal``)."""
    try:
        return capture_lightfile.read_decimal(text, where)
    except capture_lightfile.LightFileError as exc:
        raise LightFileError(str(exc)) from None


def _make(kind: str, coords: list[float], intensity, where: str) -> Light:
    try:
        if kind == "point":
            return PointLight(tuple(coords), intensity)
        if kind == "directional":
            return DirectionalLight(tuple(coords), intensity)
    except LightError as exc:
        raise LightFileError(f"{where}: {exc}") from None
    raise LightFileError(f"{where}: light kind must be 'point' or 'directional', not {kind!r}")


def read_lp(path: Path, intensity: float = 1.0) -> list[Light]:
    """An RTI ``.lp`` file as directional lights (parsed by ``rif.capture.lightfile``,
    the capture importer's reader; see the module notes)."""
    from rif.capture.lightfile import parse_lp

    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        raise LightFileError(f"{path}: not a UTF-8 text file") from None
    parsed = parse_lp(text, path)
    lights = []
    for n, (name, v) in enumerate(zip(parsed.names, parsed.vectors, strict=True), start=1):
        where = f"{path}: light {n} ({name})"
        norm = float(np.linalg.norm(v))
        if not norm > 0:
            raise LightFileError(f"{where}: the light vector must be non-zero")
        lights.append(_make("directional", list(v / norm), intensity, where))
    return lights


def read_csv(path: Path) -> list[Light]:
    """A ``.csv`` light list (see the module notes)."""
    lights = []
    with open(path, newline="") as f:
        for n, row in enumerate(csv.reader(f), start=1):
            cells = [c.strip() for c in row]
            if not any(cells) or cells[0].startswith("#") or cells[0].lower() == "kind":
                continue
            where = f"{path}:{n}"
            if len(cells) not in (4, 5, 7):
                raise LightFileError(f"{where}: expected kind,x,y,z[,I] or kind,x,y,z,R,G,B, "
                                     f"got {len(cells)} cells")
            values = [_number(c, where) for c in cells[1:]]
            power = values[3:] or [1.0]
            lights.append(_make(cells[0].lower(), values[:3], power, where))
    return lights


def read_json(path: Path) -> list[Light]:
    """A ``.json`` light list (see the module notes)."""
    try:
        items = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise LightFileError(f"{path}: not JSON ({exc})") from None
    if not isinstance(items, list):
        raise LightFileError(f"{path}: expected a list of lights, not {type(items).__name__}")
    lights = []
    for n, item in enumerate(items):
        where = f"{path}: light {n}"
        kinds = [k for k in ("point", "directional") if isinstance(item, dict) and k in item]
        if len(kinds) != 1:
            raise LightFileError(f"{where}: needs exactly one of 'point' or 'directional'")
        coords = item[kinds[0]]
        if not (isinstance(coords, list) and len(coords) == 3):
            raise LightFileError(f"{where}: {kinds[0]} must be a list of 3 numbers")
        try:
            lights.append(_make(kinds[0], [float(x) for x in coords],
                                item.get("intensity", 1.0), where))
        except (TypeError, ValueError) as exc:
            if isinstance(exc, LightFileError):
                raise
            raise LightFileError(f"{where}: {exc}") from None
    return lights


def read_lights(path: str | os.PathLike) -> list[Light]:
    """Lights from a ``.lp``, ``.csv`` or ``.json`` file; at least one."""
    path = Path(path)
    if not path.is_file():
        raise LightFileError(f"{path}: no such light file")
    suffix = path.suffix.lower()
    readers = {".lp": read_lp, ".csv": read_csv, ".json": read_json}
    if suffix not in readers:
        raise LightFileError(f"{path}: light files end in {', '.join(SUFFIXES)}, not {suffix!r}")
    lights = readers[suffix](path)
    if not lights:
        raise LightFileError(f"{path}: no lights in the file")
    return lights
