"""The shared work of one scene in the benchmark report (``app.bench.report``).

Per scene, once: the scene at the report resolution and its exact G-buffer; the 2D-safe
and Eq. (3) spacing bounds; the light grid of each spacing label; pools of random novel
lights of each kind with their float64 truth images (``rif.scenes.truth.exposure``), which every
configuration shares; the frames (index sets of pool lights) of each superposition count;
the fields (synthesised on demand) and the depth maps of each depth spec.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from rif.limits import check_count
from rif.errors import InputError
from rif.core.field import Field, LightGrid
from rif.core.lights import DirectionalLight, Light, PointLight
from rif.core.metrics import DEFAULT_TOLERANCE

SPACINGS = {"0.5x": ("2d", 0.5), "1x": ("2d", 1.0), "2x": ("2d", 2.0), "paper": ("paper", 1.0),
            "dir-1x": ("directional", 1.0)}
# "dir-1x": a directional field (rif.core.directional) at its 2D-safe (u, v) bound, over
# the directions of the scene's grid seen from the object centre; its I_max for the bound
# is the scene's times z_c^2, as the directional pool's lights have irradiance
# 1/|t - centre|^2 <= 1/z_c^2 (the centre's irradiance of a unit light at t).
DIRECTIONAL_LABEL = "dir-1x"
KINDS = ("on-plane", "off-plane", "directional")
# Off-plane pool: half the lights behind the qr plane at z in -(0.05..1) z_c, half in front
# at z in (0.05..0.5) z_min (never past the surface); z_c is the object centre's z.
BEHIND_Z, FRONT_Z = (0.05, 1.0), (0.05, 0.5)
TARGET_MARGIN = 0.1  # novel lights aim inside the grid, this fraction of each side in


@dataclass(frozen=True)
class GridChoice:
    """The light grid of one spacing label and how it relates to its bound."""

    label: str
    mode: str  # "2d" or "paper"
    factor: float
    bound: float  # the bound's spacing (scene units)
    requested: float  # factor * bound * stretch
    stretch: float  # >= 1: every spacing of the scene widened to respect max_axis
    grid: LightGrid

    def as_dict(self) -> dict:
        g = self.grid
        return {"label": self.label, "bound_mode": self.mode, "factor": self.factor,
                "bound_spacing": self.bound, "requested_spacing": self.requested,
                "stretch": self.stretch, "capped": self.stretch > 1.0,
                "achieved_dq": g.dq, "achieved_dr": g.dr, "nq": g.nq, "nr": g.nr,
                "lights": g.count, "achieved_over_bound": max(g.dq, g.dr) / self.bound}


@dataclass
class LightPool:
    """Novel lights with their float64 truth images ``(P, H, W, C)``."""

    lights: list[Light]
    truth: np.ndarray


@dataclass
class SceneWork:
    """Everything shared by the configurations of one scene."""

    name: str
    scene: object
    gbuf: object
    bounds: dict
    grids: dict[str, GridChoice]
    pools: dict[str, LightPool]
    frames: dict[tuple[str, int], list[np.ndarray]]
    centre: np.ndarray
    fields: dict[str, Field] = field(default_factory=dict)
    depths: dict[str, tuple[np.ndarray | None, dict]] = field(default_factory=dict)
    fits: dict = field(default_factory=dict)  # (model, mode) -> (BaselineFit, fit seconds)
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def i_max(self) -> float:
        return float(self.scene.i_max)

    def field_for(self, label: str) -> Field:
        """The field of spacing ``label`` (synthesised in float64, stored float32; cached);
        ``DIRECTIONAL_LABEL``'s is a directional field."""
        if label not in self.fields:
            from rif.scenes.truth import synthesize

            t = time.perf_counter()
            kind = "directional" if label == DIRECTIONAL_LABEL else "point"
            self.fields[label] = synthesize(self.scene, grid=self.grids[label].grid,
                                            gbuf=self.gbuf, progress=False, light_kind=kind)
            self.seconds[f"synthesize_{label}"] = time.perf_counter() - t
        return self.fields[label]

    def release_fields(self, keep: str = "1x") -> None:
        for label in [x for x in self.fields if x != keep]:
            del self.fields[label]


