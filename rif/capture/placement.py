"""Where a capture's lights are, in the world frame, and the 2D coordinates a grid is built on.

A light file gives one vector per image, already in the world frame
(:func:`rif.capture.lightfile.lp_to_world`). They are read as:

- ``positions`` (``--lights positions``): world positions ``centre + v``; they must lie
  on a plane ``z = const`` (within ``plane_tolerance`` of their extent), which becomes
  the field's qr plane;
- ``directions`` (``--lights directions``, the usual ``.lp``): unit directions from the
  object centre ``centre`` towards the light (``w_z < 0``: lights on the camera's side),
  then one of:
  - ``light_plane = Z``: the point where the ray from ``centre`` along ``w`` meets the
    plane ``z = Z`` (a point light there);
  - ``dome_radius = R``: the point ``centre + R w`` on the dome; the dome is resampled
    as directions (a directional field; each image scaled by ``R^2`` to unit irradiance
    at the centre) or on its tangent plane ``z = centre_z - R`` (each light moved along
    its ray onto that plane, the image scaled by ``(t / R)^2`` so the irradiance at the
    centre is kept, ``t`` the distance to the moved light);
  - neither: directions, a directional field over ``(u, v) = (w_x / -w_z, w_y / -w_z)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rif.core.field import LightGrid
from rif.errors import InputError

LIGHT_MODES = ("positions", "directions")
DOME_MODES = ("directions", "tangent")
PLANE_TOLERANCE = 1e-3  # lights within this fraction of their extent of one plane are "on" it
LATTICE_TOLERANCE = 1e-3  # coordinates within this fraction of the spacing of a lattice node are on it


class PlacementError(InputError):
    """Lights that cannot be placed as asked."""


@dataclass(frozen=True, eq=False)
class Placement:
    """The lights of a capture.

    ``kind`` "point" (``coords`` are world ``(x, y)`` on the plane ``z = plane_z``) or
    "directional" (``coords`` are ``(u, v)``); ``coords`` float64 ``(N, 2)``; ``gain``
    float64 ``(N,)``, the factor each image is multiplied by to make it a unit-light
    sample (1 except for domes); ``how`` a one-line description; ``i_max_scale`` the
    factor on ``I_max`` that keeps greylevels those of the capture (``R^2`` for a dome
    read as directions: its unit-irradiance samples are ``R^2`` times the images).
    """

    kind: str
    coords: np.ndarray
    plane_z: float
    gain: np.ndarray
    how: str
    i_max_scale: float = 1.0


def _unit_directions(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=1)
    if np.any(~(n > 0)):
        raise PlacementError(f"light {int(np.argmax(~(n > 0)))} has a zero direction vector")
    w = v / n[:, None]
    behind = np.nonzero(w[:, 2] >= 0)[0]
    if behind.size:
        raise PlacementError(f"{behind.size} light directions point away from the camera (lp z <= 0, first: "
                             f"light {behind[0]}); directions must come from the camera's side")
    return w


def uv_of(w: np.ndarray) -> np.ndarray:
    """Plane-at-infinity coordinates ``(w_x / -w_z, w_y / -w_z)`` of directions ``(N, 3)``."""
    return w[:, :2] / -w[:, 2:3]


def place_lights(vectors: np.ndarray, mode: str, centre=(0.0, 0.0, 0.0), light_plane: float | None = None,
                 dome_radius: float | None = None, dome_as: str = "directions",
                 plane_tolerance: float = PLANE_TOLERANCE) -> Placement:
    """Read the light file's world ``vectors`` ``(N, 3)`` as asked (see the module doc)."""
    if mode not in LIGHT_MODES:
        raise PlacementError(f"--lights must be one of {LIGHT_MODES}, not {mode!r}")
    if dome_as not in DOME_MODES:
        raise PlacementError(f"--dome-as must be one of {DOME_MODES}, not {dome_as!r}")
    if light_plane is not None and dome_radius is not None:
        raise PlacementError("give --light-plane or --dome-radius, not both")
    c = np.asarray(centre, np.float64)
    n = len(vectors)
    if mode == "positions":
        if light_plane is not None or dome_radius is not None:
            raise PlacementError("--light-plane and --dome-radius apply to --lights directions")
        return _planar(c + vectors, plane_tolerance, "positions from the light file")
    w = _unit_directions(vectors)
    if light_plane is not None:
        t = (light_plane - c[2]) / w[:, 2]
        if np.any(t <= 0):
            raise PlacementError(f"--light-plane {light_plane:g} is not between the centre (z = {c[2]:g}) and "
                                 "the lights: it must lie on the camera's side of the centre (smaller z)")
        return _planar(c + t[:, None] * w, plane_tolerance, f"directions meeting the plane z = {light_plane:g}")
    if dome_radius is not None:
        if not (math.isfinite(dome_radius) and dome_radius > 0):
            raise PlacementError(f"--dome-radius must be > 0, not {dome_radius}")
        if dome_as == "directions":
            return Placement("directional", uv_of(w), 0.0, np.full(n, dome_radius**2),
                             f"dome of radius {dome_radius:g} treated as directions", dome_radius**2)
        z = c[2] - dome_radius
        t = -dome_radius / w[:, 2]
        p = c + t[:, None] * w
        return Placement("point", p[:, :2], z, (t / dome_radius) ** 2,
                         f"dome of radius {dome_radius:g} on its tangent plane z = {z:g}")
    return Placement("directional", uv_of(w), 0.0, np.ones(n), "directions (plane at infinity)")


