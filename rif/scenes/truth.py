"""Float64 ground truth: a scene's exposure under any lights, and whole synthetic fields.

The exposure (docs/design.md §1, paper Sec. 4.1 with ``c1 = 1``) lives in one function,
:func:`reflect`::

    E = rho(L, V) * (N·L) * irradiance * colour * intensity,   0 where N·L <= 0 or N·V <= 0

with ``irradiance = 1 / d^2`` for a point light at distance ``d`` and ``1`` for a
directional light (whose intensity is the irradiance scale ``E_dir``). ``L`` and ``V``
are given to the BRDF in the surface's local frame ``(t, b = n x t, n)``. A material's
colour multiplies the BRDF per channel; a one-channel scene uses the colour's mean.
Local reflection only, unless the scene sets ``shadows = true`` (then a light whose
segment to the surface point is blocked by any object contributes nothing).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from rif.errors import InputError
from rif.core.field import Field, LightGrid
from rif.io.fieldfile import half_scale_log2
from rif.progress import progress_bar
from rif.core.lights import DirectionalLight, Light, PointLight, intensity_for_channels
from rif.scenes.scene import GBuffer, Scene, cast, gbuffer

MEMORY_BUDGET = 128 * 2**20  # bytes of temporaries per light batch
BYTES_PER_ENTRY = 480  # float64 temporaries per (light, pixel) pair: vectors, BRDF work
SHADOW_OFFSET = 1e-7  # shadow rays start this far off the surface (times 1 + |p|)
PRECISIONS = ("float", "half")


@dataclass(frozen=True, eq=False)
class Surface:
    """The pixels that can reflect light towards the camera (covered and ``N·V > 0``),
    as flat arrays of length ``P``, sorted by material: ``pixel`` int64 flat pixel index,
    ``position``, ``normal``, ``tangent``, ``bitangent`` float64 ``(P, 3)``, ``view_local``
    float64 ``(P, 3)`` (``V`` in the local frame), ``material`` int16 ``(P,)``, ``color``
    float64 ``(P, C)`` (material colour per channel); ``groups`` pairs each material index
    with the slice of ``P`` it covers."""

    pixel: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    bitangent: np.ndarray
    view_local: np.ndarray
    material: np.ndarray
    color: np.ndarray
    groups: tuple[tuple[int, slice], ...]

    @property
    def count(self) -> int:
        return len(self.pixel)


def surface(scene: Scene, gbuf: GBuffer) -> Surface:
    """The reflecting pixels of ``gbuf`` with their local frames."""
    if gbuf.shape != (scene.camera.height, scene.camera.width):
        raise InputError(f"G-buffer is {gbuf.shape[1]}x{gbuf.shape[0]} but the scene's camera is "
                         f"{scene.camera.width}x{scene.camera.height}")
    n = gbuf.normal.reshape(-1, 3)
    v = gbuf.view.reshape(-1, 3)
    nv = np.einsum("ij,ij->i", n, v)
    pix = np.nonzero(gbuf.coverage.ravel() & (nv > 0))[0]
    if pix.size == 0:
        raise InputError(f"nothing of the scene {scene.name!r} is visible from the camera (no pixel "
                         "sees a surface facing it): check the camera and the objects' positions")
    pix = pix[np.argsort(gbuf.material.ravel()[pix], kind="stable")]
    n, v = n[pix], v[pix]
    t = gbuf.tangent.reshape(-1, 3)[pix]
    b = np.cross(n, t)
    mat = gbuf.material.ravel()[pix]
    factors = np.stack([m.factor(scene.channels) for m in scene.materials])
    vl = np.stack([np.einsum("ij,ij->i", v, t), np.einsum("ij,ij->i", v, b), nv[pix]], axis=1)
    ids, starts = np.unique(mat, return_index=True)
    ends = [*starts[1:], len(mat)]
    groups = tuple((int(m), slice(int(a), int(e)))
                   for m, a, e in zip(ids, starts, ends, strict=True))
    return Surface(pix, gbuf.position.reshape(-1, 3)[pix], n, t, b, vl, mat, factors[mat], groups)


def point_geometry(points: np.ndarray, positions: np.ndarray):
    """Unit directions, ``1/d^2`` and distances from surface points to point lights.

    ``points`` float64 ``(P, 3)``, ``positions`` ``(B, 3)``; returns ``l`` ``(B, P, 3)``,
    ``irradiance`` ``(B, P)`` and ``dist`` ``(B, P)``.
    """
    delta = positions[:, None, :] - points[None]
    d2 = delta[..., 0] ** 2 + delta[..., 1] ** 2 + delta[..., 2] ** 2
    if np.any(d2 == 0):
        raise InputError("a point light lies exactly on the surface; move it off the surface")
    dist = np.sqrt(d2)
    return delta / dist[..., None], 1.0 / d2, dist


def light_geometry(points: np.ndarray, light: Light) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Direction towards ``light``, irradiance factor and distance at surface points.

    ``points`` float64 ``(P, 3)``. Returns ``l`` unit ``(P, 3)``, ``irradiance`` ``(P,)``
    (``1/d^2`` for a point light, 1 for a directional one) and ``dist`` ``(P,)`` (``inf``
    for a directional light).
    """
    if isinstance(light, DirectionalLight):
        l, irr, dist = direction_geometry(points, np.array([light.direction]))
        return l[0], irr[0], dist[0]
    if not isinstance(light, PointLight):
        raise InputError(f"not a light: {light!r}")
    l, irr, dist = point_geometry(points, np.array([light.position]))
    return l[0], irr[0], dist[0]


