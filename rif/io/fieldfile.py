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

from rif.errors import InputError
from rif.core.field import CHANNELS_BY_COUNT, Camera, Field, FieldError, LightGrid
from rif.io.atomic import atomic_path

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
    with atomic_path(path) as tmp, OpenEXR.File(header, channels) as exr:
        exr.write(str(tmp))


def _attr(header: dict, name: str, path: Path, kind: type, shape: tuple | None = None):
    key = f"rif.{name}"
    if key not in header:
        raise FieldFileError(
            f"{path}: missing header attribute {key!r} (is it a rif field file? `rif synth` writes one)"
        )
    value = header[key]
    ok = isinstance(value, kind)
    if ok and shape is not None:
        ok = value.shape == shape and np.all(np.isfinite(value))
    if not ok:
        raise FieldFileError(f"{path}: header attribute {key!r} is malformed: {value!r}")
    return value


def read_header(path: str | os.PathLike) -> tuple[dict, dict]:
    """The validated description of a field file and its raw header, without pixels."""
    path = Path(path)
    if not path.is_file():
        raise FieldFileError(f"{path}: no such field file")
    try:
        with OpenEXR.File(str(path), header_only=True) as exr:
            header = dict(exr.header())  # the binding clears its dict on close
    except Exception as exc:
        raise FieldFileError(f"{path}: not a readable OpenEXR file ({' '.join(str(exc).split())})") from None
    return _describe(header, path), header


def _describe(header: dict, path: Path) -> dict:
    if header.get("rif.format") != FORMAT:
        raise FieldFileError(f"{path}: not a rif field file (header 'rif.format' is {header.get('rif.format')!r})")
    version = _attr(header, "version", path, int)
    if version != VERSION:
        raise FieldFileError(f"{path}: field file version {version} is not supported (this rif reads {VERSION})")
    origin = _attr(header, "gridOrigin", path, np.ndarray, (2,))
    spacing = _attr(header, "gridSpacing", path, np.ndarray, (2,))
    size = _attr(header, "gridSize", path, np.ndarray, (2,))
    if _attr(header, "qrPlane", path, str) != QR_PLANE:
        raise FieldFileError(f"{path}: unsupported qr plane {header['rif.qrPlane']!r} (expected {QR_PLANE!r})")
    if size[0] < 1 or size[1] < 1:
        raise FieldFileError(f"{path}: the light grid is empty ({size[0]}x{size[1]})")
    try:
        grid = LightGrid(float(origin[0]), float(spacing[0]), int(size[0]),
                         float(origin[1]), float(spacing[1]), int(size[1]))
    except FieldError as exc:
        raise FieldFileError(f"{path}: {exc}") from None
    channels = tuple(_attr(header, "channels", path, str).split(","))
    if channels not in CHANNELS_BY_COUNT.values():
        raise FieldFileError(f"{path}: channels must be 'Y' or 'R,G,B', not {header['rif.channels']!r}")
    precision = _attr(header, "precision", path, str)
    if precision not in PRECISIONS:
        raise FieldFileError(f"{path}: precision must be one of {PRECISIONS}, not {precision!r}")
    (x0, y0), (x1, y1) = header["dataWindow"]
    imax = _attr(header, "imax", path, np.ndarray, (2,))
    try:
        camera = Camera(_attr(header, "K", path, np.ndarray, (3, 3)),
                        _attr(header, "R", path, np.ndarray, (3, 3)),
                        _attr(header, "C", path, np.ndarray, (3,)), x1 - x0 + 1, y1 - y0 + 1)
    except FieldError as exc:
        raise FieldFileError(f"{path}: {exc}") from None
    try:
        meta = json.loads(_attr(header, "meta", path, str))
    except json.JSONDecodeError:
        raise FieldFileError(f"{path}: header attribute 'rif.meta' is not JSON") from None
    names = {ch.name for ch in header["channels"]}
    return {
        "grid": grid, "camera": camera, "i_max": float(imax[0]), "channels": channels,
        "precision": precision, "scale_log2": _attr(header, "halfScaleLog2", path, int),
        "has_depth": "Z" in names, "has_mask": "mask" in names, "meta": meta,
        "light_kind": _attr(header, "lightKind", path, str),
    }


def read_field(path: str | os.PathLike) -> Field:
    """Read and validate a field file; every problem is a one-line FieldFileError."""
    path = Path(path)
    info, header = read_header(path)
    grid, camera, names = info["grid"], info["camera"], info["channels"]
    expected = {_layer(j, i, c) for j in range(grid.nr) for i in range(grid.nq) for c in names}
    present = {ch.name for ch in header["channels"]} - {"Z", "mask"}
    if present != expected:
        missing, extra = sorted(expected - present), sorted(present - expected)
        what = f"missing {len(missing)} sample channels (first {missing[0]})" if missing else ""
        what += ("; " if what and extra else "") + (f"unexpected channels {extra[:3]}" if extra else "")
        raise FieldFileError(f"{path}: channels do not match the {grid.nq}x{grid.nr} grid: {what}")
    try:
        with OpenEXR.File(str(path), separate_channels=True) as exr:
            pixels = {name: ch.pixels for name, ch in exr.channels().items()}
    except Exception as exc:
        raise FieldFileError(f"{path}: truncated or corrupt pixel data ({' '.join(str(exc).split())})") from None
    h, w = camera.height, camera.width
    samples = np.empty((grid.nr, grid.nq, h, w, len(names)), np.float32)
    scale = np.float32(2.0 ** info["scale_log2"])
    for j in range(grid.nr):
        for i in range(grid.nq):
            for k, c in enumerate(names):
                samples[j, i, :, :, k] = pixels[_layer(j, i, c)]
            if not np.all(np.isfinite(samples[j, i])):
                bad = int(np.count_nonzero(~np.isfinite(samples[j, i])))
                raise FieldFileError(f"{path}: sample (i={i}, j={j}) holds {bad} NaN/Inf values")
    if scale != 1:
        samples *= scale
    depth = pixels["Z"].astype(np.float32) if "Z" in pixels else None
    mask = pixels["mask"].astype(bool) if "mask" in pixels else None
    if depth is not None:
        seen = mask if mask is not None else np.ones((h, w), bool)
        if np.any(~np.isfinite(depth[seen])) or np.any(depth[seen] <= 0):
            raise FieldFileError(f"{path}: depth channel Z must be finite and > 0 on covered pixels")
    meta = dict(info["meta"], precision=info["precision"])
    return Field(samples, grid, camera, info["i_max"], depth=depth, mask=mask, meta=meta,
                 light_kind=info["light_kind"])