def _planar(p: np.ndarray, tolerance: float, how: str) -> Placement:
    extent = float(np.ptp(p[:, :2], axis=0).max()) if len(p) > 1 else 0.0
    spread = float(np.ptp(p[:, 2]))
    if not extent > 0:
        raise PlacementError("all lights are at one point: nothing to build a grid on")
    if spread > tolerance * extent:
        raise PlacementError(f"the lights are not on a plane z = const: their z spans {spread:.4g} "
                             f"(more than {tolerance:g} x their extent {extent:.4g}); give --lights directions "
                             "with --light-plane or --dome-radius, or check the light file")
    return Placement("point", p[:, :2].copy(), float(np.median(p[:, 2])), np.ones(len(p)), how)


def _axis_nodes(x: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Regular nodes ``x0 + k dx`` the values ``x`` sit on (each within ``tol * dx``), and
    each value's node index; None if they do not form a regular 1D lattice."""
    order = np.sort(x)
    gaps = np.diff(order)
    span = order[-1] - order[0]
    if not span > 0:
        return None
    big = gaps[gaps > tol * span]
    if big.size == 0:
        return None
    dx = float(np.median(big))
    k = np.rint((x - order[0]) / dx)
    count = int(k.max()) + 1
    dx = span / (count - 1) if count > 1 else dx
    if count < 2 or np.max(np.abs(x - order[0] - k * dx)) > tol * dx:
        return None
    return np.array([order[0], dx, count]), k.astype(np.int64)


def regular_lattice(coords: np.ndarray, tol: float = LATTICE_TOLERANCE) -> tuple[LightGrid, np.ndarray] | None:
    """The regular grid ``coords`` ``(N, 2)`` fill exactly once each, and each light's flat
    index ``j * nq + i``; None if they are not a full regular lattice."""
    qa, ra = _axis_nodes(coords[:, 0], tol), _axis_nodes(coords[:, 1], tol)
    if qa is None or ra is None:
        return None
    (q0, dq, nq), ki = qa
    (r0, dr, nr), kj = ra
    flat = kj * int(nq) + ki
    if int(nq) * int(nr) != len(coords) or len(np.unique(flat)) != len(coords):
        return None
    return LightGrid(float(q0), float(dq), int(nq), float(r0), float(dr), int(nr)), flat
