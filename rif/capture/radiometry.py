"""From code values to linear exposure: response curve, black level, saturation, exposure.

A photograph's value at a pixel becomes ``x = response^-1(code / top)`` (``top`` the
largest code: 255, 65535; float data is taken as linear as is), then the black level is
removed, ``(x - x_black) / (1 - x_black)``, and the result is divided by the image's
relative exposure ``k_n / k_ref`` and its light's relative intensity. ``k_n`` comes from
EXIF (``exposure time * ISO / 100 / f_number^2``) or a light-file column; ``k_ref`` is
the first image's. So the field's unit is "the top code at the first image's exposure":
its ``I_max`` (greylevel 255) is 1.

A pixel whose code reaches ``saturation * top`` in any channel is **saturated**: its
true exposure is unknown. Saturation is reported per pixel and never silently used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rif.capture.images import CapturedImage
from rif.errors import InputError

RESPONSES = ("srgb", "linear", "gamma:G")
EXPOSURE_SOURCES = ("auto", "exif", "file", "none")


class RadiometryError(InputError):
    """A response, black level, saturation level or exposure that cannot be used."""


@dataclass(frozen=True)
class Response:
    """A camera response: ``kind`` "srgb", "linear" or "gamma" (with exponent ``gamma``)."""

    kind: str
    gamma: float = 1.0

    def decode(self, x: np.ndarray) -> np.ndarray:
        """Encoded values in [0, 1] -> linear values in [0, 1] (same shape, float32)."""
        x = np.asarray(x, np.float32)
        if self.kind == "linear":
            return x
        if self.kind == "gamma":
            return np.power(np.maximum(x, 0), np.float32(self.gamma))
        return np.where(x <= 0.04045, x / np.float32(12.92),
                        np.power((np.maximum(x, 0) + np.float32(0.055)) / np.float32(1.055), np.float32(2.4)))

    def encode(self, y: np.ndarray) -> np.ndarray:
        """Linear values in [0, 1] -> encoded values (the inverse of :meth:`decode`), float64."""
        y = np.clip(np.asarray(y, np.float64), 0.0, None)
        if self.kind == "linear":
            return y
        if self.kind == "gamma":
            return y ** (1.0 / self.gamma)
        return np.where(y <= 0.0031308, 12.92 * y, 1.055 * y ** (1 / 2.4) - 0.055)

    def spec(self) -> str:
        return f"gamma:{self.gamma:g}" if self.kind == "gamma" else self.kind


def parse_response(text: str) -> Response:
    """``srgb``, ``linear`` or ``gamma:G`` (``G > 0``: linear = encoded ** G)."""
    t = text.strip().lower()
    if t in ("srgb", "linear"):
        return Response(t)
    if t.startswith("gamma:"):
        try:
            g = float(t[6:])
        except ValueError:
            g = math.nan
        if math.isfinite(g) and g > 0:
            return Response("gamma", g)
    raise RadiometryError(f"--response must be one of {', '.join(RESPONSES)} (e.g. gamma:2.2), not {text!r}")


@dataclass(frozen=True)
class Radiometry:
    """How codes become linear values: ``response``; ``black`` the black level in the
    file's codes; ``saturation`` the fraction of the top code from which a pixel counts as
    saturated (``1.0``: only the top code itself)."""

    response: Response
    black: float = 0.0
    saturation: float = 0.98

    def __post_init__(self) -> None:
        if not (math.isfinite(self.black) and self.black >= 0):
            raise RadiometryError(f"--black must be a code value >= 0, not {self.black}")
        if not (0 < self.saturation <= 1):
            raise RadiometryError(f"--saturation must be in (0, 1], not {self.saturation}")

    def linearise(self, image: CapturedImage) -> tuple[np.ndarray, np.ndarray]:
        """``(linear, saturated)``: float32 ``(H, W, C)`` with the top code at 1 and the black
        level at 0, and bool ``(H, W)`` where any channel reaches the saturation level."""
        codes = image.codes
        if image.top is None:  # float data: already linear, no top code
            if self.black:
                return (codes.astype(np.float32) - np.float32(self.black)), np.zeros(codes.shape[:2], bool)
            return codes.astype(np.float32, copy=False), np.zeros(codes.shape[:2], bool)
        if self.black >= image.top:
            raise RadiometryError(f"--black {self.black:g} is at or above the top code {image.top:g}")
        saturated = (codes >= self.saturation * image.top).any(axis=-1)
        x = self.response.decode(codes.astype(np.float32) / np.float32(image.top))
        xb = float(self.response.decode(np.float32(self.black / image.top)))
        if xb:
            x = (x - np.float32(xb)) / np.float32(1 - xb)
        return x, saturated


def exif_exposure(exif: dict) -> float | None:
    """``exposure_time * ISO / 100 / f_number^2`` from EXIF (missing ISO / f-number count as
    constant), or None without an exposure time."""
    t = exif.get("exposure_time")
    if t is None:
        return None
    return t * exif.get("iso", 100.0) / 100.0 / exif.get("f_number", 1.0) ** 2


def relative_exposures(source: str, exifs: list[dict], column: np.ndarray | None) -> tuple[np.ndarray, str]:
    """Per-image exposure relative to the first image, float64 ``(N,)``, and where it came from.

    ``source``: ``file`` (the light file's ``exposure`` column), ``exif``, ``none`` (all 1)
    or ``auto`` (the column if there is one, else EXIF when every image has an exposure
    time, else none).
    """
    if source not in EXPOSURE_SOURCES:
        raise RadiometryError(f"--exposure must be one of {EXPOSURE_SOURCES}, not {source!r}")
    from_exif = [exif_exposure(e) for e in exifs]
    if source == "auto":
        source = "file" if column is not None else ("exif" if all(k is not None for k in from_exif) else "none")
    if source == "none":
        return np.ones(len(exifs)), "none"
    if source == "file":
        if column is None:
            raise RadiometryError("--exposure file: the light file has no 'exposure' column")
        k = np.asarray(column, np.float64)
    else:
        missing = [i for i, x in enumerate(from_exif) if x is None]
        if missing:
            raise RadiometryError(f"--exposure exif: {len(missing)} images have no EXIF exposure time "
                                  f"(first: image {missing[0]})")
        k = np.array(from_exif, np.float64)
    return k / k[0], source
