"""The field file: one single-part OpenEXR file holds a whole field.

Layout (version 1):

- one layer per light sample, channels ``L{j:04d}_{i:04d}.{R,G,B}`` (or ``.Y``), the
  image under the light at ``(q0 + i*dq, r0 + j*dr, 0)``, linear exposure, stored as
  HALF or FLOAT (``precision``);
- optional ``Z`` (FLOAT): distance from the camera centre along each pixel's ray,
  ``inf`` where nothing is seen; optional ``mask`` (UINT, 1 = covered);
- header attributes (all prefixed ``rif.``), which fully describe the field:
  ``format`` ("rif-field"), ``version`` (1), ``gridOrigin`` V2d (q0, r0),
  ``gridSpacing`` V2d (dq, dr), ``gridSize`` V2i (nq, nr), ``qrPlane`` (the declared
  plane, "z=0; q=x; r=y"), ``K`` M33d, ``R`` M33d (camera to world), ``C`` V3d,
  ``imax`` V2d (I_max, 0), ``units``, ``channels`` (e.g. "R,G,B"), ``precision``
  ("half"|"float"), ``halfScaleLog2`` (int: stored = true * 2**-s, so that samples
  beyond half range never become inf), ``lightKind`` ("point" or "directional"), ``meta`` (JSON).
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np
import OpenEXR

from rif.core.field import CHANNELS_BY_COUNT, LIGHT_KINDS, MAX_AXIS_SAMPLES, Camera, Field, FieldError, LightGrid
from rif.errors import InputError
from rif.io.atomic import atomic_path
from rif.io.exr import PIXEL_BYTES, ExrError, quiet, scan
from rif.limits import check_bytes

FORMAT = "rif-field"
VERSION = 1
QR_PLANE = "z=0; q=x; r=y"
UNITS = "exposure E = rho*(N.L)/d^2*I with c1=1, sample lights I=1 W/sr; lengths in scene units"
HALF_MAX = 65504.0
# Largest magnitude we let half storage hold before scaling by a power of two; the
# margin keeps rounding up to the next half value from reaching inf.
HALF_SAFE = 32768.0
PRECISIONS = ("half", "float")
_LAYER = re.compile(r"^L(\d{4})_(\d{4})\.([A-Z])$")


class FieldFileError(InputError):
    """A field file that cannot be read or written; the message names the problem."""


def _layer(j: int, i: int, channel: str) -> str:
    return f"L{j:04d}_{i:04d}.{channel}"


def half_scale_log2(samples: np.ndarray) -> int:
    """The power-of-two exponent ``s`` so that ``samples * 2**-s`` fits half safely."""
    peak = float(np.max(np.abs(samples))) if samples.size else 0.0
    if peak <= HALF_SAFE:
        return 0
    return math.ceil(math.log2(peak / HALF_SAFE))


def write_field(path: str | os.PathLike, field: Field, *, precision: str = "float") -> None:
    """Write ``field`` to ``path`` atomically (the old file survives any failure)."""
    if precision not in PRECISIONS:
        raise FieldFileError(f"precision must be one of {PRECISIONS}, not {precision!r}")
    samples = field.samples
    if not np.all(np.isfinite(samples)):
        raise FieldFileError("field samples hold NaN or Inf; refusing to write them")
    scale = half_scale_log2(samples) if precision == "half" else 0
    store = np.float16 if precision == "half" else np.float32
    nr, nq, _, _, c = samples.shape
    names = CHANNELS_BY_COUNT[c]
    channels = {}
    for j in range(nr):
        for i in range(nq):
            image = samples[j, i] * np.float32(2.0**-scale) if scale else samples[j, i]
            for k, name in enumerate(names):  # no copy where the sample is already the stored plane
                channels[_layer(j, i, name)] = np.ascontiguousarray(image[..., k]).astype(store, copy=False)
    if field.depth is not None:
        channels["Z"] = np.ascontiguousarray(field.depth, dtype=np.float32)
    if field.mask is not None:
        channels["mask"] = np.ascontiguousarray(field.mask, dtype=np.uint32)
    g, cam = field.grid, field.camera
    header = {
        "compression": OpenEXR.ZIP_COMPRESSION,
        "type": OpenEXR.scanlineimage,
        "rif.format": FORMAT,
        "rif.version": VERSION,
        "rif.gridOrigin": np.array([g.q0, g.r0], np.float64),
        "rif.gridSpacing": np.array([g.dq, g.dr], np.float64),
        "rif.gridSize": np.array([g.nq, g.nr], np.int32),
        "rif.qrPlane": QR_PLANE,
        "rif.K": cam.K,
        "rif.R": cam.R,
        "rif.C": cam.C,
        "rif.imax": np.array([field.i_max, 0.0], np.float64),
        "rif.units": UNITS,
        "rif.channels": ",".join(names),
        "rif.precision": precision,
        "rif.halfScaleLog2": int(scale),
        "rif.lightKind": field.light_kind,
        "rif.meta": json.dumps(field.meta, sort_keys=True, default=str),
    }
    with atomic_path(path) as tmp, quiet(), OpenEXR.File(header, channels) as exr:
        exr.write(str(tmp))


# Ranges of the header's numbers; beyond them the field's arithmetic overflows.
MAX_COORDINATE = 1e6  # grid origin (scene units)
SPACING_RANGE = (1e-9, 1e6)  # grid spacing (scene units)
MAX_GRID_AXIS = MAX_AXIS_SAMPLES  # channel names hold four digits per axis
MAX_IMAX = float(np.finfo(np.float32).max)  # samples (and so I_max) are float32 exposures
MAX_SCALE_LOG2 = 113  # float32's largest value is below 2**128 = 32768 * 2**113
MAX_META_BYTES = 1 << 20
_META_DEPTH = 32  # JSON nesting rif's own metadata never comes near
_EXR_TYPES = {"half": 1, "float": 2}  # sample channels' EXR pixel type per precision
_DEPTH_TYPE, _MASK_TYPE = 2, 0  # Z is FLOAT, mask is UINT


def _fail(path: Path, what: str) -> FieldFileError:
    return FieldFileError(f"{path}: {what}")


def _attr(header: dict, name: str, path: Path, kind: type, shape: tuple | None = None,
          dtype: str | None = None, default=None):
    """Header attribute ``rif.{name}`` of Python type ``kind`` (an ndarray of ``shape``,
    finite, of numpy kind ``dtype`` 'f' or 'i'); ``default`` when it may be absent."""
    key = f"rif.{name}"
    if key not in header:
        if default is not None:
            return default
        raise _fail(path, f"missing header attribute {key!r} (is it a rif field file? `rif synth` writes one)")
    value = header[key]
    ok = isinstance(value, kind) and not isinstance(value, bool)
    if ok and shape is not None:
        ok = value.shape == shape and value.dtype.kind == dtype and bool(np.all(np.isfinite(value)))
    if not ok:
        want = f"{dtype}{list(shape)}" if shape is not None else kind.__name__
        shown = value if not isinstance(value, str) else value[:60]
        raise _fail(path, f"header attribute {key!r} must be {_KIND_NAMES.get(want, want)}, not {shown!r}")
    return value


_KIND_NAMES = {"f[2]": "2 finite floats", "i[2]": "2 integers", "f[3, 3]": "a finite 3x3 matrix",
               "f[3]": "3 finite floats", "int": "an integer", "str": "a string"}


def _in_range(path: Path, key: str, value: float, lo: float, hi: float) -> None:
    if not lo <= value <= hi:
        raise _fail(path, f"header attribute 'rif.{key}' must be in [{lo:g}, {hi:g}], not {value!r}")


def _json_constant(name: str) -> float:
    """JSON's non-standard constants: ``Infinity`` is written for open depth ranges, ``NaN`` never."""
    if name == "NaN":
        raise ValueError("NaN is not allowed")
    return float(name.replace("Infinity", "inf"))


