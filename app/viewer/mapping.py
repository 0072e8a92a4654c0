"""Where things are: the window layout, and the cursor-to-light mapping.

Layout: the panel is a fixed column on the right; the image is centred in the rest
of the window at an integer zoom (nearest-neighbour, so every field pixel is a block
of whole framebuffer pixels) or, when the window is smaller than the field, scaled
down to fit. Coordinates are framebuffer pixels with the origin at the top left;
window (cursor) coordinates are multiplied by the framebuffer scale (HiDPI).

Drag mapping: the selected point light goes to the point of its plane ``z = z_L``
(the qr plane, for an on-plane light) that the camera sees under the cursor: the
pixel's ray ``C + t R K^-1 (u, v, 1)`` meets ``z = z_L`` at
``t = (z_L - C_z) / d_z``. The default camera (docs/design.md §1) sits at ``z0 <= 0``
looking along ``+z``, so every ray meets an on-plane light's plane in front of it
(``t >= 0``). Why this one: it is the exact inverse of projecting the light, so the
light's marker stays under the cursor while it is dragged, for any camera pose; and
a light on the viewing ray lights the surface under the cursor head-on from the
viewer's side, so the highlight follows the cursor. A directional light points back
along the ray (``w = -d``), the same head-on rule. When the light's plane is not in
front of the camera (``z_L <= C_z``: on the camera's plane every ray meets it at the
camera centre, behind it no ray meets it) the drag says so and leaves the light;
the panel's qr map, which maps the plane directly, still moves it.

On a directional field (lights at infinity over a ``(u, v)`` grid, ``rif.core.directional``)
a directional light is dragged over the grid instead: the image rectangle maps linearly
onto the grid's ``(u, v)`` extent (left edge ``u0``, right edge ``u1``, top ``v0``, bottom
``v1``; ``u`` grows with world x, which is right in the image, and ``v`` with world y,
down), so one sweep across the image visits every sampled direction and the light
points towards the side of the scene under the cursor; its marker is drawn at the inverse
of that map. Point lights drag as on a point field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rif.core.directional import coords_direction, direction_coords
from rif.core.field import Camera, Field

from .state import MIN_DIRECTION_Z, LightState

PANEL_WIDTH = 340  # window units; the panel column on the right
# |C_z - z_L| below this (world units) leaves the drag undefined: every ray meets the
# plane at the camera centre, or at a point so far off that the light runs away.
PLANE_EPS = 1e-9


@dataclass(frozen=True)
class Layout:
    """The window's layout in framebuffer pixels (origin top left).

    ``image`` ``(x, y, zoom)``: the field's pixel ``(u, v)`` (centre at integer
    coordinates) covers ``[x + u*zoom, x + (u+1)*zoom)`` across and likewise down.
    """

    fb_width: int
    fb_height: int
    fb_scale: tuple[float, float]
    image_size: tuple[int, int]
    x: float
    y: float
    zoom: float
    panel_x: float

    @property
    def visible(self) -> bool:
        return self.zoom > 0 and self.fb_width > 0 and self.fb_height > 0

    @property
    def image_rect(self) -> tuple[int, int, int, int]:
        """``(x, y, width, height)`` of the drawn image, framebuffer pixels, top left."""
        w, h = self.image_size
        return (round(self.x), round(self.y), round(w * self.zoom), round(h * self.zoom))

    def viewport(self) -> tuple[int, int, int, int]:
        """The image rectangle as a GL viewport (origin bottom left)."""
        x, y, w, h = self.image_rect
        return (x, self.fb_height - (y + h), w, h)

    def window_to_image(self, x: float, y: float) -> tuple[float, float]:
        """Cursor (window units) -> field pixel coordinates ``(u, v)`` (centres integer)."""
        fx, fy = x * self.fb_scale[0], y * self.fb_scale[1]
        return ((fx - self.x) / self.zoom - 0.5, (fy - self.y) / self.zoom - 0.5)

    def image_to_window(self, u: float, v: float) -> tuple[float, float]:
        return ((self.x + (u + 0.5) * self.zoom) / self.fb_scale[0],
                (self.y + (v + 0.5) * self.zoom) / self.fb_scale[1])

    def over_image(self, x: float, y: float) -> bool:
        u, v = self.window_to_image(x, y)
        w, h = self.image_size
        return self.visible and -0.5 <= u < w - 0.5 and -0.5 <= v < h - 0.5


def compute_layout(window_size: tuple[int, int], fb_size: tuple[int, int],
                   image_size: tuple[int, int], panel_width: float = PANEL_WIDTH) -> Layout:
    """Lay out the image left of the panel column: integer zoom, or shrink to fit."""
    ww, wh = window_size
    fw, fh = fb_size
    scale = (fw / ww, fh / wh) if ww > 0 and wh > 0 else (1.0, 1.0)
    w, h = image_size
    area_w, area_h = fw - panel_width * scale[0], fh
    fit = min(area_w / w, area_h / h) if area_w > 0 and area_h > 0 else 0.0
    zoom = float(math.floor(fit)) if fit >= 1 else fit
    x = math.floor((area_w - w * zoom) / 2) if zoom > 0 else 0.0
    y = math.floor((area_h - h * zoom) / 2) if zoom > 0 else 0.0
    return Layout(fw, fh, scale, (w, h), float(x), float(y), zoom, max(0.0, area_w))


def pixel_ray(camera: Camera, u: float, v: float) -> np.ndarray:
    """The unit world direction of pixel ``(u, v)``'s ray, float64 ``(3,)``."""
    d = camera.R @ np.linalg.solve(camera.K, np.array([u, v, 1.0]))
    return d / np.linalg.norm(d)


