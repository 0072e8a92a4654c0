"""Light files beside a capture's images: RTI ``.lp``, CSV and JSON.

``.lp`` (what RTI tools write)::

    3
    img_000.jpg 0.1 -0.2 0.97
    img_001.jpg 0,3 0,1 0,95      # decimal commas occur
    ...

The first non-blank line is the count, then ``name x y z`` per light, LF or CRLF, dot
or comma decimals. Its frame is x right, y *up*, z *towards the camera*
(:func:`lp_to_world` maps it to the world frame). Names are relative to the ``.lp`` and
matched to files case-insensitively.

CSV: a header row with ``name,x,y,z`` and optionally ``exposure`` (relative exposure of
that image, e.g. shutter time x ISO / f-number^2) and ``intensity`` (the light's relative
intensity); comma-separated, dot decimals. JSON: ``{"frame": "world"|"lp", "lights":
[{"name": ..., "xyz": [x, y, z], "exposure": ..., "intensity": ...}, ...]}``. CSV and JSON
vectors are in the world frame unless the JSON says ``"frame": "lp"``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rif.errors import InputError

LIGHT_FILE_SUFFIXES = (".lp", ".csv", ".json")
FRAMES = ("world", "lp")


class LightFileError(InputError):
    """A light file that cannot be used; the message names the file, line and problem."""


@dataclass(frozen=True, eq=False)
class LightFile:
    """Parsed light file.

    ``names`` the image names as written; ``vectors`` float64 ``(N, 3)`` in the **world**
    frame (already mapped from the ``.lp`` frame); ``exposure`` and ``intensity`` float64
    ``(N,)`` or None when the file has no such column; ``path`` the light file.
    """

    path: Path
    names: tuple[str, ...]
    vectors: np.ndarray
    exposure: np.ndarray | None = None
    intensity: np.ndarray | None = None

    @property
    def count(self) -> int:
        return len(self.names)


def lp_to_world(v: np.ndarray) -> np.ndarray:
    """A vector of the ``.lp`` frame (x right, y up, z towards the camera) in the world
    frame (x right, y down, z away from the camera): ``(x, y, z) -> (x, -y, -z)``.

    The map is its own inverse, so it also takes world vectors to the ``.lp`` frame.
    ``v`` float ``(..., 3)``; returns float64 ``(..., 3)``.
    """
    out = np.array(v, dtype=np.float64, copy=True)
    out[..., 1:] *= -1.0
    return out


def read_decimal(text: str, where: str) -> float:
    """A finite number of a light file, decimal comma or point; ``where`` names the place."""
    try:
        x = float(text.replace(",", "."))
    except ValueError:
        raise LightFileError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(x):
        raise LightFileError(f"{where}: {text!r} is not a finite number")
    return x


def parse_lp(text: str, path: Path) -> LightFile:
    """Parse ``.lp`` text (count line, then ``name x y z``); vectors mapped to the world frame."""
    lines = [(k + 1, s.strip()) for k, s in enumerate(text.splitlines()) if s.strip()]
    if not lines:
        raise LightFileError(f"{path}: the light file is empty (expected a count, then 'name x y z' lines)")
    first_no, first = lines[0]
    try:
        count = int(first.split()[0])
    except ValueError:
        raise LightFileError(f"{path}:{first_no}: the first line must be the light count, not {first!r}") from None
    names, vectors = [], []
    for no, line in lines[1:]:
        parts = line.split()
        if len(parts) < 4:
            raise LightFileError(f"{path}:{no}: expected 'name x y z', not {line!r}")
        # a name may hold spaces: the last three fields are the vector
        name = " ".join(parts[:-3])
        vectors.append([read_decimal(t, f"{path}:{no}") for t in parts[-3:]])
        names.append(name)
    if count != len(names):
        raise LightFileError(f"{path}: the count line says {count} lights but {len(names)} follow")
    return _checked(path, names, lp_to_world(np.array(vectors, np.float64).reshape(-1, 3)))


def parse_csv(text: str, path: Path) -> LightFile:
    """Parse a CSV light file with a ``name,x,y,z[,exposure][,intensity]`` header (world frame)."""
    rows = [r for r in csv.reader(io.StringIO(text)) if any(c.strip() for c in r)]
    if not rows:
        raise LightFileError(f"{path}: the CSV light file is empty")
    header = [c.strip().lower() for c in rows[0]]
    missing = [k for k in ("name", "x", "y", "z") if k not in header]
    if missing:
        raise LightFileError(f"{path}:1: the header needs columns name,x,y,z (missing {','.join(missing)}), "
                             f"has {','.join(header)}")
    col = {k: header.index(k) for k in header}
    names, vectors, extra = [], [], {"exposure": [], "intensity": []}
    for no, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise LightFileError(f"{path}:{no}: {len(row)} fields, the header has {len(header)}")
        names.append(row[col["name"]].strip())
        vectors.append([read_decimal(row[col[k]].strip(), f"{path}:{no}") for k in "xyz"])
        for k, values in extra.items():
            if k in col:
                values.append(read_decimal(row[col[k]].strip(), f"{path}:{no}"))
    return _checked(path, names, np.array(vectors, np.float64).reshape(-1, 3),
                    *(np.array(extra[k]) if k in col else None for k in ("exposure", "intensity")))


def parse_json(text: str, path: Path) -> LightFile:
    """Parse a JSON light file ``{"frame": ..., "lights": [{"name", "xyz", ...}, ...]}``."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise LightFileError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(data, dict) or not isinstance(data.get("lights"), list):
        raise LightFileError(f'{path}: expected an object with a "lights" list')
    frame = data.get("frame", "world")
    if frame not in FRAMES:
        raise LightFileError(f'{path}: "frame" must be one of {FRAMES}, not {frame!r}')
    names, vectors = [], []
    extra: dict[str, list] = {"exposure": [], "intensity": []}
    for k, entry in enumerate(data["lights"]):
        where = f'{path}: lights[{k}]'
        if not isinstance(entry, dict) or not isinstance(entry.get("name"), str):
            raise LightFileError(f'{where} needs a "name" string')
        xyz = entry.get("xyz")
        if not (isinstance(xyz, list) and len(xyz) == 3):
            raise LightFileError(f'{where} needs "xyz": [x, y, z], not {xyz!r}')
        names.append(entry["name"])
        vectors.append([read_decimal(str(x), where) for x in xyz])
        for key, values in extra.items():
            if key in entry:
                values.append(read_decimal(str(entry[key]), f"{where}.{key}"))
    for key, values in extra.items():
        if values and len(values) != len(names):
            raise LightFileError(f'{path}: "{key}" is given for {len(values)} of {len(names)} lights; give all or none')
    v = np.array(vectors, np.float64).reshape(-1, 3)
    return _checked(path, names, lp_to_world(v) if frame == "lp" else v,
                    *(np.array(extra[k]) if extra[k] else None for k in ("exposure", "intensity")))


