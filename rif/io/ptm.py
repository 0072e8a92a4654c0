"""PTM 1.2 files (``.ptm``), raw ``PTM_FORMAT_LRGB`` and ``PTM_FORMAT_RGB``, as RTIViewer reads them.

Published description: T. Malzbender, D. Gelb, H. Wolters, *The PTM File Format*, HP Labs,
version 1.2 (2001). The header is ASCII, one item per line::

    PTM_1.2
    PTM_FORMAT_LRGB            (or PTM_FORMAT_RGB)
    <width>
    <height>
    <scale_0> ... <scale_5>    six floats
    <bias_0> ... <bias_5>      six integers

then bytes, pixels row by row from the *bottom* of the image to the top, left to right:

- LRGB: ``width*height*6`` bytes (a0..a5 of each pixel), then ``width*height*3`` bytes
  (R, G, B of each pixel);
- RGB: three blocks, red then green then blue, each ``width*height*6`` bytes (a0..a5).

A coefficient is ``a_i = (raw_i - bias_i) * scale_i``; the polynomial
``L = a0 lu^2 + a1 lv^2 + a2 lu lv + a3 lu + a4 lv + a5`` (``(lu, lv)`` the light
direction's projection; ``lv`` up in the image) is a display value 0..255, and an LRGB
pixel shows ``L * (R, G, B) / 255``. Viewers clamp the result to [0, 255].
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rif.errors import InputError
from rif.io.atomic import atomic_path
from rif.io.planes import QuantisedPlanes, encode_planes, ptm_header_code
from rif.io.rtifile import FittedFile, flip_rows, imported_fit
from rif.recover.baselines import BaselineFit

FORMATS = {"ptm-lrgb": "PTM_FORMAT_LRGB", "ptm-rgb": "PTM_FORMAT_RGB"}
VERSION = "PTM_1.2"


class PtmError(InputError):
    """A .ptm file that cannot be read or written; the message says why."""


def _rgb(a: np.ndarray) -> np.ndarray:
    """One channel -> three (the formats are RGB)."""
    return np.repeat(a, 3, axis=-1) if a.shape[-1] == 1 else a


def ptm_planes(fit: BaselineFit, gain: float) -> tuple[np.ndarray, np.ndarray | None]:
    """Coefficients in display units: ``(H, W, 6)`` L and uint8 ``(H, W, 3)`` RGB (LRGB),
    or ``(H, W, 3, 6)`` and None (RGB). LRGB folds each pixel's chroma peak into L so that
    the RGB bytes use the full range."""
    coef = fit.coefficients.astype(np.float64) * gain
    if fit.model == "ptm-rgb":
        return (np.repeat(coef, 3, axis=2) if coef.shape[2] == 1 else coef), None
    chroma = _rgb(fit.chroma.astype(np.float64))
    peak = chroma.max(axis=-1)
    peak = np.where(peak > 0, peak, 1.0)
    rgb = np.clip(np.rint(255.0 * chroma / peak[..., None]), 0, 255).astype(np.uint8)
    return coef * peak[..., None], rgb


def declared_ptm_error(q: QuantisedPlanes, lum: np.ndarray | None) -> float:
    """Greylevels the code may add: ``sum_i scale_i / 2`` (|basis| <= 1 on the unit
    hemisphere), plus for LRGB the RGB byte rounding times the largest ``|L|``."""
    bound = float(q.half_step.sum())
    if lum is not None:
        bound = bound * (1 + 0.5 / 255) + float(np.abs(lum).sum(axis=-1).max()) * 0.5 / 255
    return bound


def write_ptm(path: str | os.PathLike, fit: BaselineFit, gain: float) -> dict:
    """Write ``fit`` (``ptm-lrgb`` or ``ptm-rgb``) as a raw PTM 1.2 file, atomically.

    ``gain`` turns the fit's values into display units (see ``rif.io.rtifile``). Returns
    the format facts and ``declared_error`` (greylevels).
    """
    if fit.model not in FORMATS:
        raise PtmError(f".ptm holds a PTM basis (ptm-lrgb or ptm-rgb), not {fit.model}")
    h, w = fit.coefficients.shape[:2]
    coef, rgb = ptm_planes(fit, gain)
    if rgb is not None:  # one code per coefficient, shared by all pixels
        q = encode_planes(coef, "ptm")
        body = [flip_rows(q.raw).tobytes(), flip_rows(rgb).tobytes()]
    else:
        q = encode_planes(coef.reshape(h, w * 3, 6), "ptm")
        raw = q.raw.reshape(h, w, 3, 6)
        body = [flip_rows(raw[:, :, k]).tobytes() for k in range(3)]
    scale, bias = ptm_header_code(q)
    header = "\n".join([VERSION, FORMATS[fit.model], str(w), str(h),
                        " ".join(f"{s:.9g}" for s in scale), " ".join(map(str, bias))]) + "\n"
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(header.encode("ascii"))
            for block in body:
                f.write(block)
    return {"format": FORMATS[fit.model], "scale": scale, "bias": bias,
            "declared_error": declared_ptm_error(q, coef if rgb is not None else None)}


def _header(data: bytes, path: Path) -> tuple[list[str], int]:
    """The six header lines and the offset of the first data byte."""
    lines, pos = [], 0
    for _ in range(6):
        end = data.find(b"\n", pos)
        if end < 0:
            raise PtmError(f"{path}: truncated PTM header (needs 6 lines)")
        lines.append(data[pos:end].decode("ascii", "replace").strip())
        pos = end + 1
    return lines, pos


def read_ptm(path: str | os.PathLike) -> FittedFile:
    """Read a raw PTM 1.2 LRGB or RGB file into a basis (display units, ``I_max = 1``)."""
    path = Path(path)
    data = path.read_bytes()
    (version, fmt, *size_scale_bias), pos = _header(data, path)
    if not version.startswith("PTM_1.2"):
        raise PtmError(f"{path}: not a PTM 1.2 file (first line {version[:20]!r})")
    model = {v: k for k, v in FORMATS.items()}.get(fmt)
    if model is None:
        raise PtmError(f"{path}: unsupported PTM format {fmt!r}: reads {sorted(FORMATS.values())}")
    try:
        w, h = int(size_scale_bias[0]), int(size_scale_bias[1])
        scale = np.array([float(x) for x in size_scale_bias[2].split()])
        bias = np.array([int(x) for x in size_scale_bias[3].split()])
    except ValueError:
        raise PtmError(f"{path}: unreadable PTM size, scale or bias line") from None
    if scale.shape != (6,) or bias.shape != (6,) or w < 1 or h < 1:
        raise PtmError(f"{path}: PTM header needs a size and 6 scales and 6 biases")
    need = w * h * (9 if model == "ptm-lrgb" else 18)
    if len(data) - pos < need:
        raise PtmError(f"{path}: truncated: {len(data) - pos} data bytes, {need} needed")
    raw = np.frombuffer(data, np.uint8, need, pos)
    q = QuantisedPlanes(raw, scale, -bias * scale)
    if model == "ptm-lrgb":
        lum = flip_rows(q.decode(raw[: w * h * 6].reshape(h, w, 6)))
        chroma = flip_rows(raw[w * h * 6:].reshape(h, w, 3)) / 255.0
        fit = imported_fit(model, lum / 255.0, chroma)
    else:
        planes = q.decode(raw.reshape(3, h, w, 6))
        coef = np.stack([flip_rows(planes[k]) for k in range(3)], axis=2)
        fit = imported_fit(model, coef / 255.0, None)
    return FittedFile(fit, 1.0, "ptm", path, {"format": fmt, "width": w, "height": h})