def plane_point(camera: Camera, u: float, v: float, z: float = 0.0) -> tuple[float, float] | None:
    """The ``(q, r)`` where pixel ``(u, v)``'s ray meets the plane ``z``, or None when it
    does not meet it in front of the camera (or the camera lies on the plane)."""
    d = pixel_ray(camera, u, v)
    gap = z - camera.C[2]
    if abs(gap) < PLANE_EPS or d[2] == 0 or gap / d[2] <= 0:
        return None
    t = gap / d[2]
    return (float(camera.C[0] + t * d[0]), float(camera.C[1] + t * d[1]))


def direction_under(camera: Camera, u: float, v: float) -> tuple[float, float, float] | None:
    """The directional light that points back along pixel ``(u, v)``'s ray (``w = -d``),
    kept ``MIN_DIRECTION_Z`` from the horizon; None for a ray that looks away from the
    scene side (``d_z <= 0``)."""
    d = pixel_ray(camera, u, v)
    if d[2] <= 0:
        return None
    w = -d
    w[2] = min(w[2], -MIN_DIRECTION_Z)
    w /= np.linalg.norm(w)
    return (float(w[0]), float(w[1]), float(w[2]))


def grid_direction_under(field: Field, u: float, v: float) -> tuple[float, float, float]:
    """On a directional field: the direction whose grid coordinates are pixel ``(u, v)``
    mapped linearly from the image rectangle onto the grid's ``(u, v)`` extent."""
    g, (w, h) = field.grid, (field.camera.width, field.camera.height)
    (ua, ub), (va, vb) = g.q_range, g.r_range
    gu = ua + (u + 0.5) / w * (ub - ua)
    gv = va + (v + 0.5) / h * (vb - va)
    return tuple(float(x) for x in coords_direction(gu, gv))


def marker_pixel(field: Field, light: LightState) -> tuple[float, float] | None:
    """Where a light's marker goes on ``field``'s image: :func:`light_pixel`, except a
    directional light on a directional field (the inverse of :func:`grid_direction_under`)."""
    if not (field.light_kind == "directional" and light.kind == "directional"):
        return light_pixel(field.camera, light)
    g, (w, h) = field.grid, (field.camera.width, field.camera.height)
    (ua, ub), (va, vb) = g.q_range, g.r_range
    gu, gv = direction_coords(light.direction)
    return (float((gu - ua) / (ub - ua) * w - 0.5), float((gv - va) / (vb - va) * h - 0.5))


def light_pixel(camera: Camera, light: LightState) -> tuple[float, float] | None:
    """Where a light's marker goes on the image ``(u, v)``, or None when the camera
    cannot see it (behind the camera)."""
    if light.kind == "point":
        point = np.asarray(light.position, np.float64)
    else:
        point = camera.C - np.asarray(light.direction, np.float64)
    if float((point - camera.C) @ camera.R[:, 2]) <= 0:
        return None
    u, v = camera.project(point)
    return (float(u), float(v))
