"""Per-pixel samples on an octahedral grid of light directions, interpolated bilinearly.

This is relight/OpenLIME's ``bilinear`` basis, the closest peer of the RIF: the light
hemisphere is unfolded onto a square by the octahedral map rotated by 45 degrees,
``x = (lu + lv) / s``, ``y = (lv - lu) / s``, ``s = |lu| + |lv| + |lw|`` (local frame of
``rif.recover.baselines``: ``u`` right, ``v`` up, ``w`` towards the camera), and sampled on
an ``R x R`` grid over ``[-1, 1]^2`` (node ``(i, j)``, index ``i + j R``). A pixel's value
under a light is the bilinear interpolation of its four nodes around ``(x, y)``.

``resample_field`` fills the grid from a field: for a point-light field, the RIF's own
directional relighting through the field's depth (``E(q*) t^2``, unit irradiance: the
same irradiance-normalised value PTM/HSH fit); for a directional field, its grid over
``(u, v) = (w_x / -w_z, w_y / -w_z)`` interpolated at each node's direction (no depth).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rif.core.field import Field
from rif.core.lights import DirectionalLight
from rif.core.relight import relight, surface_points
from rif.errors import InputError
from rif.recover.baselines import LOCAL_FROM_WORLD, BaselineFit, object_centre

# Grid nodes on the horizon (|x| or |y| = 1) have w = 0; directional lights need w > 0.
MIN_W = 1e-3


def node_directions(resolution: int) -> np.ndarray:
    """Unit local directions of the grid nodes, float64 ``(R*R, 3)``, index ``i + j R``."""
    g = np.linspace(-1.0, 1.0, resolution)
    x, y = np.meshgrid(g, g)  # x varies along i (columns), y along j
    u, v = (x - y) / 2, (x + y) / 2
    w = np.maximum(1.0 - np.abs(u) - np.abs(v), MIN_W)
    d = np.stack([u, v, w], axis=-1).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def bilinear_basis(directions: np.ndarray, resolution: int) -> np.ndarray:
    """Interpolation weights of local ``directions`` ``(..., 3)`` on the grid: ``(..., R*R)``."""
    d = np.asarray(directions, np.float64)
    s = np.abs(d).sum(axis=-1)
    s = np.where(s > 0, s, 1.0)
    x = ((d[..., 0] + d[..., 1]) / s + 1) / 2 * (resolution - 1)
    y = ((d[..., 1] - d[..., 0]) / s + 1) / 2 * (resolution - 1)
    sx = np.clip(np.floor(x), 0, resolution - 2).astype(int)
    sy = np.clip(np.floor(y), 0, resolution - 2).astype(int)
    dx, dy = x - sx, y - sy
    out = np.zeros((*d.shape[:-1], resolution * resolution))
    for oi, oj, wgt in ((0, 0, (1 - dx) * (1 - dy)), (1, 0, dx * (1 - dy)),
                        (0, 1, (1 - dx) * dy), (1, 1, dx * dy)):  # four distinct nodes
        np.put_along_axis(out, ((sx + oi) + (sy + oj) * resolution)[..., None], wgt[..., None], -1)
    return out


@dataclass(frozen=True, eq=False)
class BilinearFit(BaselineFit):
    """A ``BaselineFit`` whose basis is the octahedral grid's interpolation weights:
    ``coefficients`` float32 ``(H, W, C, R*R)`` are the per-pixel node values."""

    resolution: int = 8

    @property
    def terms(self) -> int:
        return self.resolution * self.resolution

    def basis(self, directions: np.ndarray) -> np.ndarray:
        return bilinear_basis(directions, self.resolution)


def resample_field(field: Field, resolution: int, *, centre=None) -> BilinearFit:
    """The field resampled on the ``resolution x resolution`` octahedral grid.

    Point-light fields need depth (their directional relighting goes through it); the
    directions then come from each pixel's surface point. Directional fields need none.
    """
    if int(resolution) != resolution or resolution < 2:
        raise InputError(f"octahedral grid resolution must be an integer >= 2, not {resolution}")
    world = node_directions(resolution) @ LOCAL_FROM_WORLD  # diagonal: its own inverse
    points = own = None
    if field.light_kind == "directional":  # directional lights read its grid directly
        mode = "capture"
        c_pt = object_centre(field, centre) if centre is not None or field.depth is not None \
            else np.full(3, np.nan)
    else:
        if field.depth is None:
            raise InputError("the bilinear export of a point-light field needs depth (the "
                             "field's Z channel) to relight it from directions")
        mode = "per-pixel"
        c_pt = object_centre(field, centre)
        a, own = surface_points(field)
        points = np.where(own[..., None], a, c_pt)
    values = np.stack([relight(field, [DirectionalLight(tuple(d))], policy="clamp",
                               dtype=np.float64).image for d in world])
    coef = np.moveaxis(values, 0, -1).astype(np.float32)  # (H, W, C, R*R)
    return BilinearFit("bilinear", coef, None, mode, c_pt, points, own, resolution=resolution)
