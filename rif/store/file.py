"""The compressed field file (``.rifz``): a pack file (:mod:`rif.io.packfile`).

Header (JSON): ``format`` ("rif-compressed-field"), ``version`` (1), ``grid``
``{q0, dq, nq, r0, dr, nr}``, ``camera`` ``{K, R, C, width, height}`` (OpenCV
intrinsics, camera-to-world rotation and centre), ``i_max``, ``light_kind``,
``channels``, ``units``, ``qr_plane``, ``meta``, ``codec`` ``{name, params}`` (the
codec's parameters, e.g. block sizes, steps, ranks) and ``certificate``
``{max_added_error, measured_max, measured_p99, measured_mean, samples, attempts,
coded_target}`` in greylevels. Blobs: the codec's streams under ``codec/<name>``,
and ``depth`` (zstd of float32 ``(H, W)``) and ``mask`` (zstd of packed bits) when
the field has them. The uncompressed OpenEXR field stays the interchange format
(``rif compress`` reads one; :meth:`CompressedField.decoded` gives one back).
"""

from __future__ import annotations

import os

import numpy as np

from rif.core.field import CHANNELS_BY_COUNT, Camera, FieldError, LightGrid
from rif.io.fieldfile import QR_PLANE, UNITS
from rif.io.packfile import PackFileError, read_pack, write_pack
from rif.store.certify import CODECS, Certificate
from rif.store.codec import Coded
from rif.store.compressed import CompressedField
from rif.store.entropy import pack_array, unpack_array

FORMAT = "rif-compressed-field"
VERSION = 1
SUFFIX = ".rifz"
_GRID_KEYS = ("q0", "dq", "nq", "r0", "dr", "nr")


def write_compressed(path: str | os.PathLike, cf: CompressedField) -> None:
    """Write ``cf`` to ``path`` atomically (an existing file survives any failure)."""
    g, cam = cf.grid, cf.camera
    header = {
        "format": FORMAT, "version": VERSION,
        "grid": {k: getattr(g, k) for k in _GRID_KEYS},
        "camera": {"K": cam.K.tolist(), "R": cam.R.tolist(), "C": cam.C.tolist(),
                   "width": cam.width, "height": cam.height},
        "i_max": cf.i_max, "light_kind": cf.light_kind, "channels": ",".join(cf.channels),
        "units": UNITS, "qr_plane": QR_PLANE, "meta": cf.meta,
        "codec": {"name": cf.coded.codec, "params": cf.coded.params},
        "certificate": cf.certificate.as_dict(),
    }
    blobs = {f"codec/{name}": data for name, data in cf.coded.streams.items()}
    if cf.depth is not None:
        blobs["depth"] = pack_array(np.asarray(cf.depth, np.float32))
    if cf.mask is not None:
        blobs["mask"] = pack_array(np.packbits(np.asarray(cf.mask, bool).reshape(-1)))
    write_pack(path, header, blobs)


def read_compressed(path: str | os.PathLike) -> CompressedField:
    """Read a compressed field file; every problem is a one-line PackFileError."""
    header, blobs = read_pack(path)
    if header.get("format") != FORMAT:
        raise PackFileError(f"{path}: not a compressed rif field (format {header.get('format')!r})")
    if header.get("version") != VERSION:
        raise PackFileError(f"{path}: compressed field version {header.get('version')!r} is not "
                            f"supported (this rif reads {VERSION})")
    try:
        g, cam = header["grid"], header["camera"]
        grid = LightGrid(*(g[k] for k in _GRID_KEYS))
        camera = Camera(np.array(cam["K"], float), np.array(cam["R"], float), np.array(cam["C"], float),
                        cam["width"], cam["height"])
        codec = header["codec"]
        certificate = Certificate(**header["certificate"])
        channels = tuple(header["channels"].split(","))
        shape = tuple(codec["params"]["shape"])
    except (KeyError, TypeError, ValueError, FieldError) as exc:
        raise PackFileError(f"{path}: malformed header ({' '.join(str(exc).split())})") from None
    if codec["name"] not in CODECS:
        raise PackFileError(f"{path}: unknown codec {codec['name']!r}; known: {', '.join(CODECS)}")
    h, w = camera.height, camera.width
    if channels not in CHANNELS_BY_COUNT.values() or shape != (grid.nr, grid.nq, h, w, len(channels)):
        raise PackFileError(f"{path}: the codec's samples shape {shape} does not match the grid, "
                            f"camera and channels {channels}")
    streams = {name[len("codec/"):]: data for name, data in blobs.items() if name.startswith("codec/")}
    try:
        depth = unpack_array(blobs["depth"], np.float32, (h, w)) if "depth" in blobs else None
        mask = (np.unpackbits(unpack_array(blobs["mask"], np.uint8, ((h * w + 7) // 8,)))[:h * w]
                .reshape(h, w).astype(bool) if "mask" in blobs else None)
    except Exception as exc:
        raise PackFileError(f"{path}: corrupt depth or mask ({' '.join(str(exc).split())})") from None
    cf = CompressedField(Coded(codec["name"], codec["params"], streams), certificate, grid, camera,
                         float(header["i_max"]), depth, mask, header.get("meta", {}),
                         header.get("light_kind", "point"))
    try:
        cf.reader  # noqa: B018 -- built now (and cached) so a corrupt payload is reported here
    except Exception as exc:
        raise PackFileError(f"{path}: corrupt {codec['name']} payload ({' '.join(str(exc).split())})") from None
    return cf
