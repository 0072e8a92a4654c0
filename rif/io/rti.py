"""HSH ``.rti`` files of RTIBuilder / RTIViewer (hemispherical harmonics, orders 2 and 3).

Published description: the "universal" RTI file of Cultural Heritage Imaging's
RTIBuilder and RTIViewer (type 3 = HSH, as read by RTIViewer's ``hsh`` loader and by
relight's ``LRti::loadHSH``). ASCII header lines, comment lines starting with ``#``::

    #HSH1.2
    3                              RTI type: 3 = HSH
    <width> <height> 3             size and colour bands
    <terms> 2 1                    basis terms (4 or 9), basis type, bytes per element

then ``terms`` little-endian float32 scales, ``terms`` float32 biases, and the bytes: rows
from the *top* of the image, each pixel's red terms, then green, then blue. A coefficient
is ``c = raw / 255 * scale + bias`` (display units 0..1); the basis is the real
hemispherical harmonics in RTIViewer's order::

    w0 = 1/sqrt(2 pi)               w1 = sqrt(6/pi) cos(phi) sqrt(cos t - cos^2 t)
    w2 = sqrt(3/(2 pi)) (2 cos t - 1)   w3 = sqrt(6/pi) sin(phi) sqrt(cos t - cos^2 t)
    w4 = sqrt(30/pi) cos(2 phi) (cos^2 t - cos t)
    w5 = sqrt(30/pi) cos(phi) (2 cos t - 1) sqrt(cos t - cos^2 t)
    w6 = sqrt(5/(2 pi)) (6 cos^2 t - 6 cos t + 1)
    w7 = sqrt(30/pi) sin(phi) (2 cos t - 1) sqrt(cos t - cos^2 t)
    w8 = sqrt(30/pi) sin(2 phi) (cos^2 t - cos t)

which is ``rif.recover.baselines.hsh_basis`` permuted, with the two ``m = +-2`` terms
negated (``HSH_FROM_RIF``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rif.errors import InputError
from rif.io.atomic import atomic_path
from rif.io.planes import QuantisedPlanes, encode_planes, rti_header_code
from rif.io.rtifile import FittedFile, imported_fit
from rif.recover.baselines import BaselineFit, hsh_basis

MAGIC = "#HSH1.2"
HSH_TYPE = 3
# RTIViewer's term i is sign[i] * rif's term perm[i] (rif: index l^2 + l + m).
_PERM = np.array([0, 3, 2, 1, 8, 7, 6, 5, 4])
_SIGN = np.array([1.0, 1, 1, 1, -1, 1, 1, 1, -1])


class RtiError(InputError):
    """A .rti file that cannot be read or written; the message says why."""


def hsh_from_rif(coef: np.ndarray) -> np.ndarray:
    """rif-order HSH coefficients ``(..., K)`` -> RTIViewer order (an involution)."""
    k = coef.shape[-1]
    return coef[..., _PERM[:k]] * _SIGN[:k]


def basis_peak(order: int) -> np.ndarray:
    """max |H_i| over the hemisphere per rif-order term, float64 ``(order**2,)`` (measured on
    a dense grid of directions, plus 1%: the quantisation bound's weights)."""
    t, p = np.meshgrid(np.linspace(0, np.pi / 2, 181), np.linspace(0, 2 * np.pi, 361))
    d = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)
    return 1.01 * np.abs(hsh_basis(d, order)).reshape(-1, order * order).max(axis=0)


def write_rti(path: str | os.PathLike, fit: BaselineFit, gain: float) -> dict:
    """Write an ``hsh2``/``hsh3`` fit as an HSH ``.rti``, atomically.

    ``gain`` turns the fit into display units 0..255 (the file holds 0..1). Returns the
    format facts and ``declared_error`` (greylevels).
    """
    if fit.model not in ("hsh2", "hsh3"):
        raise RtiError(f".rti holds an HSH basis (hsh2 or hsh3), not {fit.model}")
    h, w, c, k = fit.coefficients.shape
    coef = fit.coefficients.astype(np.float64) * (gain / 255.0)
    if c == 1:
        coef = np.repeat(coef, 3, axis=2)
    coef = hsh_from_rif(coef)  # (H, W, 3, K)
    q = encode_planes(coef.reshape(-1, k), "rti")
    scale, bias = rti_header_code(q)
    header = f"{MAGIC}\n{HSH_TYPE}\n{w} {h} 3\n{k} 2 1\n"
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(header.encode("ascii"))
            f.write(scale.astype("<f4").tobytes())
            f.write(bias.astype("<f4").tobytes())
            f.write(q.raw.reshape(h, w, 3, k).tobytes())
    order = int(fit.model[3:])
    declared = 255.0 * float((q.half_step * basis_peak(order)[_PERM[:k]]).sum())
    return {"format": f"HSH order {order}", "terms": k, "scale": scale.tolist(),
            "bias": bias.tolist(), "declared_error": declared}


def _lines(data: bytes, path: Path) -> tuple[list[str], int]:
    """The three header lines after the comments, and the offset of the scales."""
    lines, pos = [], 0
    while len(lines) < 3:
        end = data.find(b"\n", pos)
        if end < 0:
            raise RtiError(f"{path}: truncated .rti header")
        line = data[pos:end].decode("ascii", "replace").strip()
        pos = end + 1
        if not line.startswith("#"):
            lines.append(line)
    return lines, pos


def read_rti(path: str | os.PathLike) -> FittedFile:
    """Read an HSH ``.rti`` (orders 2, 3) into a basis (display units, ``I_max = 1``)."""
    path = Path(path)
    data = path.read_bytes()
    if not data.startswith(MAGIC.encode()):
        raise RtiError(f"{path}: not an HSH .rti file (does not start with {MAGIC})")
    (kind, size, terms), pos = _lines(data, path)
    try:
        w, h, bands = (int(x) for x in size.split())
        k = int(terms.split()[0])
        rti_type = int(kind)
    except ValueError:
        raise RtiError(f"{path}: unreadable .rti type, size or basis line") from None
    if rti_type != HSH_TYPE or bands != 3 or k not in (4, 9):
        raise RtiError(f"{path}: reads HSH (type 3) with 3 bands and 4 or 9 terms, not type "
                       f"{rti_type}, {bands} bands, {k} terms")
    need = 8 * k + w * h * 3 * k
    if len(data) - pos < need:
        raise RtiError(f"{path}: truncated: {len(data) - pos} bytes after the header, {need} needed")
    scale = np.frombuffer(data, "<f4", k, pos).astype(np.float64)
    bias = np.frombuffer(data, "<f4", k, pos + 4 * k).astype(np.float64)
    raw = np.frombuffer(data, np.uint8, w * h * 3 * k, pos + 8 * k).reshape(h, w, 3, k)
    coef = QuantisedPlanes(raw, scale / 255.0, bias).decode()
    fit = imported_fit(f"hsh{round(k ** 0.5)}", hsh_from_rif(coef), None)
    return FittedFile(fit, 1.0, "rti", path, {"format": f"HSH {k} terms", "width": w,
                                              "height": h})