def _meta(header: dict, path: Path) -> dict:
    text = _attr(header, "meta", path, str)
    if len(text) > MAX_META_BYTES:
        raise _fail(path, f"header attribute 'rif.meta' is {len(text)} characters (at most {MAX_META_BYTES})")
    depth = 0
    for ch in text:  # refuse deep nesting before json recurses into it
        depth += (ch in "[{") - (ch in "]}")
        if depth > _META_DEPTH:
            raise _fail(path, f"header attribute 'rif.meta' nests deeper than {_META_DEPTH} levels")
    try:
        meta = json.loads(text, parse_constant=_json_constant)
    except (ValueError, RecursionError) as exc:
        raise _fail(path, f"header attribute 'rif.meta' is not plain JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise _fail(path, f"header attribute 'rif.meta' must be a JSON object, not {type(meta).__name__}")
    for key in ("source", "scene"):
        if meta.get(key) is not None and not isinstance(meta[key], str):
            raise _fail(path, f"rif.meta {key!r} must be a string, not {meta[key]!r}")
    z = meta.get("z_range")
    if z is not None:
        ok = isinstance(z, list) and len(z) == 2 and all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in z)
        if not (ok and 0 < z[0] < z[1] and math.isfinite(z[0])):
            raise _fail(path, f"rif.meta 'z_range' must be [zmin, zmax] with 0 < zmin < zmax, not {z!r}")
    return meta


