"""The paper's experiments, reproduced: on-plane sampling (Sec. 6, Fig. 10), the off-plane
error of a wrong constant depth (Sec. 3.2, Fig. 4) and of a per-pixel depth error at the
modified Eq. (5) bound (Sec. 6, Fig. 11).

Each experiment is a function that returns a JSON-ready dict (plain floats, ints, lists,
strings) and, given a folder, writes its PNG figures there (``app.bench.experiment_figures``).
``rif experiment`` runs them. Sizes come from a :class:`Config`: :data:`FULL` (the numbers
of ``docs/experiments.md``) or :data:`QUICK` (a smoke run).

Errors are greylevels ``255 |E - E_true| / I_max`` (docs/design.md §1) over the covered pixels,
the truth from ``rif.scenes.truth`` in float64. Two relighters are measured: the product's
(``rif.core.relight.relight`` from a synthesised field; on-plane interpolation error included)
and, for the off-plane experiments, the *continuous* one of App. C: ``E(q*)`` taken from
the exact, unsampled field, so that only the depth error remains.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from rif.core.field import LightGrid
from rif.core.lights import PointLight
from rif.core.metrics import error_stats, greylevel_error
from rif.theory.offplane import depth_error_bound
from rif.core.relight import bilinear_weights, plane_query, relight
from rif.theory.sampling import b2_numeric, eps_from_tolerance, scene_inputs, search
from rif.scenes.scene import GBuffer, Scene, gbuffer, load_scene
from rif.scenes.truth import Surface, reflect, render_grid, surface, synthesize

__all__ = ["FULL", "PAPER", "QUICK", "Config", "centred_grid", "continuous_offplane", "fig4_pair",
           "modified_depth_error", "offplane_fig4", "offplane_fig11", "onplane", "run_all",
           "scene_bounds", "terminator_mask"]

# The paper's figures (Sec. 3.2 and 6), for the tables beside ours.
PAPER = {
    "onplane": {"bound": 0.103, "qr_plane_distance": 2.0, "spacings": [0.0938, 0.187],
                "within_tolerance": [True, False]},
    "fig4": {"peak_z_over_zstar": -0.5},
    "fig11": {"z_min": 1.803, "light_z": -0.9015, "max_error_2x": 22.0,
              "sweep_z": [-0.17, -0.33, -0.56, -0.73, -1.09],
              "sweep_error": [7.0, 16.0, 19.0, 20.0, 18.0]},
}
PAPER_BOUND = PAPER["onplane"]["bound"]
PAPER_Z = PAPER["onplane"]["qr_plane_distance"]


@dataclass(frozen=True)
class Config:
    """The sizes of one run.

    ``resolution``: glossy-blob's image size, ``None`` for the scene's own (192x144);
    ``lights``: random on-plane novel lights per field (Fig. 10); ``fig4_resolution``,
    ``fig4_q``, ``fig4_z``: the Fig. 4 plane's image size and the light slice's samples
    along q and z; ``sweep``: light depths of the Fig. 11 dense sweep; ``any_view``: also
    search the any-view B2 (for the I_max discussion, a few seconds).
    """

    name: str
    resolution: tuple[int, int] | None
    lights: int
    fig4_resolution: tuple[int, int] | None
    fig4_q: int
    fig4_z: int
    sweep: int
    scan: int
    any_view: bool


FULL = Config("full", None, 100, None, 41, 61, 72, 17, True)
QUICK = Config("quick", (64, 48), 12, (24, 24), 13, 25, 24, 5, False)


# --------------------------------------------------------------------------- shared pieces


def _setup(name: str, resolution: tuple[int, int] | None) -> tuple[Scene, GBuffer, Surface]:
    scene = load_scene(name)
    if resolution is not None:
        scene = scene.with_resolution(*resolution)
    gbuf = gbuffer(scene)
    return scene, gbuf, surface(scene, gbuf)


def centred_grid(q_range: tuple[float, float], r_range: tuple[float, float],
                 spacing: float) -> LightGrid:
    """The grid of exactly ``spacing`` (both axes), as many samples as fit in the ranges,
    centred in them (``LightGrid.covering`` would shrink the spacing to span them)."""
    def axis(a: float, b: float) -> tuple[float, int]:
        n = max(2, math.floor((b - a) / spacing + 1e-9) + 1)
        return 0.5 * (a + b) - 0.5 * (n - 1) * spacing, n

    (q0, nq), (r0, nr) = axis(*q_range), axis(*r_range)
    return LightGrid(q0, spacing, nq, r0, spacing, nr)


def scene_bounds(scene: Scene, gbuf: GBuffer, tolerance: float = 16.0,
                 any_view: bool = False, seed: int = 0) -> dict:
    """The scene's on-plane bounds (numeric B2 for its camera's view cone at its ``z_min``)
    and the ``I_max`` that would turn our Eq. (3) bound into the paper's 0.103.

    Uses the material with the smallest 2D-safe spacing. Keys: ``z_min``, ``i_max``,
    ``eps``, ``views``, ``brdf``, ``B2_q``, ``B2_r``, ``dq_paper`` (Eq. 3 with the larger B2),
    ``dq_2d``, ``imax_for_0103`` (at our ``z_min``; ``_at_z2``: with the object 2 units away,
    B2 scaling as ``z^-4``), and with ``any_view`` the same for every view direction.
    """
    mats, z_min, views = scene_inputs(scene, gbuf)
    eps = eps_from_tolerance(tolerance, scene.i_max)
    best = None
    for brdf, scale in mats:
        r = b2_numeric(brdf, z_min, views, seed)
        bq, br = r.B2 * scale, r.B2_r * scale
        if best is None or bq + br > best[1] + best[2]:
            best = (brdf, bq, br, scale)
    brdf, bq, br, scale = best
    out = {"z_min": z_min, "i_max": scene.i_max, "tolerance": tolerance, "eps": eps,
           "views": None if views is None else {"axis": list(views.axis),
                                                 "half_angle_deg": math.degrees(views.half_angle)},
           "brdf": brdf.spec(), "B2_q": bq, "B2_r": br,
           "dq_paper": math.sqrt(8 * eps / max(bq, br)), "dq_2d": math.sqrt(8 * eps / (bq + br))}
    out.update(_imax_for_paper(max(bq, br), z_min, tolerance, ""))
    if any_view:
        r = b2_numeric(brdf, z_min, None, seed)
        out["B2_any_view"] = max(r.B2, r.B2_r) * scale
        out.update(_imax_for_paper(out["B2_any_view"], z_min, tolerance, "_any_view"))
    return out


def _imax_for_paper(b2: float, z_min: float, tolerance: float, tag: str) -> dict:
    """``I_max`` with ``sqrt(8 eps / B2) = 0.103``, ``eps = n_e / 255 I_max``: at ``z_min``
    and with the nearest point 2 units from the qr plane (``B2 ~ z^-4``, exact)."""
    per = PAPER_BOUND**2 / 8 * 255 / tolerance
    b2_at_2 = b2 * (z_min / PAPER_Z) ** 4
    return {f"imax_for_0103{tag}": per * b2, f"B2_at_z2{tag}": b2_at_2,
            f"imax_for_0103_at_z2{tag}": per * b2_at_2}


def terminator_mask(surf: Surface, grid: LightGrid, q: float, r: float) -> np.ndarray:
    """Surface pixels whose interpolation cell straddles the shadow terminator, bool ``(P,)``.

    ``N·(P - A)`` changes sign among the four sample lights around ``(q, r)`` and the novel
    light itself: there ``Phi`` has a kink (clamped ``N·L``) and Eq. (1) does not hold
    (docs/design.md §4, "Shadow edge")."""
    i0, j0, _, _, _ = bilinear_weights(grid, q, r, "clamp")
    pts = [(grid.q[i0 + di], grid.r[j0 + dj]) for dj in (0, 1) for di in (0, 1)] + [(q, r)]
    p = np.array([[a, b, 0.0] for a, b in pts])
    s = np.einsum("pk,lpk->lp", surf.normal, p[:, None, :] - surf.position[None])
    return np.any(s > 0, axis=0) & np.any(s <= 0, axis=0)


def _truths(scene: Scene, surf: Surface, positions: np.ndarray, shape) -> np.ndarray:
    """Exact images under unit point lights ``(N, 3)``: float64 ``(N, H, W, C)``."""
    out = np.zeros((len(positions), shape[0] * shape[1], scene.channels))
    for sl, e in render_grid(scene, surf, np.asarray(positions, np.float64)):
        out[sl][:, surf.pixel] = e
    return out.reshape(len(positions), *shape, scene.channels)


def _stats(err: np.ndarray, tolerance: float) -> dict:
    """max / p99 / mean / fraction over tolerance of any array of greylevel errors."""
    s = error_stats(np.reshape(err, (1, -1)), None, tolerance)
    return {"max": s.max, "p99": s.p99, "mean": s.mean, "over_fraction": s.over_fraction,
            "samples": s.pixels}


# --------------------------------------------------------------------------- Fig. 10


def _onplane_field(scene, gbuf, surf, grid, qr, truth, b, tolerance, progress) -> tuple:
    """One field of :func:`onplane`: synthesise it, relight every light, measure.

    Returns ``(record, errors (lights, covered pixels), (relit, truth) of the worst light)``.
    """
    cov, flat_cov = gbuf.coverage, gbuf.coverage.ravel()
    field = synthesize(scene, grid=grid, gbuf=gbuf, progress=progress)
    err = np.empty((len(qr), int(cov.sum())))
    term = np.zeros_like(err, bool)
    for k, (q, r) in enumerate(qr):
        img = relight(field, [PointLight((q, r, 0.0))], policy="zero", dtype=np.float64).image
        err[k] = greylevel_error(img, truth[k], scene.i_max)[cov]
        t_full = np.zeros(flat_cov.shape, bool)
        t_full[surf.pixel] = terminator_mask(surf, grid, q, r)
        term[k] = t_full[flat_cov]
    worst = int(np.unravel_index(np.argmax(err), err.shape)[0])
    img = relight(field, [PointLight((*qr[worst], 0.0))], dtype=np.float64).image
    per = grid.dq**2 / 8 * 255 / scene.i_max
    rec = {"spacing": grid.dq, "grid": asdict(grid), "lights_in_grid": grid.count,
           "predicted_max_2d": per * (b["B2_q"] + b["B2_r"]),
           "predicted_max_1d": per * max(b["B2_q"], b["B2_r"]),
           "all": _stats(err, tolerance), "smooth": _stats(err[~term], tolerance),
           "terminator": _stats(err[term], tolerance) if term.any() else None,
           "terminator_fraction": float(term.mean()), "worst_light": qr[worst].tolist()}
    return rec, err, (img, truth[worst])


def onplane(config: Config = FULL, scene_name: str = "glossy-blob", tolerance: float = 16.0,
            seed: int = 0, out: Path | None = None, factors: Sequence[float] = (0.9, 1.8),
            modes: Sequence[str] = ("paper", "2d"), progress: bool = False,
            bounds: dict | None = None) -> dict:
    """Sec. 6 / Fig. 10: fields at ``factors`` x the Eq. (3) (``"paper"``) and 2D-safe
    (``"2d"``) spacing, relit under ``config.lights`` random on-plane lights inside every
    grid; greylevel errors over covered pixels, terminator cells reported apart.

    The grids have exactly the factor times the bound (:func:`centred_grid` in the scene's
    grid extents). One field is held at a time. Returns the bounds, per field the spacing,
    grid, predicted worst case ``dq^2 (B2_q + B2_r) / 8`` and the statistics (all,
    ``smooth``: cells without a terminator, ``terminator``), and the lights.
    """
    t0 = time.perf_counter()
    scene, gbuf, surf = _setup(scene_name, config.resolution)
    b = bounds or scene_bounds(scene, gbuf, tolerance, config.any_view)
    g, shape = scene.grid, gbuf.shape
    spacing = {"paper": b["dq_paper"], "2d": b["dq_2d"]}
    grids = {(m, f): centred_grid(g.q_range, g.r_range, f * spacing[m])
             for m in modes for f in factors}
    lo = np.max([[gr.q_range[0], gr.r_range[0]] for gr in grids.values()], axis=0)
    hi = np.min([[gr.q_range[1], gr.r_range[1]] for gr in grids.values()], axis=0)
    qr = np.random.default_rng(seed).uniform(lo, hi, (config.lights, 2))
    pos = np.column_stack([qr, np.zeros(len(qr))])
    truth = _truths(scene, surf, pos, shape)
    fields, errors, images = [], {}, {}
    for (mode, f), grid in grids.items():
        rec, errors[(mode, f)], images[(mode, f)] = _onplane_field(
            scene, gbuf, surf, grid, qr, truth, b, tolerance, progress)
        fields.append({"mode": mode, "factor": f, **rec})
    result = {"experiment": "onplane", "scene": scene.name, "resolution": list(shape[::-1]),
              "config": config.name, "seed": seed, "tolerance": tolerance, "bounds": b,
              "lights": qr.tolist(), "light_box": [lo.tolist(), hi.tolist()], "fields": fields,
              "paper": PAPER["onplane"]}
    if out is not None:
        from app.bench.experiment_figures import onplane_figures

        result["figures"] = onplane_figures(Path(out), result, errors, images, gbuf.coverage)
    result["seconds"] = time.perf_counter() - t0
    return result


# --------------------------------------------------------------------------- off-plane core


def continuous_offplane(scene: Scene, surf: Surface, assumed: np.ndarray,
                        light: PointLight) -> np.ndarray:
    """App. C's off-plane relight from the exact (unsampled) field, float64 ``(P, C)``.

    ``assumed`` ``(P, 3)``: the assumed surface points ``A'`` on the viewing rays. The line
    from ``A'`` to the light meets the qr plane at ``q*`` (``rif.core.relight.plane_query``);
    the value is ``E(q*) (|A'q*| / |A'L|)^2`` with ``E(q*)`` the true exposure of the pixel
    under a unit light at ``q*``. With ``A' = A`` it equals the truth exactly.
    """
    qr, factor, lit = plane_query(assumed, light)
    delta = np.column_stack([qr, np.zeros(len(qr))]) - surf.position
    d2 = np.einsum("pk,pk->p", delta, delta)
    e = reflect(scene, surf, (delta / np.sqrt(d2)[:, None])[None], (1 / d2)[None])[0]
    return e * np.where(lit, factor, 0.0)[:, None] * light.intensity


def modified_depth_error(gbuf: GBuffer, eps: float, b0: float, b1: float,
                         modified: bool = True) -> np.ndarray:
    """Per-pixel Eq. (5) depth error (3x with ``modified``), float64 ``(H, W)``, 0 off cover.

    Each pixel's own ``z`` (its point's depth from the qr plane) and ``|cos phi| = |V·Z|``:
    ``27 z^3 eps / (4 (3 B0 |cos phi| + B1))``, from ``depth_error_bound`` at ``cos phi = 1``
    scaled by ``(3 B0 + B1) / (3 B0 |cos phi| + B1)`` (the bound's only ``cos phi``)."""
    cov = gbuf.coverage
    z = np.where(cov, gbuf.position[..., 2], 0.0)
    c = np.abs(gbuf.view[..., 2])
    base = depth_error_bound(z, eps, b0, b1, 1.0, modified)
    return np.where(cov, base * (3 * b0 + b1) / (3 * b0 * c + b1), 0.0)


def _peak(zs: np.ndarray, err: np.ndarray) -> dict:
    """Arg-max of a sampled curve and its parabolic refinement."""
    k = int(np.argmax(err))
    z = float(zs[k])
    if 0 < k < len(zs) - 1:
        y0, y1, y2 = err[k - 1:k + 2]
        den = y0 - 2 * y1 + y2
        if den < 0:
            z = float(zs[k] + 0.5 * (y0 - y2) / den * (zs[k + 1] - zs[k]))
    return {"z_sampled": float(zs[k]), "z_refined": z, "max": float(err[k]),
            "interior": bool(0 < k < len(zs) - 1)}


# --------------------------------------------------------------------------- Fig. 4


def _fig4_maps(scene, gbuf, surf, field, qs, zs, depths: dict) -> tuple:
    """Max error over pixels for every light ``(q, 0, z)``: per assumed factor the field and
    continuous maps ``(len(zs), len(qs))``, the exact-depth field floor and the count of
    covered pixels the field relight lost (q* off the grid)."""
    cov, rays = gbuf.coverage, scene.camera.rays()
    pts = {f: (scene.camera.C + np.where(cov, d, 0)[..., None] * rays).reshape(-1, 3)[surf.pixel]
           for f, d in depths.items()}
    maps = {f: np.zeros((len(zs), len(qs))) for f in depths}
    cont = {f: np.zeros((len(zs), len(qs))) for f in depths}
    floor = np.zeros((len(zs), len(qs)))
    uncovered = 0
    for iz, z in enumerate(zs):
        pos = np.column_stack([qs, np.zeros_like(qs), np.full_like(qs, z)])
        truth = _truths(scene, surf, pos, gbuf.shape)
        for iq in range(len(qs)):
            light = PointLight(tuple(pos[iq]))
            ref = relight(field, [light], policy="zero", dtype=np.float64, depth=gbuf.depth)
            floor[iz, iq] = greylevel_error(ref.image, truth[iq], scene.i_max)[cov].max()
            t_surf = truth[iq].reshape(-1, scene.channels)[surf.pixel]
            for f, d in depths.items():
                rel = relight(field, [light], policy="zero", dtype=np.float64, depth=d)
                uncovered += int((cov & ~rel.coverage).sum())
                maps[f][iz, iq] = greylevel_error(rel.image, truth[iq], scene.i_max)[cov].max()
                c = continuous_offplane(scene, surf, pts[f], light)
                cont[f][iz, iq] = 255 / scene.i_max * np.abs(c - t_surf).max()
    return maps, cont, floor, uncovered


def offplane_fig4(config: Config = FULL, scene_name: str = "fig4-plane",
                  assumed: Sequence[float] = (0.5, 0.9, 1.1, 2.0), z_far: float = 3.0,
                  q_range: tuple[float, float] = (-2.0, 2.0), out: Path | None = None,
                  prefix: str = "fig4", progress: bool = False) -> dict:
    """Sec. 3.2 / Fig. 4: a plane at ``z*`` relit under off-plane lights ``(q, 0, z)``, ``q``
    over ``q_range`` and ``z`` from 0 to ``-z_far z*``, with the plane assumed at
    ``f z*`` for each ``f`` in ``assumed`` (a constant assumed depth plane).

    Returns per ``f``: the error map over light positions (max over pixels), from the
    field (``rif.core.relight``) and the continuous relight (exact ``E(q*)``), and the peak of
    the centre (``q = 0``) and right-end columns; plus the field's own error with the
    exact depth (the on-plane interpolation floor).
    """
    t0 = time.perf_counter()
    scene, gbuf, surf = _setup(scene_name, config.fig4_resolution)
    cov = gbuf.coverage
    z_star = float(np.median(gbuf.position[cov][:, 2]))
    field = synthesize(scene, gbuf=gbuf, progress=progress)
    g = scene.grid
    qs = np.linspace(*q_range, config.fig4_q)
    zs = np.linspace(0.0, -z_far * z_star, config.fig4_z)
    rays, cz = scene.camera.rays(), scene.camera.C[2]
    depths = {f: np.where(cov, (f * z_star - cz) / rays[..., 2], np.inf) for f in assumed}
    maps, cont, floor, uncovered = _fig4_maps(scene, gbuf, surf, field, qs, zs, depths)
    i_centre, i_right = int(np.argmin(np.abs(qs))), len(qs) - 1
    per = []
    for f in assumed:
        per.append({"assumed_factor": f, "assumed_z": f * z_star, "map": maps[f].tolist(),
                    "map_continuous": cont[f].tolist(), "max": float(maps[f].max()),
                    "peak_centre": _peak(zs, maps[f][:, i_centre]),
                    "peak_right": _peak(zs, maps[f][:, i_right]),
                    "peak_centre_continuous": _peak(zs, cont[f][:, i_centre]),
                    "peak_right_continuous": _peak(zs, cont[f][:, i_right])})
    result = {"experiment": "offplane-fig4", "scene": scene.name, "config": config.name,
              "resolution": list(gbuf.shape[::-1]), "z_star": z_star, "i_max": scene.i_max,
              "camera_z": float(cz), "grid": asdict(g), "q": qs.tolist(), "z": zs.tolist(),
              "q_centre": float(qs[i_centre]), "q_right": float(qs[i_right]),
              "floor_max": float(floor.max()), "uncovered_pixel_lights": uncovered,
              "assumed": per, "paper": PAPER["fig4"]}
    if out is not None:
        from app.bench.experiment_figures import fig4_figures

        result["figures"] = fig4_figures(Path(out), result, prefix)
    result["seconds"] = time.perf_counter() - t0
    return result


# --------------------------------------------------------------------------- Fig. 11


def _fig11_errors(scene, gbuf, surf, field, light, depth, truth) -> tuple:
    """Greylevel errors of one light and one assumed depth map ``(H, W)``: over covered
    pixels for the field relight (``None`` without a field) and over surface pixels for
    the continuous one, and the count of covered pixels the field relight lost."""
    cov = gbuf.coverage
    pts = scene.camera.C + np.where(cov, depth, 0)[..., None] * scene.camera.rays()
    c = continuous_offplane(scene, surf, pts.reshape(-1, 3)[surf.pixel], light)
    e_cont = 255 / scene.i_max * np.abs(c - truth.reshape(-1, scene.channels)[surf.pixel])
    if field is None:
        return None, e_cont.max(axis=-1), 0
    rel = relight(field, [light], policy="zero", dtype=np.float64, depth=depth)
    e_field = greylevel_error(rel.image, truth, scene.i_max)[cov]
    return e_field, e_cont.max(axis=-1), int((cov & ~rel.coverage).sum())


def _depths(gbuf: GBuffer, da: np.ndarray, factors: Sequence[float]) -> dict:
    """Assumed depth maps ``a + sign f da`` per ``(f, sign)`` (``+``: farther)."""
    return {(f, s): np.where(gbuf.coverage, gbuf.depth + s * f * da, np.inf)
            for f in factors for s in (1, -1)}


def _fig11_scan(scene, gbuf, surf, depths, z: float, qs, rs) -> dict:
    """Continuous max error over pixels for lights ``(q, r, z)`` on a lateral grid, per
    factor (max over both signs): ``{f: (len(rs), len(qs))}``."""
    pos = [(q, r, z) for r in rs for q in qs]
    truths = _truths(scene, surf, pos, gbuf.shape)
    out = {f: np.zeros(len(pos)) for f, _ in depths}
    for k, p in enumerate(pos):
        for (f, _), d in depths.items():
            e = _fig11_errors(scene, gbuf, surf, None, PointLight(p), d, truths[k])[1]
            out[f][k] = max(out[f][k], float(e.max()))
    return {f: v.reshape(len(rs), len(qs)) for f, v in out.items()}


def _fig11_column(scene, gbuf, surf, field, depths, qr, zs, hist_z) -> tuple[list, dict]:
    """The sweep of lights ``(qr, z)`` over ``zs``: per z the exact-depth floor and per
    ``(f, sign)`` the max and p99 of the field and continuous errors; the field errors at
    ``hist_z`` per ``(f, sign)`` for the histograms."""
    truths = _truths(scene, surf, [(*qr, z) for z in zs], gbuf.shape)
    rows, hist = [], {}
    for k, z in enumerate(zs):
        light = PointLight((*qr, z))
        e0 = _fig11_errors(scene, gbuf, surf, field, light, gbuf.depth, truths[k])[0]
        row = {"z": z, "floor_max": float(e0.max()), "cases": []}
        for (f, sign), d in depths.items():
            ef, ec, unc = _fig11_errors(scene, gbuf, surf, field, light, d, truths[k])
            row["cases"].append({"factor": f, "sign": sign, "field_max": float(ef.max()),
                                 "field_p99": float(np.percentile(ef, 99)),
                                 "continuous_max": float(ec.max()),
                                 "continuous_p99": float(np.percentile(ec, 99)),
                                 "uncovered": unc})
            if z == hist_z:
                hist[(f, sign)] = ef
        rows.append(row)
    return rows, hist


def offplane_fig11(config: Config = FULL, scene_name: str = "glossy-blob",
                   tolerance: float = 16.0, out: Path | None = None,
                   factors: Sequence[float] = (1 / 3, 1.0, 2.0), field_factor: float = 0.9,
                   progress: bool = False, bounds: dict | None = None) -> dict:
    """Sec. 6 / Fig. 11: every pixel's depth wrong by ``factor`` x the modified (3x) Eq. (5)
    bound (its own ``z``, ``|cos phi|``, the scene's numeric B0, B1 for its view cone), both
    signs (``+``: assumed farther from the camera).

    First a lateral scan of lights at ``z = -z_min/2`` over the field's grid (continuous
    relight) finds the worst light position; then two columns of lights, on the axis
    ``(0, 0)`` and at that worst ``(q, r)``, sweep ``z``: ``-z_min/2``, the paper's five
    distances and a dense sweep to ``-2 z_min``. The field is sampled at ``field_factor`` x
    the Eq. (3) spacing (as the paper's Fig. 10b); its error with the exact depth is the
    interpolation floor.
    """
    t0 = time.perf_counter()
    scene, gbuf, surf = _setup(scene_name, config.resolution)
    b = bounds or scene_bounds(scene, gbuf, tolerance)
    mats, z_min, views = scene_inputs(scene, gbuf)
    b0 = max(search(m, z_min, "b0", views)[0].value * s for m, s in mats)
    b1 = max(search(m, z_min, "b1", views)[0].value * s for m, s in mats)
    da = modified_depth_error(gbuf, b["eps"], b0, b1, modified=True)
    depths = _depths(gbuf, da, factors)
    grid = centred_grid(scene.grid.q_range, scene.grid.r_range, field_factor * b["dq_paper"])
    qs, rs = (np.linspace(*rng, config.scan) for rng in (grid.q_range, grid.r_range))
    scan = _fig11_scan(scene, gbuf, surf, depths, -z_min / 2, qs, rs)
    j, i = np.unravel_index(np.argmax(scan[max(factors)]), scan[max(factors)].shape)
    field = synthesize(scene, grid=grid, gbuf=gbuf, progress=progress)
    paper_z = PAPER["fig11"]["sweep_z"]
    special = [-z_min / 2, *paper_z]
    dense = [float(z) for z in np.linspace(0, -2 * z_min, config.sweep + 1)[1:]
             if min(abs(z - x) for x in special) > 1e-9]
    zs = sorted(special + dense, reverse=True)
    columns, hists = {}, {}
    for name, qr in (("axis", (0.0, 0.0)), ("worst", (float(qs[i]), float(rs[j])))):
        rows, hists[name] = _fig11_column(scene, gbuf, surf, field, depths, qr, zs, -z_min / 2)
        columns[name] = {"light_qr": list(qr), "rows": rows}
    del field
    da_cov = da[gbuf.coverage]
    z_cov = gbuf.position[gbuf.coverage][:, 2]
    result = {"experiment": "offplane-fig11", "scene": scene.name, "config": config.name,
              "resolution": list(gbuf.shape[::-1]), "tolerance": tolerance, "z_min": z_min,
              "eps": b["eps"], "i_max": scene.i_max, "B0": b0, "B1": b1,
              "light_z_half": -z_min / 2, "factors": list(factors), "field_spacing": grid.dq,
              "field_factor": field_factor, "grid": asdict(grid),
              "depth_error_modified": {"min": float(da_cov.min()), "max": float(da_cov.max()),
                                       "at_z_min": float(da_cov[np.argmin(z_cov)])},
              "scan": {"z": -z_min / 2, "q": qs.tolist(), "r": rs.tolist(),
                       "max_continuous": {f"{f:.6g}": v.tolist() for f, v in scan.items()}},
              "columns": columns, "paper_z": paper_z, "paper": PAPER["fig11"]}
    if out is not None:
        from app.bench.experiment_figures import fig11_figures

        result["figures"] = fig11_figures(Path(out), result, hists, scan)
    result["seconds"] = time.perf_counter() - t0
    return result


def fig4_pair(config: Config = FULL, out: Path | None = None, progress: bool = False) -> dict:
    """Fig. 4 on ``fig4-plane`` (a plane filling a 140 degree view: the lights stay over it)
    and on ``fig4-plane-small`` (a 2 x 2 square in a 90 degree view: the lights at the ends of
    the slice pass beyond its edges), figures ``fig4-*`` and ``fig4-small-*``."""
    return {"plane": offplane_fig4(config, "fig4-plane", out=out, progress=progress),
            "small": offplane_fig4(config, "fig4-plane-small", out=out, prefix="fig4-small",
                                   progress=progress)}


def run_all(config: Config = FULL, out: Path | None = None, seed: int = 0,
            progress: bool = False) -> dict:
    """All three experiments (glossy-blob's bounds searched once)."""
    t0 = time.perf_counter()
    scene, gbuf, _ = _setup("glossy-blob", config.resolution)
    b = scene_bounds(scene, gbuf, 16.0, config.any_view)
    res = {"onplane": onplane(config, seed=seed, out=out, progress=progress, bounds=b),
           "offplane-fig4": fig4_pair(config, out=out, progress=progress),
           "offplane-fig11": offplane_fig11(config, out=out, progress=progress, bounds=b)}
    res["seconds"] = time.perf_counter() - t0
    return res
