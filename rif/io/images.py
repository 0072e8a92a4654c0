"""Relit images as files: EXR (float32 linear exposure) or PNG (8-bit display).

EXR: single part, FLOAT channels ``R,G,B`` (or ``Y``), linear exposure, plus a
``rif.imax`` attribute. PNG: greylevel ``g = 255 * E / I_max`` (docs/design.md §1), clipped
to [0, 255], either linear (the default: PNG greylevels are the greylevels every
error is reported in) or sRGB-encoded for viewing.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import OpenEXR

from rif.errors import InputError
from rif.io.atomic import atomic_path
from rif.io.png import encode_png

IMAGE_SUFFIXES = (".exr", ".png")
DISPLAYS = ("linear", "srgb")


def to_display(image: np.ndarray, i_max: float, display: str = "linear") -> np.ndarray:
    """Exposure ``(H, W, C)`` -> uint8 ``(H, W, C)`` through ``I_max``."""
    if display not in DISPLAYS:
        raise InputError(f"display must be one of {DISPLAYS}, not {display!r}")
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
    image = np.asarray(image)
    if image.ndim == 2:
        image = image[..., None]
    c = image.shape[-1]
    if c not in (1, 3):
        raise InputError(f"image must have 1 or 3 channels, not {c}")
    if not np.all(np.isfinite(image)):
        raise ValueError(f"{path}: the image holds NaN or Inf; refusing to write it")
    with atomic_path(path) as tmp:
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
    try:
        with OpenEXR.File(str(path), separate_channels=True) as exr:
            header = dict(exr.header())
            pixels = {n: ch.pixels.astype(np.float32) for n, ch in exr.channels().items()}
    except Exception as exc:
        raise InputError(f"{path}: not a readable OpenEXR image ({' '.join(str(exc).split())})") from None
    for names in (("R", "G", "B"), ("Y",)):
        if all(n in pixels for n in names):
            image = np.stack([pixels[n] for n in names], axis=-1)
            break
    else:
        raise InputError(f"{path}: needs channels R,G,B or Y, has {sorted(pixels)[:6]}")
    imax = header.get("rif.imax")
    return image, (float(imax[0]) if imax is not None else None)
