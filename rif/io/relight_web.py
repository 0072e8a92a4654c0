"""relight / OpenLIME web folders: ``info.json`` and coefficient planes as JPEG.

Published description: the layout written by relight (CNR-ISTI Visual Computing Lab,
``relight-cli``) and read by OpenLIME's and relight's web viewers. ``info.json`` holds
``width``, ``height``, ``format: "jpg"``, ``type`` (``ptm``, ``hsh``, ``bilinear``),
``colorspace`` (``lrgb``, ``rgb``, ``mrgb``), ``nplanes``, ``quality``, ``lights`` (the
capture's directions, flattened), ``materials: [{"scale": [...], "bias": [...]}]`` one
pair per plane, and for ``bilinear`` ``resolution`` and ``basis``. Plane ``p`` is channel
``p % 3`` of ``plane_{p // 3}.jpg`` (rows from the top); its value is
``(raw / 255 - bias) * scale * 255``, in display units 0..255.

- ``ptm``/``lrgb``: planes 0-2 the RGB colour (bytes, scale 1, bias 0), then the six
  PTM terms in relight's order ``1, x, y, x^2, xy, y^2``; a pixel shows
  ``L * RGB / 255``.
- ``ptm``/``rgb``: 18 planes, term ``p // 3`` (same order), channel ``p % 3``.
- ``hsh``/``rgb``: ``3 K`` planes, term ``p // 3`` in RTIViewer's HSH order (``rif.io.rti``).
- ``bilinear``/``mrgb``: an ``R x R`` octahedral grid of directions
  (``rif.recover.octahedral``); the per-pixel ``3 R^2`` node values are compressed to
  ``nplanes`` principal components. ``basis`` holds ``(nplanes + 1) x R^2 x 3`` numbers,
  index ``(p R^2 + node) 3 + k``: ``p = 0`` the mean (floats), ``p >= 1`` component
  ``p - 1`` as bytes ``127 + range_{p-1} * v`` (``materials[0].range``). The colour is
  ``mean + sum_p plane_p * component_p``, bilinearly interpolated over the nodes.

rif adds a ``rif`` object (``i_max``, ``gain``, ``centre``) so that its own reader
returns the field's units and can place point lights from the object centre.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image

from rif.errors import InputError
from rif.io.planes import QuantisedPlanes, encode_planes, relight_json_code
from rif.io.ptm import ptm_planes
from rif.io.rti import basis_peak, hsh_from_rif
from rif.io.rtifile import NO_CENTRE, FittedFile, imported_fit
from rif.recover.baselines import BaselineFit, to_local
from rif.recover.octahedral import BilinearFit

TYPES = ("ptm", "hsh", "bilinear")
QUALITY = 100  # JPEG quality; planes are written 4:4:4 and in RGB (no YCbCr)
RELIGHT_PTM_ORDER = [5, 3, 4, 0, 2, 1]  # relight term j is rif's a_{ORDER[j]}
RIF_FROM_RELIGHT_PTM = np.argsort(RELIGHT_PTM_ORDER)
DEFAULT_PLANES = 9


class RelightError(InputError):
    """A relight folder that cannot be read or written; the message says why."""


def _replace_dir(tmp: Path, folder: Path) -> None:
    """Move a finished temporary folder into place; an older folder goes only then."""
    if folder.exists():
        old = folder.with_name(f".{folder.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        folder.rename(old)
        tmp.rename(folder)
        shutil.rmtree(old, ignore_errors=True)
    else:
        tmp.rename(folder)


def _write_jpegs(tmp: Path, planes: np.ndarray, quality: int) -> np.ndarray:
    """Planes uint8 ``(H, W, P)`` into ``plane_i.jpg``; the worst byte error per plane."""
    h, w, p = planes.shape
    padded = np.concatenate([planes, np.zeros((h, w, -p % 3), np.uint8)], axis=-1)
    errors = np.zeros(p)
    for i in range(padded.shape[-1] // 3):
        path = tmp / f"plane_{i}.jpg"
        # Stored as RGB (Adobe transform 0), no YCbCr, as relight's own encoder does: the
        # three planes of a JPEG do not leak into each other through the colour transform.
        Image.fromarray(padded[..., 3 * i: 3 * i + 3]).save(path, "JPEG", quality=quality,
                                                           subsampling=0, keep_rgb=True)
        back = np.asarray(Image.open(path).convert("RGB"), np.int16)
        for k in range(3):
            if 3 * i + k < p:
                errors[3 * i + k] = np.abs(back[..., k] - planes[..., 3 * i + k]).max()
    return errors


def _ptm_planes(fit: BaselineFit, gain: float):
    coef, rgb = ptm_planes(fit, gain)
    if rgb is not None:
        values = coef[..., RELIGHT_PTM_ORDER]
        return "lrgb", values, rgb, np.abs(coef).sum(axis=-1).max()
    values = coef[..., RELIGHT_PTM_ORDER].transpose(0, 1, 3, 2)  # (H, W, term, channel)
    return "rgb", values.reshape(*values.shape[:2], 18), None, None


def _hsh_planes(fit: BaselineFit, gain: float):
    coef = fit.coefficients.astype(np.float64) * gain
    coef = np.repeat(coef, 3, axis=2) if coef.shape[2] == 1 else coef
    values = hsh_from_rif(coef).transpose(0, 1, 3, 2)  # (H, W, term, channel)
    return "rgb", values.reshape(*values.shape[:2], -1), None, None


def compress_bilinear(fit: BilinearFit, gain: float, nplanes: int):
    """PCA of the per-pixel node values (display units): ``(mean (3 R^2,), components
    (P, 3 R^2) with byte-quantised entries, basis bytes, ranges, plane values (H, W, P))``."""
    h, w, c, n = fit.coefficients.shape
    x = np.repeat(fit.coefficients, 3, axis=2) if c == 1 else fit.coefficients
    x = (x.astype(np.float64) * gain).transpose(0, 1, 3, 2).reshape(h * w, n * 3)
    mean = x.mean(axis=0)
    _, _, vt = np.linalg.svd(x - mean, full_matrices=False)
    v = vt[: min(nplanes, vt.shape[0])]
    v = np.concatenate([v, np.zeros((nplanes - len(v), n * 3))]) if len(v) < nplanes else v
    peak = np.abs(v).max(axis=1)
    ranges = np.where(peak > 0, 127.0 / np.where(peak > 0, peak, 1.0), 1.0)
    codes = np.rint(127.0 + ranges[:, None] * v)
    comp = (codes - 127.0) / ranges[:, None]
    planes = np.linalg.lstsq(comp.T, (x - mean).T, rcond=None)[0].T
    return mean, comp, codes, ranges, planes.reshape(h, w, nplanes)


def bilinear_from_components(fit: BilinearFit, mean, comp, planes, gain: float) -> BilinearFit:
    """The node values ``mean + planes @ comp`` back in the fit's units (a BilinearFit)."""
    h, w = planes.shape[:2]
    n = fit.terms
    x = (mean + planes.reshape(h * w, -1) @ comp).reshape(h, w, n, 3).transpose(0, 1, 3, 2)
    c = fit.coefficients.shape[2]
    x = x[:, :, :1] if c == 1 else x
    return BilinearFit("bilinear", (x / gain).astype(np.float32), None, fit.direction_mode,
                       fit.centre, fit.points, fit.own_point, resolution=fit.resolution)