def report_resolution(scene, width: int | None) -> tuple[int, int]:
    """``(W, H)`` for the report: ``width`` (default half the scene's), same aspect."""
    cam = scene.camera
    w = max(8, cam.width // 2) if width is None else int(width)
    if w < 2:
        raise InputError(f"report width must be >= 2 pixels, not {w}")
    return w, max(2, round(w * cam.height / cam.width))


def choose_grids(scene, bounds: dict, spacings: Sequence[str], max_axis: int
                 ) -> dict[str, GridChoice]:
    """The grid of each spacing label; one common stretch keeps every grid within
    ``max_axis`` samples per axis (the finest decides it)."""
    (qa, qb), (ra, rb) = scene.grid.q_range, scene.grid.r_range
    span = max(qb - qa, rb - ra)
    spacings = [lab for lab in spacings if lab != DIRECTIONAL_LABEL]  # see directional_grid
    wanted = {lab: SPACINGS[lab][1] * bounds[SPACINGS[lab][0]] for lab in spacings}
    finest = min(wanted.values())
    stretch = max(1.0, span / (max_axis - 1) / finest)
    out = {}
    for lab in spacings:
        mode, factor = SPACINGS[lab]
        step = wanted[lab] * stretch * (1 + 1e-9)  # covering() rounds up the count
        out[lab] = GridChoice(lab, mode, factor, bounds[mode], wanted[lab] * stretch, stretch,
                              LightGrid.covering(scene.grid.q_range, scene.grid.r_range, step))
    return out


def directional_grid(scene, gbuf, centre: np.ndarray, tolerance: float, max_axis: int
                     ) -> GridChoice:
    """``DIRECTIONAL_LABEL``'s grid: the directions of the scene's grid from ``centre`` at
    the 2D-safe directional bound (``rif.theory.sampling.scene_spacing``), stretched to at
    most ``max_axis`` samples per axis."""
    from rif.core.directional import directions_seen
    from rif.theory.sampling import scene_spacing

    lit = replace(scene, i_max=scene.i_max * float(centre[2]) ** 2)
    bound, _ = scene_spacing(lit, gbuf, tolerance, "2d", light_kind="directional")
    (ua, ub), (va, vb) = ranges = directions_seen(scene.grid, centre)
    stretch = max(1.0, max(ub - ua, vb - va) / (max_axis - 1) / bound)
    grid = LightGrid.covering(*ranges, bound * stretch * (1 + 1e-9))
    return GridChoice(DIRECTIONAL_LABEL, "directional", 1.0, bound, bound * stretch, stretch,
                      grid)


def _aim(rng: np.random.Generator, grid: LightGrid, n: int) -> np.ndarray:
    """``n`` qr targets inside the grid (``TARGET_MARGIN`` in from each side), ``(n, 3)``."""
    (qa, qb), (ra, rb) = grid.q_range, grid.r_range
    mq, mr = TARGET_MARGIN * (qb - qa), TARGET_MARGIN * (rb - ra)
    return np.stack([rng.uniform(qa + mq, qb - mq, n), rng.uniform(ra + mr, rb - mr, n),
                     np.zeros(n)], axis=1)


def novel_lights(rng: np.random.Generator, grid: LightGrid, centre: np.ndarray, z_min: float,
                 n: int) -> dict[str, list[Light]]:
    """``n`` random novel lights of each kind.

    On-plane: uniform over the grid. Off-plane and directional: aimed from the object
    ``centre`` at a target ``t`` inside the grid (so the centre's plane query is ``t``);
    off-plane lights sit on the line from the centre through ``t``, half behind the plane
    and half in front of it (``BEHIND_Z``, ``FRONT_Z``). Their intensity makes the centre's
    irradiance that of a unit light at ``t`` (greylevels comparable across kinds).
    """
    (qa, qb), (ra, rb) = grid.q_range, grid.r_range
    on = [PointLight((float(rng.uniform(qa, qb)), float(rng.uniform(ra, rb)), 0.0))
          for _ in range(n)]
    targets = _aim(rng, grid, n)
    cz = float(centre[2])
    z = np.where(np.arange(n) % 2 == 0, -cz * rng.uniform(*BEHIND_Z, n),
                 z_min * rng.uniform(*FRONT_Z, n))
    off = []
    for t, lz in zip(targets, z, strict=True):
        pos = centre + (1.0 - lz / cz) * (t - centre)
        gain = np.sum((pos - centre) ** 2) / np.sum((t - centre) ** 2)
        off.append(PointLight(tuple(float(x) for x in pos), float(gain)))
    targets = _aim(rng, grid, n)
    direc = [DirectionalLight(tuple(float(x) for x in t - centre),
                              float(1.0 / np.sum((t - centre) ** 2))) for t in targets]
    return {"on-plane": on, "off-plane": off, "directional": direc}


def make_frames(rng: np.random.Generator, pool_size: int, frames: int, counts: Sequence[int]
                ) -> dict[int, list[np.ndarray]]:
    """Per light count ``n``, ``frames`` index sets of ``n`` distinct pool lights."""
    out = {}
    for n in counts:
        if n > pool_size:
            raise InputError(f"a frame of {n} lights needs a pool of >= {n}, not {pool_size}")
        out[n] = ([np.array([k]) for k in range(frames)] if n == 1 else
                  [rng.choice(pool_size, n, replace=False) for _ in range(frames)])
    return out


def prepare_scene(name: str, rng: np.random.Generator, *, width: int | None = None,
                  tolerance: float = DEFAULT_TOLERANCE, spacings: Sequence[str] = tuple(SPACINGS),
                  max_axis: int = 151, frames: int = 50, kinds: Sequence[str] = KINDS,
                  counts: Sequence[int] = (1, 4, 16)) -> SceneWork:
    """Load ``name`` at the report resolution (``width``, default half the scene's);
    its bounds at ``tolerance`` greylevels, the grid of each spacing label, ``frames``
    novel lights of each kind with their float64 truth, and the frames of each count."""
    from rif.recover.baselines import object_centre
    from rif.theory.sampling import scene_spacing
    from rif.scenes.scene import gbuffer, load_scene
    from rif.scenes.truth import exposure

    t0 = time.perf_counter()
    scene = load_scene(name)
    scene = scene.with_resolution(*report_resolution(scene, width))
    h, w = scene.camera.height, scene.camera.width
    # a grid of up to max_axis^2 lights: float32 samples, a copy, a float64 exposure each
    check_count(float(max_axis) ** 2, w * h * scene.channels * (4 + 4 + 8),
                f"max_axis {max_axis} ({name} at {w}x{h} pixels)")
    gbuf = gbuffer(scene)
    if not gbuf.coverage.any():
        raise InputError(f"scene {name!r} covers no pixel at the report resolution")
    b2d, why = scene_spacing(scene, gbuf, tolerance, "2d")
    bpaper, _ = scene_spacing(scene, gbuf, tolerance, "paper")
    t1 = time.perf_counter()
    grids = choose_grids(scene, {"2d": b2d, "paper": bpaper}, spacings, max_axis)
    probe = Field(np.zeros((2, 2, *gbuf.depth.shape, scene.channels), np.float32),
                  LightGrid(0.0, 1.0, 2, 0.0, 1.0, 2), scene.camera, scene.i_max,
                  depth=gbuf.depth.astype(np.float32), mask=gbuf.coverage)
    centre = object_centre(probe)
    bounds = {"dq_2d": b2d, "dq_paper": bpaper, **why}
    if DIRECTIONAL_LABEL in spacings:
        grids[DIRECTIONAL_LABEL] = directional_grid(scene, gbuf, centre, tolerance, max_axis)
        bounds["du_2d"] = grids[DIRECTIONAL_LABEL].bound
    pools_l = novel_lights(rng, scene.grid, centre, why["z_min"], frames)
    pools = {}
    for kind in kinds:
        truth = np.stack([exposure(scene, gbuf, [x]) for x in pools_l[kind]])
        pools[kind] = LightPool(pools_l[kind], truth)
    frame_sets = {}
    for kind in kinds:
        for n, sets in make_frames(rng, frames, frames, counts).items():
            frame_sets[(kind, n)] = sets
    return SceneWork(name, scene, gbuf, bounds, grids, pools, frame_sets, centre,
                     seconds={"bounds": t1 - t0, "truth": time.perf_counter() - t1})


def frame_truth(pool: LightPool, idx: np.ndarray) -> np.ndarray:
    """The float64 truth of a frame: the mean of its pool lights' truths (intensity 1/n)."""
    return pool.truth[idx].mean(axis=0)


def frame_lights(pool: LightPool, idx: np.ndarray) -> list[Light]:
    """The frame's lights at intensity ``I / n``."""
    n = len(idx)
    return [replace(pool.lights[k], intensity=pool.lights[k].intensity / n) for k in idx]


# ----------------------------------------------------------------------------- depth


def smooth_mask(gbuf, grid: LightGrid, lights: Sequence[Light], light_kind: str = "point"
                ) -> np.ndarray:
    """Covered pixels whose interpolation stays on one side of every light's shadow edge:
    for each light, the four samples around the pixel's plane query (the light itself
    for an on-plane light, ``rif.core.relight.plane_query`` otherwise) are all lit or all unlit
    (``N . (sample - P) > 0``). There ``Phi`` is smooth and Eq. (1)'s bound applies; across
    a terminator the error is O(dq) (docs/design.md §4). bool ``(H, W)``. On a directional
    field (``light_kind``) the query is a light's own ``(u, v)`` or the direction of
    ``L - A`` (``rif.core.directional``), and a sample direction ``w`` is lit if ``N . w > 0``."""
    from rif.core.directional import coords_direction, grid_query, point_query
    from rif.core.relight import plane_query

    points, normals = gbuf.position, gbuf.normal
    if light_kind == "directional":
        def lit(x, y):
            return np.einsum("hwk,hwk->hw", normals, coords_direction(x, y)) > 0
    else:
        def lit(x, y):
            return (normals[..., 0] * (x - points[..., 0]) + normals[..., 1] * (y - points[..., 1])
                    - normals[..., 2] * points[..., 2]) > 0
    ok = gbuf.coverage.copy()
    for light in lights:
        where = grid_query(light, light_kind)
        if where is not None:
            qr = np.broadcast_to(np.asarray(where), (*points.shape[:2], 2))
        else:
            qr = (point_query if light_kind == "directional" else plane_query)(points, light)[0]
        fi, fj = grid.index(qr[..., 0], qr[..., 1])
        i0 = np.clip(np.floor(np.nan_to_num(fi)), 0, grid.nq - 2)
        j0 = np.clip(np.floor(np.nan_to_num(fj)), 0, grid.nr - 2)
        count = np.zeros(ok.shape, np.int8)
        for di in (0, 1):
            for dj in (0, 1):
                count += lit(grid.q0 + (i0 + di) * grid.dq, grid.r0 + (j0 + dj) * grid.dr)
        ok &= (count == 0) | (count == 4)
    return ok


def depth_for(work: SceneWork, field_: Field, spec: str, tolerance: float
              ) -> tuple[object, dict]:
    """The depth of a depth spec (``rif.core.layers.layer_depth``: ``exact``, ``auto`` or a layer
    count ``N``) and what it holds: ``layers`` (None for exact), ``bytes`` (float32 map, or
    index map + float32 table), ``source``. Cached per scene (the depth is the G-buffer's,
    the same for every grid). Raises InputError when the layers cannot be built."""
    if spec not in work.depths:
        from rif.core.layers import LayeredDepth, layer_depth

        depth = layer_depth(field_, spec if spec in ("exact", "auto") else int(spec),
                            tolerance=tolerance)
        h, w = field_.shape[:2]
        if isinstance(depth, LayeredDepth):
            info = {"layers": depth.count,
                    "bytes": depth.index.itemsize * h * w + 4 * depth.count,
                    "source": depth.source, "space": depth.table.space}
        else:
            info = {"layers": None, "bytes": 4 * h * w, "source": "the field's depth (exact)"}
        work.depths[spec] = (depth, info)
    return work.depths[spec]