def _checked(path: Path, names: list[str], vectors: np.ndarray, exposure=None, intensity=None) -> LightFile:
    if not names:
        raise LightFileError(f"{path}: the light file lists no lights")
    seen: dict[str, str] = {}
    for name in names:
        key = name.lower()
        if not name:
            raise LightFileError(f"{path}: a light has an empty image name")
        if key in seen:
            raise LightFileError(f"{path}: image {name!r} is listed twice (names match case-insensitively)")
        seen[key] = name
    for what, a in (("exposure", exposure), ("intensity", intensity)):
        if a is not None and not np.all(a > 0):
            bad = float(a[~(a > 0)][0])
            raise LightFileError(f"{path}: every {what} must be > 0, not {bad}")
    return LightFile(path, tuple(names), vectors, exposure, intensity)


def read_light_file(path: str | os.PathLike) -> LightFile:
    """Read a ``.lp``, ``.csv`` or ``.json`` light file (by suffix)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in LIGHT_FILE_SUFFIXES:
        raise LightFileError(f"{path}: a light file must end in {', '.join(LIGHT_FILE_SUFFIXES)}, not {suffix!r}")
    if not path.is_file():
        raise LightFileError(f"{path}: no such light file")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        raise LightFileError(f"{path}: not a UTF-8 text file") from None
    parse = {".lp": parse_lp, ".csv": parse_csv, ".json": parse_json}[suffix]
    return parse(text, path)


def find_light_file(capture: str | os.PathLike) -> Path:
    """The light file of a capture: ``capture`` itself, or the one light file in a folder."""
    capture = Path(capture)
    if capture.is_file():
        return capture
    if not capture.is_dir():
        raise LightFileError(f"{capture}: no such capture folder or light file")
    found = sorted(p for p in capture.iterdir() if p.is_file() and p.suffix.lower() in LIGHT_FILE_SUFFIXES)
    if not found:
        raise LightFileError(f"{capture}: no light file (.lp, .csv or .json) in the folder")
    if len(found) > 1:
        raise LightFileError(f"{capture}: several light files ({', '.join(p.name for p in found)}); "
                             "name the one to use")
    return found[0]


def _find_case_insensitive(folder: Path, name: str, listings: dict) -> Path | None:
    """``folder / name`` matched component by component without regard to case."""
    here = folder
    for part in Path(name.replace("\\", "/")).parts:
        if part in (".", ""):
            continue
        if here not in listings:
            listings[here] = {p.name.lower(): p for p in here.iterdir()} if here.is_dir() else {}
        here = listings[here].get(part.lower())
        if here is None:
            return None
    return here if here.is_file() else None


def resolve_images(lights: LightFile) -> tuple[list[Path], list[str]]:
    """The image file of every light (case-insensitive, relative to the light file) and the
    names of image files in that folder that no light names (unused)."""
    from rif.capture.images import IMAGE_SUFFIXES

    folder = lights.path.parent
    listings: dict = {}
    paths = [_find_case_insensitive(folder, name, listings) for name in lights.names]
    missing = [n for n, p in zip(lights.names, paths, strict=True) if p is None]
    if missing:
        more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
        raise LightFileError(f"{lights.path}: {len(missing)} listed images are missing from {folder}: "
                             f"{', '.join(missing[:3])}{more}")
    used = set(paths)
    unused = sorted(p.name for p in folder.iterdir()
                    if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and p not in used)
    return paths, unused
