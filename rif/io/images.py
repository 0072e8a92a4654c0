"""Relit images as files: EXR (float32 linear exposure) or PNG (8-bit display).

EXR: single part, FLOAT channels ``R,G,B`` (or ``Y``), linear exposure, plus a
``rif.imax`` attribute. PNG: greylevel ``g = 255 * E / I_max`` (docs/design.md §1), clipped
to [0, 255], either linear (the default: PNG greylevels are the greylevels every
error is reported in) or sRGB-encoded for viewing.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import OpenEXR

from rif.errors import InputError
from rif.io.atomic import atomic_path
from rif.io.exr import quiet, scan
from rif.io.png import encode_png
from rif.limits import check_count

IMAGE_SUFFIXES = (".exr", ".png")
DISPLAYS = ("linear", "srgb")


def to_display(image: np.ndarray, i_max: float, display: str = "linear") -> np.ndarray:
    """Exposure ``(H, W, C)`` -> uint8 ``(H, W, C)`` through ``I_max``."""
    if display not in DISPLAYS:
        raise InputError(f"display must be one of {DISPLAYS}, not {display!r}")
    with np.errstate(over="ignore"):  # a tiny I_max overflows to inf, which the clip makes 255
        x = np.clip(np.asarray(image, np.float64) / i_max, 0.0, 1.0)
    if display == "srgb":
        x = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    return np.rint(255.0 * x).astype(np.uint8)


def write_image(
    path: str | os.PathLike, image: np.ndarray, i_max: float, *, display: str = "linear"
) -> None:
    """Write an exposure image ``(H, W, C)``, C in {1, 3}, atomically; format by suffix."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in IMAGE_SUFFIXES:
        raise InputError(f"{path}: output must end in {' or '.join(IMAGE_SUFFIXES)}, not {suffix!r}")
    if not (isinstance(i_max, int | float) and math.isfinite(i_max) and i_max > 0):
        raise InputError(f"{path}: I_max must be a finite number > 0, not {i_max!r}")
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is checked right below
        image = np.asarray(image).astype(np.float32)  # what is stored: check after the cast
    if image.ndim == 2:
        image = image[..., None]
    c = image.shape[-1]
    if c not in (1, 3):
        raise InputError(f"image must have 1 or 3 channels, not {c}")
    if not np.all(np.isfinite(image)):
        raise InputError(f"{path}: the image holds NaN or values beyond float32's range (lower the "
                         "light intensities); refusing to write it")
    with atomic_path(path) as tmp, quiet():
        if suffix == ".png":
            tmp.write_bytes(encode_png(to_display(image, i_max, display)))
        else:
            names = ("Y",) if c == 1 else ("R", "G", "B")
            channels = {n: np.ascontiguousarray(image[..., k], np.float32) for k, n in enumerate(names)}
            header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
                      "rif.imax": np.array([i_max, 0.0])}
            with OpenEXR.File(header, channels) as exr:
                exr.write(str(tmp))


def read_image(path: str | os.PathLike) -> tuple[np.ndarray, float | None]:
    """Read an EXR exposure image: float32 ``(H, W, C)`` and its ``I_max`` if recorded."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such image file")
    if path.suffix.lower() != ".exr":
        raise InputError(f"{path}: only EXR images hold exposure; PNGs are display-only")
    pixels, header = read_exr_channels(path, "image")
    for names in (("R", "G", "B"), ("Y",)):
        if all(n in pixels for n in names):
            image = np.stack([pixels[n] for n in names], axis=-1)
            break
    else:
        raise InputError(f"{path}: needs channels R,G,B or Y, has {sorted(pixels)[:6]}")
    if not np.all(np.isfinite(image)):
        raise InputError(f"{path}: the image holds {int(np.count_nonzero(~np.isfinite(image)))} NaN/Inf values")
    imax = header.get("rif.imax")
    if imax is None:
        return image, None
    ok = isinstance(imax, np.ndarray) and imax.shape == (2,) and imax.dtype.kind == "f"
    if not (ok and math.isfinite(imax[0]) and imax[0] > 0):
        raise InputError(f"{path}: attribute rif.imax must be 2 floats with I_max finite and > 0, "
                         f"not {str(imax)[:40]!r}")
    return image, float(imax[0])


def read_exr_channels(path: Path, what: str) -> tuple[dict, dict]:
    """Every channel of a scanline EXR file (float32 pixels) and its header; the file's
    structure and every chunk are checked first (:func:`rif.io.exr.scan`) and the
    budget before anything is allocated, the library's own messages silenced."""
    layout = scan(path, verify=True)
    check_count(float(layout.width) * layout.height, 8 * len(layout.channels),
                f"{path} ({layout.width}x{layout.height} pixels, {len(layout.channels)} channels)")
    try:
        with quiet(), OpenEXR.File(str(path), separate_channels=True) as exr:
            header = dict(exr.header())
            pixels = {n: ch.pixels.astype(np.float32) for n, ch in exr.channels().items()}
    except Exception as exc:
        raise InputError(f"{path}: not a readable OpenEXR {what} ({' '.join(str(exc).split())})") from None
    return pixels, header