def write_relight(folder: str | os.PathLike, fit: BaselineFit, gain: float, *, i_max: float,
                  lights: np.ndarray, nplanes: int = DEFAULT_PLANES,
                  quality: int = QUALITY) -> dict:
    """Write ``fit`` as a relight web folder (replaced whole, atomically).

    ``fit``: a ``ptm-*``, ``hsh*`` or ``BilinearFit``; ``gain`` to display units;
    ``lights`` float ``(L, 3)`` local capture directions for ``info.json``. Returns the
    format facts, ``declared_error`` (greylevels: plane rounding plus the JPEG byte error
    measured on the written planes) and, for ``bilinear``, ``compressed``: the
    BilinearFit the planes encode before their 8-bit rounding.
    """
    folder = Path(folder)
    info = {"width": int(fit.coefficients.shape[1]), "height": int(fit.coefficients.shape[0]),
            "format": "jpg", "quality": quality}
    extra, weights_peak, rgb, lum_peak, compressed = {}, None, None, None, None
    if fit.model.startswith("ptm"):
        info["type"] = "ptm"
        colorspace, values, rgb, lum_peak = _ptm_planes(fit, gain)
        weights_peak = np.ones(values.shape[-1])
    elif fit.model.startswith("hsh"):
        info["type"], (colorspace, values, _, _) = "hsh", _hsh_planes(fit, gain)
        weights_peak = np.repeat(np.abs(hsh_from_rif(basis_peak(int(fit.model[3:])))), 3)
    elif isinstance(fit, BilinearFit):
        info["type"], colorspace = "bilinear", "mrgb"
        mean, comp, codes, ranges, values = compress_bilinear(fit, gain, nplanes)
        compressed = bilinear_from_components(fit, mean, comp, values, gain)
        weights_peak = np.abs(comp).max(axis=1)  # bilinear weights sum to 1
        basis = np.concatenate([mean, codes.ravel()])
        extra = {"resolution": fit.resolution, "basis": [float(b) for b in basis]}
    else:
        raise RelightError(f"relight folders hold ptm, hsh or bilinear, not {fit.model}")
    q = encode_planes(values, "relight")
    scale, bias = relight_json_code(q)
    raw = q.raw
    if rgb is not None:
        raw = np.concatenate([rgb, raw], axis=-1)
        scale, bias = [1.0, 1.0, 1.0, *scale], [0.0, 0.0, 0.0, *bias]
    material = {"scale": scale, "bias": bias}
    if compressed is not None:
        material["range"] = [float(r) for r in ranges]
    info.update(colorspace=colorspace, nplanes=int(raw.shape[-1]), materials=[material],
                lights=[float(x) for x in np.asarray(lights, np.float64).ravel()], **extra,
                rif={"i_max": i_max, "gain": gain, "centre": [float(x) for x in fit.centre]
                     if np.all(np.isfinite(fit.centre)) else None})
    parent = folder.parent if str(folder.parent) else Path(".")
    if not parent.is_dir():
        raise RelightError(f"cannot write {folder}: folder {parent} does not exist")
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=parent))
    try:
        errors = _write_jpegs(tmp, raw, quality)
        (tmp / "info.json").write_text(json.dumps(info))
        _replace_dir(tmp, folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    coef_err = errors[-q.raw.shape[-1]:]
    declared = float((q.step * (0.5 + coef_err) * weights_peak).sum())
    if lum_peak is not None:  # L * RGB / 255 with the RGB bytes off by up to e + 1/2
        declared = declared * (1 + (0.5 + errors[:3].max()) / 255) + \
            float(lum_peak) * (0.5 + errors[:3].max()) / 255
    return {"type": info["type"], "colorspace": colorspace, "nplanes": info["nplanes"],
            "jpeg_quality": quality, "jpeg_max_byte_error": float(errors.max()),
            "declared_error": declared, "compressed": compressed}


def _read_planes(folder: Path, info: dict) -> np.ndarray:
    """uint8 ``(H, W, nplanes)`` from the plane JPEGs."""
    n, h, w = int(info["nplanes"]), int(info["height"]), int(info["width"])
    out = []
    for i in range((n - 1) // 3 + 1):
        path = folder / f"plane_{i}.jpg"
        if not path.is_file():
            raise RelightError(f"{folder}: missing {path.name} ({n} planes)")
        img = np.asarray(Image.open(path).convert("RGB"))
        if img.shape[:2] != (h, w):
            raise RelightError(f"{path}: {img.shape[1]}x{img.shape[0]}, info.json says {w}x{h}")
        out.append(img)
    return np.concatenate(out, axis=-1)[..., :n]


def _decode(info: dict, planes: np.ndarray) -> tuple[np.ndarray, list]:
    mat = info["materials"][0]
    scale, bias = np.asarray(mat["scale"], np.float64), np.asarray(mat["bias"], np.float64)
    q = QuantisedPlanes(planes, scale, -255.0 * bias * scale)
    return q.decode(), mat.get("range", [])


def read_relight(folder: str | os.PathLike) -> FittedFile:
    """Read a relight folder (``ptm``/``lrgb``|``rgb``, ``hsh``/``rgb``, ``bilinear``/``mrgb``)."""
    folder = Path(folder)
    try:
        info = json.loads((folder / "info.json").read_text())
    except FileNotFoundError:
        raise RelightError(f"{folder}: no info.json: not a relight folder") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RelightError(f"{folder}/info.json: not JSON ({exc})") from None
    kind, space = info.get("type"), info.get("colorspace")
    values, ranges = _decode(info, _read_planes(folder, info))
    h, w = values.shape[:2]
    chroma = None
    if (kind, space) == ("ptm", "lrgb"):
        coef, chroma = values[..., 3:9][..., RIF_FROM_RELIGHT_PTM] / 255.0, values[..., :3] / 255
        model = "ptm-lrgb"
    elif (kind, space) == ("ptm", "rgb"):
        coef = values.reshape(h, w, 6, 3).transpose(0, 1, 3, 2)[..., RIF_FROM_RELIGHT_PTM] / 255
        model = "ptm-rgb"
    elif (kind, space) == ("hsh", "rgb"):
        k = values.shape[-1] // 3
        coef = hsh_from_rif(values.reshape(h, w, k, 3).transpose(0, 1, 3, 2)) / 255.0
        model = f"hsh{round(k ** 0.5)}"
    elif (kind, space) == ("bilinear", "mrgb"):
        model, coef = "bilinear", _bilinear_nodes(info, values, ranges) / 255.0
    else:
        raise RelightError(f"{folder}: reads ptm (lrgb, rgb), hsh (rgb) and bilinear (mrgb), "
                           f"not {kind}/{space}")
    rif = info.get("rif") or {}
    gain, i_max = float(rif.get("gain", 255.0)), float(rif.get("i_max", 1.0))
    coef = coef * (255.0 / gain)
    if model == "bilinear":
        fit = BilinearFit(model, coef.astype(np.float32), None, "centre", NO_CENTRE,
                          resolution=int(info["resolution"]))
    else:
        fit = imported_fit(model, coef, chroma)
    if rif.get("centre") is not None:
        fit = replace(fit, centre=np.asarray(rif["centre"], np.float64))
    return FittedFile(fit, i_max, "relight", folder, {
        "type": kind, "colorspace": space, "nplanes": int(info["nplanes"]),
        "units": "rif" if rif else "display"})


def _bilinear_nodes(info: dict, values: np.ndarray, ranges) -> np.ndarray:
    """Node values ``(H, W, 3, R^2)`` of an mrgb bilinear folder (display units)."""
    r = int(info["resolution"])
    n, p = r * r, values.shape[-1]
    basis = np.asarray(info["basis"], np.float64).reshape(p + 1, n * 3)
    comp = (basis[1:] - 127.0) / np.asarray(ranges, np.float64)[:, None]
    h, w = values.shape[:2]
    x = basis[0] + values.reshape(h * w, p) @ comp
    return x.reshape(h, w, n, 3).transpose(0, 1, 3, 2)


def local_capture_directions(lights_world: np.ndarray, centre: np.ndarray | None) -> np.ndarray:
    """Unit local directions of capture lights (positions seen from ``centre``, or
    directions when ``centre`` is None), for ``info.json``'s ``lights``."""
    d = np.asarray(lights_world, np.float64)
    d = d - centre if centre is not None else d
    return to_local(d / np.linalg.norm(d, axis=-1, keepdims=True))
