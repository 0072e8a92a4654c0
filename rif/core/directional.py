"""Directional fields: a light grid over the plane at infinity (paper Sec. 7).

A directional field (``Field.light_kind == "directional"``) samples lights at infinity.
Its grid coordinates are ``(u, v) = (w_x / -w_z, w_y / -w_z)`` for the unit direction
``w`` towards the light (``w_z < 0``): where the ray from the origin along ``w`` meets the
plane ``z = -1``. Its samples have unit irradiance, ``E = rho (N·w)``. So:

- a novel directional light ``w`` is pure bilinear interpolation at its ``(u, v)`` times
  its irradiance scale: no depth;
- a novel point light ``L`` at a surface point ``A`` reads the field at the direction of
  ``L - A``, ``(u, v) = (L - A)_xy / (A_z - L_z)``, with gain ``1 / |AL|^2``; it needs
  ``A`` (depth) and lights only points it is in front of (``L_z < A_z``).

Outside the grid the ``clamp`` policy reads the edge sample, whose irradiance is 1 like
every sample's, so the gain stays ``1 / |AL|^2`` (unlike a point field, where the edge
sample's own falloff has to be undone).
"""

from __future__ import annotations

import numpy as np

from rif.core.field import LightGrid
from rif.core.lights import DirectionalLight, Light, LightError, PointLight


def direction_coords(direction) -> np.ndarray:
    """Grid coordinates ``(u, v)`` of directions towards the light, float64 ``(..., 2)``.

    ``direction`` ``(..., 3)``, any length, ``z < 0``.
    """
    w = np.asarray(direction, np.float64)
    if np.any(~(w[..., 2] < 0)):
        raise LightError("a direction on a directional field's grid must point to z < 0")
    return w[..., :2] / -w[..., 2:3]


def coords_direction(u, v) -> np.ndarray:
    """The unit direction towards the light of grid coordinates ``(u, v)``, float64
    ``(..., 3)`` (the inverse of :func:`direction_coords`)."""
    u, v = np.broadcast_arrays(np.asarray(u, np.float64), np.asarray(v, np.float64))
    w = np.stack([u, v, -np.ones_like(u)], axis=-1)
    return w / np.linalg.norm(w, axis=-1, keepdims=True)


def directions_seen(grid: LightGrid, centre) -> tuple[tuple[float, float], tuple[float, float]]:
    """The ``(u, v)`` ranges of the directions from ``centre`` (a point at ``z > 0``) to
    the corners of a qr-plane grid of light positions: the part of the plane at
    infinity those lights cover, seen from there."""
    cx, cy, cz = (float(x) for x in centre)
    if not cz > 0:
        raise LightError(f"the centre must lie beyond the qr plane (z > 0), not z = {cz}")
    (qa, qb), (ra, rb) = grid.q_range, grid.r_range
    return ((qa - cx) / cz, (qb - cx) / cz), ((ra - cy) / cz, (rb - cy) / cz)


def grid_query(light: Light, light_kind: str) -> tuple[float, float] | None:
    """The grid point a light reads without depth, or None if it needs depth.

    On a point field: an on-plane point light's ``(q, r)``; on a directional field: a
    directional light's ``(u, v)``.
    """
    if light_kind == "directional":
        if isinstance(light, DirectionalLight):
            u, v = direction_coords(light.direction)
            return float(u), float(v)
        return None
    if isinstance(light, PointLight) and light.on_plane:
        return light.position[0], light.position[1]
    return None


def point_query(points: np.ndarray, light: PointLight) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where a point light reads a directional field from each surface point.

    ``points`` float64 ``(H, W, 3)``. Returns ``(uv, gain, lit)``: the direction of
    ``L - A`` as grid coordinates ``(H, W, 2)``, the gain ``1 / |AL|^2`` ``(H, W)`` and
    where the light is in front of the point (``L_z < A_z``), the only points it lights.
    """
    if not isinstance(light, PointLight):
        raise LightError(f"{light!r} needs no depth on a directional field")
    lpos = np.asarray(light.position)
    delta = lpos - points
    gap = -delta[..., 2]  # A_z - L_z
    lit = gap > 0
    d2 = np.sum(delta * delta, axis=-1)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        uv = np.where(lit[..., None], delta[..., :2] / np.where(lit, gap, 1.0)[..., None], 0.0)
        gain = np.where(lit & (d2 > 0), 1.0 / np.where(d2 > 0, d2, 1.0), 0.0)
    return uv, gain, lit


__all__ = ["coords_direction", "direction_coords", "directions_seen", "grid_query", "point_query"]
