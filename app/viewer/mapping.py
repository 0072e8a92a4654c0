"""Where things are: the window layout, and the cursor-to-light mapping.

Layout: the panel is a fixed column on the right; the image is centred in the rest
of the window (the image area) at an integer zoom (so every field pixel is a block of
whole framebuffer pixels) or, when the window is smaller than the field, scaled down
to fit; the view's zoom and pan (``ViewerState.view``) scale and move it from there.
Coordinates are framebuffer pixels with the origin at the top left;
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
    coordinates) covers ``[x + u*zoom, x + (u+1)*zoom)`` across and likewise down. The
    image may reach past the image area (zoomed in, panned): only its part inside the
    area ``[0, panel_x) x [0, fb_height)`` is drawn. ``base_zoom`` is the fit zoom that a
    view zoom of 1 shows.
    """

    fb_width: int
    fb_height: int
    fb_scale: tuple[float, float]
    image_size: tuple[int, int]
    x: float
    y: float
    zoom: float
    panel_x: float
    base_zoom: float = 1.0

    @property
    def visible(self) -> bool:
        return self.zoom > 0 and self.fb_width > 0 and self.fb_height > 0 and \
            self.clip_rect[2] > 0 and self.clip_rect[3] > 0

    @property
    def image_rect(self) -> tuple[int, int, int, int]:
        """``(x, y, width, height)`` of the whole image, framebuffer pixels, top left."""
        w, h = self.image_size
        return (round(self.x), round(self.y), round(w * self.zoom), round(h * self.zoom))

    @property
    def area_rect(self) -> tuple[int, int, int, int]:
        """``(x, y, width, height)`` of the image area left of the panel."""
        return (0, 0, round(self.panel_x), self.fb_height)

    @property
    def clip_rect(self) -> tuple[int, int, int, int]:
        """The drawn part of the image: its rectangle clipped to the image area."""
        x, y, w, h = self.image_rect
        x0, y0 = max(x, 0), max(y, 0)
        x1, y1 = min(x + w, round(self.panel_x)), min(y + h, self.fb_height)
        return (x0, y0, max(0, x1 - x0), max(0, y1 - y0))

    def viewport(self) -> tuple[int, int, int, int]:
        """The drawn part of the image as a GL viewport (origin bottom left)."""
        x, y, w, h = self.clip_rect
        return (x, self.fb_height - (y + h), w, h)

    def gl_origin(self) -> tuple[float, float]:
        """The image's bottom-left corner in GL framebuffer coordinates (may lie outside)."""
        return (float(round(self.x)), float(self.fb_height - (round(self.y)
                                                              + round(self.image_size[1] * self.zoom))))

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
        return self.visible and -0.5 <= u < w - 0.5 and -0.5 <= v < h - 0.5 \
            and self.over_area(x, y)

    def over_area(self, x: float, y: float) -> bool:
        """Whether the cursor (window units) is in the image area (left of the panel)."""
        fx, fy = x * self.fb_scale[0], y * self.fb_scale[1]
        return self.zoom > 0 and 0 <= fx < self.panel_x and 0 <= fy < self.fb_height


def compute_layout(window_size: tuple[int, int], fb_size: tuple[int, int],
                   image_size: tuple[int, int], panel_width: float = PANEL_WIDTH,
                   view: tuple[float, float, float] = (1.0, 0.0, 0.0)) -> Layout:
    """Lay out the image left of the panel column.

    The fit zoom is an integer (>= 1) or, when the area is smaller than the field, the
    shrink that fits; ``view`` ``(zoom, pan_u, pan_v)`` multiplies it and moves the field
    point ``(w/2 + pan_u, h/2 + pan_v)`` (pixel-block units) to the area's centre.
    """
    ww, wh = window_size
    fw, fh = fb_size
    scale = (fw / ww, fh / wh) if ww > 0 and wh > 0 else (1.0, 1.0)
    w, h = image_size
    area_w, area_h = fw - panel_width * scale[0], fh
    fit = min(area_w / w, area_h / h) if area_w > 0 and area_h > 0 else 0.0
    base = float(math.floor(fit)) if fit >= 1 else fit
    zoom = base * view[0]
    x = math.floor(area_w / 2 - (w / 2 + view[1]) * zoom) if zoom > 0 else 0.0
    y = math.floor(area_h / 2 - (h / 2 + view[2]) * zoom) if zoom > 0 else 0.0
    return Layout(fw, fh, scale, (w, h), float(x), float(y), zoom, max(0.0, area_w), base)


def zoom_about(layout: Layout, view: tuple[float, float, float], factor: float,
               x: float, y: float) -> tuple[float, float, float]:
    """The view zoomed by ``factor`` about the cursor ``(x, y)`` (window units): the field
    point under the cursor stays under it."""
    w, h = layout.image_size
    fx, fy = x * layout.fb_scale[0], y * layout.fb_scale[1]
    s = ((fx - layout.x) / layout.zoom, (fy - layout.y) / layout.zoom)
    zoom = view[0] * factor
    new = layout.base_zoom * zoom
    cx, cy = layout.panel_x / 2, layout.fb_height / 2
    return (zoom, s[0] - w / 2 - (fx - cx) / new, s[1] - h / 2 - (fy - cy) / new)


def grid_view(camera: Camera, grid, layout: Layout, margin: float = 0.05
              ) -> tuple[float, float, float]:
    """The view ``(zoom, pan_u, pan_v)`` that shows the whole light grid (its corners
    projected through the camera, on the qr plane) and the image, ``margin`` inside the
    area: every grid point is then under the image area, so a drag reaches it."""
    (qa, qb), (ra, rb) = grid.q_range, grid.r_range
    w, h = layout.image_size
    corners = [camera.project(np.array([q, r, 0.0])) for q in (qa, qb) for r in (ra, rb)]
    us = [float(c[0]) + 0.5 for c in corners] + [0.0, float(w)]
    vs = [float(c[1]) + 0.5 for c in corners] + [0.0, float(h)]
    span_u, span_v = max(us) - min(us), max(vs) - min(vs)
    fit = (1 - 2 * margin) * min(layout.panel_x / span_u, layout.fb_height / span_v)
    zoom = fit / layout.base_zoom
    return (zoom, 0.5 * (min(us) + max(us)) - w / 2, 0.5 * (min(vs) + max(vs)) - h / 2)


def edge_marker(layout: Layout, at: tuple[float, float], inset: float = 16.0
                ) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """For a light whose marker ``at`` (window units) lies outside the image area: the
    point ``inset`` inside the area's border on the line from the area's centre towards
    it, and the unit direction towards it; None when the marker is inside the area."""
    sx, sy = layout.fb_scale
    w, h = layout.panel_x / sx, layout.fb_height / sy
    if 0 <= at[0] < w and 0 <= at[1] < h:
        return None
    cx, cy = w / 2, h / 2
    dx, dy = at[0] - cx, at[1] - cy
    n = math.hypot(dx, dy)
    if not n > 0 or w <= 2 * inset or h <= 2 * inset:
        return None
    t = min((cx - inset) / abs(dx) if dx else math.inf, (cy - inset) / abs(dy) if dy else math.inf)
    return (cx + t * dx, cy + t * dy), (dx / n, dy / n)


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