def read_header(path: str | os.PathLike, verify: bool = False) -> tuple[dict, dict]:
    """The validated description of a field file and its raw header, without pixels.

    The file's structure is checked first (:func:`rif.io.exr.scan`: the chunk offset
    table and chunk leaders against the file size; with ``verify`` every chunk's data),
    then every ``rif.*`` attribute's type and range, then the declared grid and image
    against the channels the file really has. Nothing the header declares is
    allocated before it is checked; every problem is one FieldFileError line.
    """
    path = Path(path)
    if not path.is_file():
        raise _fail(path, "no such field file")
    try:
        layout = scan(path, verify=verify)
    except ExrError as exc:
        raise FieldFileError(str(exc)) from None
    try:
        with quiet(), OpenEXR.File(str(path), header_only=True) as exr:
            header = dict(exr.header())  # the binding clears its dict on close
    except Exception as exc:
        raise _fail(path, f"not a readable OpenEXR file ({' '.join(str(exc).split())})") from None
    info = _describe(header, path)
    _check_channels(info, layout, path)
    return info, header


def _grid(header: dict, path: Path) -> LightGrid:
    origin = _attr(header, "gridOrigin", path, np.ndarray, (2,), "f")
    spacing = _attr(header, "gridSpacing", path, np.ndarray, (2,), "f")
    size = _attr(header, "gridSize", path, np.ndarray, (2,), "i")
    for k in range(2):
        _in_range(path, "gridOrigin", float(origin[k]), -MAX_COORDINATE, MAX_COORDINATE)
        _in_range(path, "gridSpacing", float(spacing[k]), *SPACING_RANGE)
        _in_range(path, "gridSize", int(size[k]), 2, MAX_GRID_AXIS)
    return LightGrid(float(origin[0]), float(spacing[0]), int(size[0]),
                     float(origin[1]), float(spacing[1]), int(size[1]))


def _describe(header: dict, path: Path) -> dict:
    fmt = header.get("rif.format")
    if not (isinstance(fmt, str) and fmt == FORMAT):
        raise _fail(path, f"not a rif field file (header 'rif.format' is {str(fmt)[:40]!r})")
    version = _attr(header, "version", path, int)
    if version != VERSION:
        raise _fail(path, f"field file version {version} is not supported (this rif reads {VERSION})")
    if _attr(header, "qrPlane", path, str) != QR_PLANE:
        raise _fail(path, f"unsupported qr plane {header['rif.qrPlane'][:40]!r} (expected {QR_PLANE!r})")
    _attr(header, "units", path, str)
    channels = tuple(_attr(header, "channels", path, str).split(","))
    if channels not in CHANNELS_BY_COUNT.values():
        raise _fail(path, f"channels must be 'Y' or 'R,G,B', not {header['rif.channels'][:40]!r}")
    precision = _attr(header, "precision", path, str)
    if precision not in PRECISIONS:
        raise _fail(path, f"precision must be one of {PRECISIONS}, not {precision[:40]!r}")
    scale = _attr(header, "halfScaleLog2", path, int)
    _in_range(path, "halfScaleLog2", scale, 0, MAX_SCALE_LOG2 if precision == "half" else 0)
    imax = _attr(header, "imax", path, np.ndarray, (2,), "f")
    _in_range(path, "imax", float(imax[0]), 1e-300, MAX_IMAX)
    light_kind = _attr(header, "lightKind", path, str)
    if light_kind not in LIGHT_KINDS:
        raise _fail(path, f"header attribute 'rif.lightKind' must be one of {LIGHT_KINDS}, not {light_kind[:40]!r}")
    (x0, y0), (x1, y1) = ((int(a), int(b)) for a, b in header["dataWindow"])  # no int32 overflow
    try:
        grid = _grid(header, path)
        camera = Camera(_attr(header, "K", path, np.ndarray, (3, 3), "f"),
                        _attr(header, "R", path, np.ndarray, (3, 3), "f"),
                        _attr(header, "C", path, np.ndarray, (3,), "f"), x1 - x0 + 1, y1 - y0 + 1)
    except FieldError as exc:
        raise _fail(path, str(exc)) from None
    names = {ch.name for ch in header["channels"]}
    return {
        "grid": grid, "camera": camera, "i_max": float(imax[0]), "channels": channels,
        "precision": precision, "scale_log2": scale, "has_depth": "Z" in names,
        "has_mask": "mask" in names, "meta": _meta(header, path), "light_kind": light_kind,
    }