def reflect(scene: Scene, surf: Surface, l: np.ndarray, irradiance: np.ndarray) -> np.ndarray:
    """THE exposure formula for unit-intensity lights, float64 ``(B, P, C)``.

    ``l`` unit world directions towards the light ``(B, P, 3)``, ``irradiance`` ``(B, P)``
    (``1/d^2`` or 1, times any visibility). ``E = rho * (N·L) * irradiance * colour``,
    0 where ``N·L <= 0`` (``N·V > 0`` holds on every pixel of ``surf``).
    """
    ll = np.empty(l.shape)  # L in the local frame (t, b, n)
    for j, axis in enumerate((surf.tangent, surf.bitangent, surf.normal)):
        ll[..., j] = l[..., 0] * axis[:, 0] + l[..., 1] * axis[:, 1] + l[..., 2] * axis[:, 2]
    nl = ll[..., 2]
    rho = np.empty(nl.shape)
    for m, sl in surf.groups:  # BRDFs are finite everywhere: evaluate densely, clamp below
        rho[:, sl] = scene.materials[m].brdf.value(ll[:, sl], surf.view_local[sl])
    shade = np.where(nl > 0, rho * nl * irradiance, 0.0)
    return shade[..., None] * surf.color[None]


def visibility(scene: Scene, surf: Surface, l: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """1 where the segment from each surface point towards the light is free, else 0;
    ``l`` ``(P, 3)``, ``dist`` ``(P,)``; float64 ``(P,)``. All ones without shadows."""
    if not scene.shadows:
        return np.ones(len(l))
    side = np.sign(np.einsum("ij,ij->i", l, surf.normal))[:, None]
    eps = SHADOW_OFFSET * (1 + np.abs(surf.position).max(axis=1, keepdims=True))
    o = surf.position + side * eps * surf.normal
    out = np.ones(len(l))
    facing = side[:, 0] > 0  # the others are unlit anyway
    if facing.any():
        t = cast(scene.objects, o[facing], l[facing], 0.0, np.inf)[0]
        out[facing] = (t >= dist[facing] - eps[facing, 0]).astype(np.float64)
    return out


def exposure(scene: Scene, gbuf: GBuffer, lights: Iterable[Light],
             surf: Surface | None = None) -> np.ndarray:
    """The scene's exposure under ``lights``, float64 ``(H, W, C)`` (0 where nothing).

    Point lights anywhere (on or off the qr plane; one beyond the surface is just
    clamped by ``N·L``) and directional lights, scalar or RGB intensities. ``surf``:
    ``surface(scene, gbuf)``, for callers that relight the same scene many times.
    """
    surf = surface(scene, gbuf) if surf is None else surf
    c = scene.channels
    acc = np.zeros((surf.count, c))
    for light in lights:
        power = intensity_for_channels(light, c)
        l, irr, dist = light_geometry(surf.position, light)
        irr = irr * visibility(scene, surf, l, dist)
        acc += reflect(scene, surf, l[None], irr[None])[0] * power
    out = np.zeros((gbuf.depth.size, c))
    out[surf.pixel] = acc
    return out.reshape(*gbuf.shape, c)


def _batches(count: int, pixels: int) -> Iterable[slice]:
    step = max(1, MEMORY_BUDGET // (BYTES_PER_ENTRY * max(pixels, 1)))
    for s in range(0, count, step):
        yield slice(s, min(s + step, count))


def direction_geometry(points: np.ndarray, directions: np.ndarray):
    """:func:`point_geometry` for unit directional lights: ``l`` ``(B, P, 3)`` (each
    direction, normalised), irradiance ones ``(B, P)``, distance ``inf`` ``(B, P)``."""
    w = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
    shape = (len(w), len(points))
    return np.broadcast_to(w[:, None, :], (*shape, 3)), np.ones(shape), np.full(shape, np.inf)


def render_grid(scene: Scene, surf: Surface, positions: np.ndarray, progress: bool = False,
                light_kind: str = "point"):
    """Exposure under unit point lights at ``positions`` ``(N, 3)`` (or, with
    ``light_kind="directional"``, unit-irradiance directional lights towards
    ``positions``), yielded per batch as ``(slice, float64 (B, P, C))``."""
    geometry = direction_geometry if light_kind == "directional" else point_geometry
    bar = progress_bar(len(positions), "synthesising", progress)
    try:
        for sl in _batches(len(positions), surf.count):
            l, irr, dist = geometry(surf.position, positions[sl])
            if scene.shadows:
                for b in range(sl.stop - sl.start):
                    irr[b] *= visibility(scene, surf, l[b], dist[b])
            yield sl, reflect(scene, surf, l, irr)
            if bar is not None:
                bar.update(sl.stop - sl.start)
    finally:
        if bar is not None:
            bar.close()


def synthesize(scene: Scene, *, grid: LightGrid | None = None, precision: str = "float",
               progress: bool = False, gbuf: GBuffer | None = None,
               light_kind: str = "point") -> Field:
    """Render every sample of the light grid (the scene's, or ``grid``) into a Field.

    Samples float32 ``(nr, nq, H, W, C)``; with ``precision="half"`` they are rounded to
    float16 and back (exactly what a half-precision file holds). ``depth`` is the
    G-buffer depth as float32 (``inf`` where nothing is seen), ``mask`` its coverage.
    ``light_kind="directional"``: a directional field, ``grid`` (required) over
    ``(u, v) = (w_x / -w_z, w_y / -w_z)``, unit-irradiance samples (``rif.core.directional``);
    its ``I_max`` is the scene's (:func:`directional_i_max` gives one for its lights).
    """
    if precision not in PRECISIONS:
        raise InputError(f"precision must be one of {PRECISIONS}, not {precision!r}")
    if light_kind == "directional" and grid is None:
        raise InputError("a directional field needs its (u, v) grid: the scene's grid is "
                         "of light positions")
    grid = grid or scene.grid
    gbuf = gbuf if gbuf is not None else gbuffer(scene)
    surf = surface(scene, gbuf)
    h, w, c = scene.camera.height, scene.camera.width, scene.channels
    samples = np.zeros((grid.nr, grid.nq, h * w, c), np.float32)
    flat = samples.reshape(grid.count, h * w, c)
    positions = _grid_lights(grid, light_kind)
    for sl, e in render_grid(scene, surf, positions, progress, light_kind):
        flat[sl][:, surf.pixel] = e
    if precision == "half":  # what a half file holds: scaled by 2^-s, rounded, scaled back
        scale = np.float32(2.0 ** half_scale_log2(samples))
        samples = (samples / scale).astype(np.float16).astype(np.float32) * scale
    meta = field_meta(scene, gbuf, precision, "rif.scenes.truth.synthesize")
    return Field(samples.reshape(grid.nr, grid.nq, h, w, c), grid, scene.camera, scene.i_max,
                 depth=gbuf.depth.astype(np.float32), mask=gbuf.coverage.copy(), meta=meta,
                 light_kind=light_kind)


def directional_defaults(scene: Scene, gbuf: GBuffer) -> tuple[tuple, tuple]:
    """``(u_range, v_range)`` of a scene's directional field: every direction from a seen
    surface point to a light of the scene's grid (``u = (q - x) / z`` is monotone in ``q``
    and ``x``, so the grid's corners and the points' extremes bound it), so a point light
    anywhere on that grid reads inside the field from every pixel."""
    seen = gbuf.position[gbuf.coverage]
    if not len(seen):
        raise InputError(f"scene {scene.name!r} covers no pixel: no directions to sample")
    x, y, z = seen[:, 0], seen[:, 1], seen[:, 2]
    (qa, qb), (ra, rb) = scene.grid.q_range, scene.grid.r_range
    return ((float(np.min((qa - x) / z)), float(np.max((qb - x) / z))),
            (float(np.min((ra - y) / z)), float(np.max((rb - y) / z))))


def _grid_lights(grid: LightGrid, light_kind: str) -> np.ndarray:
    """Positions (point) or directions ``(u, v, -1)`` (directional) of a grid's lights,
    float64 ``(N, 3)`` in sample order."""
    if light_kind == "directional":
        uu, vv = np.meshgrid(grid.q, grid.r)
        return np.stack([uu, vv, -np.ones_like(uu)], axis=-1).reshape(-1, 3)
    return grid.positions().reshape(-1, 3)


def directional_i_max(scene: Scene, gbuf: GBuffer, u_range: tuple, v_range: tuple,
                      lights: int = 9) -> float:
    """The presets' ``I_max`` rule (:func:`suggest_i_max`) for unit directional lights on
    a ``lights x lights`` grid over the ``(u, v)`` ranges: the scene's own ``I_max`` is for
    unit point lights, whose irradiance ``1/d^2`` differs from a directional light's 1."""
    grid = LightGrid(u_range[0], (u_range[1] - u_range[0]) / (lights - 1), lights,
                     v_range[0], (v_range[1] - v_range[0]) / (lights - 1), lights)
    surf = surface(scene, gbuf)
    back = int(gbuf.coverage.sum()) - surf.count  # covered but facing away: exposure 0
    values = [np.zeros(back * grid.count)]
    for _, e in render_grid(scene, surf, _grid_lights(grid, "directional"),
                            light_kind="directional"):
        values.append(e.max(axis=-1).ravel())
    return i_max_rule(np.concatenate(values), scene.name)


def field_meta(scene: Scene, gbuf: GBuffer, precision: str, generator: str) -> dict:
    """What a synthesised field records about where it came from.

    ``z_range`` is the z extent of the seen surface, widened by 10% each way: the
    object's bounding depths a capture rig knows, which depth recovery searches within.
    """
    z = gbuf.position[..., 2][gbuf.coverage]
    lo, hi = (float(z.min()), float(z.max())) if z.size else (0.0, 0.0)
    pad = 0.1 * max(hi - lo, 1e-3 * max(hi, 1.0))
    return {"scene": scene.name, "source": scene.source, "precision": precision,
            "generator": generator, "z_range": [max(lo - pad, 1e-6), hi + pad]}


def suggest_i_max(scene: Scene, percentile: float = 99.9, max_lights: int | None = None,
                  gbuf: GBuffer | None = None) -> float:
    """The presets' ``I_max`` rule: the ``percentile`` of the per-pixel max-channel exposure
    over covered pixels x grid lights, rounded to 2 significant digits. Every grid light
    counts unless ``max_lights`` asks for every k-th one (a quicker estimate)."""
    gbuf = gbuf if gbuf is not None else gbuffer(scene)
    surf = surface(scene, gbuf)
    positions = scene.grid.positions().reshape(-1, 3)
    if max_lights is not None:
        positions = positions[:: max(1, -(-len(positions) // max_lights))]
    back = int(gbuf.coverage.sum()) - surf.count  # covered but facing away: exposure 0
    values = [np.zeros(back * len(positions))]
    for _, e in render_grid(scene, surf, positions):
        values.append(e.max(axis=-1).ravel())
    return i_max_rule(np.concatenate(values), scene.name, percentile)


def i_max_rule(values: np.ndarray, name: str, percentile: float = 99.9) -> float:
    """The ``percentile`` of exposures ``values`` rounded to 2 significant digits: the
    presets' ``I_max`` rule (:func:`suggest_i_max`; a directional field's own)."""
    v = float(np.percentile(values, percentile))
    if not v > 0:
        raise InputError(f"scene {name!r} is black under its grid lights; cannot pick I_max")
    return float(f"{v:.2g}")


__all__ = [
    "Surface", "direction_geometry", "directional_defaults", "directional_i_max", "exposure",
    "i_max_rule",
    "light_geometry", "point_geometry", "reflect",
    "render_grid",
    "suggest_i_max", "surface", "synthesize", "visibility",
]
