"""The capture camera: intrinsics from ``--K``, ``--fov`` or EXIF focal length + sensor width.

Pixel centres are at integer coordinates (OpenCV): pixel ``(u, v)`` (column, row from the
top) has its centre at ``(u, v)``, so an image of ``W x H`` pixels has its centre at
``((W - 1) / 2, (H - 1) / 2)``, the principal point when none is given. The camera
looks along world ``+z`` (``R = I``) from its centre ``C``.
"""

from __future__ import annotations

import math

import numpy as np

from rif.core.field import Camera
from rif.errors import InputError


class CameraSpecError(InputError):
    """Camera options that cannot be used."""


def parse_floats(text: str, n: int, what: str) -> tuple[float, ...]:
    """``n`` comma-separated finite numbers, e.g. ``--K 800,800,511.5,383.5``."""
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n or not all(math.isfinite(x) for x in values):
        raise CameraSpecError(f"{what} needs {n} comma-separated numbers, not {text!r}")
    return values


def capture_camera(width: int, height: int, *, K: tuple | None = None, fov_deg: float | None = None,
                   focal_mm: float | None = None, sensor_width_mm: float | None = None,
                   centre: tuple = (0.0, 0.0, 0.0)) -> tuple[Camera, str]:
    """The camera of a ``width x height`` capture and which input set it.

    Priority: ``K = (fx, fy, cx, cy)`` in pixels; else ``fov_deg`` (horizontal field of
    view); else ``focal_mm`` (EXIF) with ``sensor_width_mm``. Square pixels and the
    image centre as principal point unless ``K`` says otherwise.
    """
    if K is not None:
        fx, fy, cx, cy = K
        source = "K"
    elif fov_deg is not None:
        if not 0 < fov_deg < 180:
            raise CameraSpecError(f"--fov must be in (0, 180) degrees, not {fov_deg}")
        fx = fy = 0.5 * width / math.tan(math.radians(fov_deg) / 2)
        cx, cy, source = (width - 1) / 2, (height - 1) / 2, "fov"
    elif focal_mm is not None and sensor_width_mm is not None:
        if not (focal_mm > 0 and sensor_width_mm > 0):
            raise CameraSpecError(f"focal length and sensor width must be > 0, not {focal_mm}, {sensor_width_mm}")
        fx = fy = focal_mm / sensor_width_mm * width
        cx, cy, source = (width - 1) / 2, (height - 1) / 2, "exif focal length + --sensor-width"
    else:
        hint = " (the images' EXIF has a focal length: add --sensor-width MM)" if focal_mm else ""
        raise CameraSpecError("give the camera: --K fx,fy,cx,cy, --fov DEG, or EXIF focal length with "
                              f"--sensor-width MM{hint}")
    if not (fx > 0 and fy > 0):
        raise CameraSpecError(f"focal lengths fx, fy must be > 0, not {fx}, {fy}")
    k = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return Camera(k, np.eye(3), np.asarray(centre, np.float64), width, height), source
