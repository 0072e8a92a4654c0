"""Photographs of a capture: decoded code values and the EXIF figures radiometry needs.

Readers (none written here): Pillow for JPEG, PNG and EXIF, pypng for 16-bit RGB PNG
(which Pillow truncates to 8 bits), tifffile for TIFF (8/16-bit and float),
OpenEXR for EXR, and rawpy (optional, ``pip install rif[raw]``) for camera RAW, which
is demosaiced to linear 16-bit with the camera white balance and no auto brightening.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rif.errors import InputError

JPEG_SUFFIXES = (".jpg", ".jpeg")
RAW_SUFFIXES = (".dng", ".cr2", ".cr3", ".nef", ".arw", ".raf", ".orf", ".rw2", ".pef")
IMAGE_SUFFIXES = (*JPEG_SUFFIXES, ".png", ".tif", ".tiff", ".exr", *RAW_SUFFIXES)
# EXIF tag numbers (EXIF 2.3): in the Exif sub-IFD 0x8769
_EXIF_IFD = 0x8769
_TAGS = {0x829A: "exposure_time", 0x829D: "f_number", 0x8827: "iso", 0x920A: "focal_length_mm"}


class ImageReadError(InputError):
    """An image that cannot be read or used; the message names the file."""


@dataclass(frozen=True, eq=False)
class CapturedImage:
    """One decoded photograph.

    ``codes`` ``(H, W, C)``, C in {1, 3}, the file's own values (uint8, uint16 or float32);
    ``top`` the largest code the encoding can hold (255, 65535) or None for float data
    (no saturation code); ``exif`` the figures found: ``exposure_time`` (s), ``f_number``,
    ``iso``, ``focal_length_mm``.
    """

    codes: np.ndarray
    top: float | None
    exif: dict = field(default_factory=dict)

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)``."""
        return int(self.codes.shape[1]), int(self.codes.shape[0])


def _channels(a: np.ndarray, path: Path) -> np.ndarray:
    """``(H, W)`` or ``(H, W, C)`` -> ``(H, W, 1|3)``: alpha dropped, grey kept as one channel."""
    if a.ndim == 2:
        return a[..., None]
    if a.ndim != 3 or a.shape[-1] not in (1, 2, 3, 4):
        raise ImageReadError(f"{path}: expected a grey or RGB image, got an array of shape {a.shape}")
    return a[..., :1] if a.shape[-1] in (1, 2) else a[..., :3]


def _ratio(v) -> float | None:
    try:
        if isinstance(v, tuple | list) and len(v) == 2:
            x = float(v[0]) / float(v[1])
        elif isinstance(v, tuple | list) and len(v) == 1:
            x = float(v[0])
        else:
            x = float(v)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return x if math.isfinite(x) and x > 0 else None


def read_exif(path: Path) -> dict:
    """Exposure time, f-number, ISO and focal length from the file's EXIF (what is there)."""
    from PIL import Image, UnidentifiedImageError

    if path.suffix.lower() in (".tif", ".tiff"):
        return _tiff_exif(path)
    try:
        with Image.open(path) as im:
            exif = im.getexif()
            tags = dict(exif.get_ifd(_EXIF_IFD)) | dict(exif)
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError):
        return {}
    out = {}
    for tag, name in _TAGS.items():
        if tag in tags and (x := _ratio(tags[tag])) is not None:
            out[name] = x
    return out


def _tiff_exif(path: Path) -> dict:
    import tifffile

    names = {"ExposureTime": "exposure_time", "FNumber": "f_number", "ISOSpeedRatings": "iso",
             "PhotographicSensitivity": "iso", "FocalLength": "focal_length_mm"}
    try:
        with tifffile.TiffFile(path) as tif:
            tags = {t.name: t.value for t in tif.pages[0].tags.values()}
    except Exception:  # an unreadable file is reported when its pixels are read
        return {}
    tags = {**tags, **(tags.get("ExifTag") or {})}
    out = {}
    for tag, name in names.items():
        if tag in tags and (x := _ratio(tags[tag])) is not None:
            out[name] = x
    return out