def _check_channels(info: dict, layout, path: Path) -> None:
    """The declared grid, channels and precision against the channels the file holds,
    and the memory reading it would take against the budget, before any allocation."""
    grid, camera, names = info["grid"], info["camera"], info["channels"]
    present = dict(layout.channels)
    extra = {name: present.pop(name) for name in ("Z", "mask") if name in present}
    declared = grid.count * len(names)
    if len(present) != declared:
        raise _fail(path, f"the header declares a {grid.nq}x{grid.nr} grid of {','.join(names)} "
                          f"({declared} sample channels) but the file has {len(present)}")
    expected = {_layer(j, i, c) for j in range(grid.nr) for i in range(grid.nq) for c in names}
    if set(present) != expected:
        missing, unexpected = sorted(expected - set(present)), sorted(set(present) - expected)
        raise _fail(path, f"channels do not match the {grid.nq}x{grid.nr} grid: missing "
                          f"{missing[0] if missing else 'none'}, unexpected {unexpected[:3]}")
    want = _EXR_TYPES[info["precision"]]
    bad = next((n for n, t in present.items() if t != want), None)
    if bad is not None:
        raise _fail(path, f"sample channel {bad} is not stored as {info['precision']} (rif.precision)")
    for name, t in ((n, extra[n]) for n in extra):
        if t != (_DEPTH_TYPE if name == "Z" else _MASK_TYPE):
            raise _fail(path, f"channel {name} must be {'FLOAT' if name == 'Z' else 'UINT'}")
    # reading holds the library's copy of every channel and the float32 samples
    per_pixel = sum(PIXEL_BYTES[t] for t in layout.channels.values()) + 4 * declared
    check_bytes(float(per_pixel) * camera.width * camera.height, f"{path} ({grid.nq}x{grid.nr} lights "
                f"of {camera.width}x{camera.height} pixels)")


def read_field(path: str | os.PathLike) -> Field:
    """Read and validate a field file; every problem is a one-line FieldFileError.

    Every chunk is checked (:func:`rif.io.exr.scan` with ``verify``) before the library
    decodes it; samples must be finite, ``Z`` must be > 0 or ``inf`` (nothing seen)
    and finite on the mask, ``mask`` must hold 0/1.
    """
    path = Path(path)
    info, _ = read_header(path, verify=True)
    grid, camera, names = info["grid"], info["camera"], info["channels"]
    try:
        with quiet(), OpenEXR.File(str(path), separate_channels=True) as exr:
            pixels = {name: ch.pixels for name, ch in exr.channels().items()}
    except Exception as exc:
        raise _fail(path, f"corrupt pixel data ({' '.join(str(exc).split())})") from None
    h, w = camera.height, camera.width
    samples = np.empty((grid.nr, grid.nq, h, w, len(names)), np.float32)
    for j in range(grid.nr):
        for i in range(grid.nq):
            for k, c in enumerate(names):
                samples[j, i, :, :, k] = pixels.pop(_layer(j, i, c))
            if not np.all(np.isfinite(samples[j, i])):
                bad = int(np.count_nonzero(~np.isfinite(samples[j, i])))
                raise _fail(path, f"sample (i={i}, j={j}) holds {bad} NaN/Inf values")
    if info["scale_log2"]:
        samples *= np.float32(2.0 ** info["scale_log2"])
        if not np.all(np.isfinite(samples)):
            raise _fail(path, f"rif.halfScaleLog2 {info['scale_log2']} overflows the float32 samples")
    depth, mask = _depth_and_mask(pixels, path)
    meta = dict(info["meta"], precision=info["precision"])
    try:
        return Field(samples, grid, camera, info["i_max"], depth=depth, mask=mask, meta=meta,
                     light_kind=info["light_kind"])
    except FieldError as exc:
        raise _fail(path, str(exc)) from None


def _depth_and_mask(pixels: dict, path: Path) -> tuple[np.ndarray | None, np.ndarray | None]:
    mask = None
    if "mask" in pixels:
        raw = pixels["mask"]
        if np.any(raw > 1):
            raise _fail(path, f"channel mask must hold 0 or 1, not {int(raw.max())}")
        mask = raw.astype(bool)
    depth = pixels["Z"].astype(np.float32) if "Z" in pixels else None
    if depth is not None:
        if np.any(np.isnan(depth)) or np.any(depth <= 0):
            raise _fail(path, "depth channel Z must be > 0 (or inf where nothing is seen), with no NaN")
        if mask is not None and not np.all(np.isfinite(depth[mask])):
            raise _fail(path, "depth channel Z must be finite on covered (mask = 1) pixels")
    return depth, mask