def _read_png(path: Path) -> tuple[np.ndarray, float]:
    """Pillow, except for 16-bit RGB(A), which Pillow truncates to 8 bits: pypng."""
    from PIL import Image

    with open(path, "rb") as f:
        head = f.read(26)  # signature + IHDR: bit depth at byte 24, colour type at 25
    if len(head) == 26 and head[24] == 16 and head[25] in (2, 6):
        import png

        w, h, rows, info = png.Reader(filename=str(path)).asDirect()
        a = np.vstack([np.asarray(row, np.uint16) for row in rows]).reshape(h, w, int(info["planes"]))
        return a, 65535.0
    with Image.open(path) as im:
        if im.mode in ("I;16", "I;16B", "I;16L", "I"):
            return np.asarray(im).astype(np.uint16), 65535.0
        im = im.convert("L") if im.mode in ("L", "LA", "1") else im.convert("RGB")
        return np.asarray(im), 255.0


def _read_tiff(path: Path) -> tuple[np.ndarray, float | None]:
    import tifffile

    a = tifffile.imread(path)
    if a.ndim == 3 and a.shape[0] in (3, 4) and a.shape[-1] not in (1, 2, 3, 4):
        a = np.moveaxis(a, 0, -1)  # planar (C, H, W) storage
    if a.dtype == np.uint8 or a.dtype == np.uint16:
        return a, float(np.iinfo(a.dtype).max)
    if a.dtype.kind == "f":
        return a.astype(np.float32, copy=False), None
    raise ImageReadError(f"{path}: TIFF sample type {a.dtype} is not supported (use 8/16-bit or float)")


def _read_exr(path: Path) -> tuple[np.ndarray, None]:
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as exr:
        pixels = {n: ch.pixels for n, ch in exr.channels().items()}
    for names in (("R", "G", "B"), ("Y",)):
        if all(n in pixels for n in names):
            return np.stack([pixels[n].astype(np.float32) for n in names], axis=-1), None
    raise ImageReadError(f"{path}: an EXR image needs channels R,G,B or Y, has {sorted(pixels)[:6]}")


def _read_raw(path: Path) -> tuple[np.ndarray, float]:
    try:
        import rawpy
    except ImportError:
        raise ImageReadError(f"{path}: camera RAW needs rawpy (pip install 'rif[raw]')") from None
    with rawpy.imread(str(path)) as raw:
        a = raw.postprocess(gamma=(1, 1), no_auto_bright=True, output_bps=16, use_camera_wb=True)
    return a, 65535.0


def _read_jpeg(path: Path) -> tuple[np.ndarray, float]:
    from PIL import Image

    with Image.open(path) as im:
        im = im.convert("L") if im.mode in ("L", "LA", "I;16") else im.convert("RGB")
        return np.asarray(im), 255.0


def read_capture_image(path: str | os.PathLike) -> CapturedImage:
    """Decode one photograph (format by suffix); every failure is one ImageReadError line."""
    path = Path(path)
    suffix = path.suffix.lower()
    readers = {".png": _read_png, ".tif": _read_tiff, ".tiff": _read_tiff, ".exr": _read_exr,
               **dict.fromkeys(JPEG_SUFFIXES, _read_jpeg), **dict.fromkeys(RAW_SUFFIXES, _read_raw)}
    if suffix not in readers:
        raise ImageReadError(f"{path}: unsupported image type {suffix!r} (use {', '.join(IMAGE_SUFFIXES)})")
    if not path.is_file():
        raise ImageReadError(f"{path}: no such image file")
    try:
        codes, top = readers[suffix](path)
    except ImageReadError:
        raise
    except Exception as exc:  # every reader has its own exception types
        raise ImageReadError(f"{path}: cannot read the image ({type(exc).__name__}: "
                             f"{' '.join(str(exc).split())[:160]})") from None
    codes = _channels(np.asarray(codes), path)
    if codes.dtype.kind == "f" and not np.all(np.isfinite(codes)):
        raise ImageReadError(f"{path}: the image holds NaN or Inf values")
    exif = read_exif(path) if suffix not in (".exr", *RAW_SUFFIXES) else {}
    return CapturedImage(codes, top, exif)
