"""Stiff and extreme cases: what would go wrong, what rif does, and the measured figures.

Each case is a function returning a :class:`Case` (one report row; ``figures`` holds the
numbers). ``tests/test_extreme.py`` runs the same functions with fresh random lights and
asserts the figures against the stated errors; ``rif bench report`` runs them with a fixed
seed and prints the table. The off-plane extremes (a light touching the surface,
``L_z -> 0-`` / ``-inf``, depth at and past the infinity depth, ``cos phi -> 0``) are
asserted by ``tests/test_extreme_offplane.py``.

Stated errors (greylevels of ``I_max`` unless said):

- smooth region (the four samples around every light's query all lit or all unlit,
  ``app.bench.report_scene.smooth_mask``): the 2D-safe bound ``n_e (max(dq, dr) / dq_2d)^2``
  (docs/design.md §3), plus the storage rounding (half: ``2^-11`` of the largest sample);
- across a shadow edge: ``Phi`` is continuous with ``|dPhi/dq|, |dPhi/dr| <= B1 / z_min^3``
  (``B1 = max d^3 |grad_qr Phi|``, App. D), so bilinear interpolation errs by at most
  ``(dq + dr) B1 / z_min^3`` (each sample is within that of the value at the light);
- a light exactly on a sample: the sample itself (NumPy and GL exact float bit-exact);
  GL storage and filtering add ``ARITH_ULPS`` float32 roundings, ``2^-11`` for half, and
  on software renderers ``HW_COORD_ULPS * 2^-24 * (W + H + N)`` for the normalised texel
  coordinate of the hardware filter, of the largest sample ``S``; real GPUs quantise
  filter weights to ``2^-9`` (3 of them); GL may flush float32 subnormal samples to zero
  (``FLUSH_TINY``, absolute). The terms are ``rif.gl.error_model``'s, which the tests
  use too.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from rif.errors import InputError
from rif.core.field import Camera, Field, LightGrid
from rif.core.lights import PointLight
from rif.core.metrics import DEFAULT_TOLERANCE, greylevel_error
from rif.gl.error_model import (
    ARITH_ULPS, EPS32, FLUSH_TINY, HALF_UNIT_ROUNDOFF, filter_weight_error,
)

FD_REL = 0.01  # finite-difference second derivative: h^2 Phi''''/12 is ~1e-3 of Phi'' here
GL_METHODS = (("hardware", "float"), ("hardware", "half"), ("exact", "float"), ("exact", "half"))


@dataclass
class Case:
    """One row of the report's extreme-case table."""

    case: str
    would_go_wrong: str
    rif_does: str
    measured: str
    stated: str
    ok: bool
    figures: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def _rng(rng) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def _relight_error(field_: Field, scene, gbuf, lights, relit_of) -> tuple[np.ndarray, ...]:
    """Per-pixel greylevel errors of ``relit_of(light)`` against the float64 truth, stacked
    over ``lights``, with the smooth-region masks: ``(errors (L, H, W), smooth (L, H, W))``."""
    from app.bench.report_scene import smooth_mask
    from rif.scenes.truth import exposure

    errs, smooth = [], []
    for light in lights:
        out = relit_of(light)
        errs.append(np.where(gbuf.coverage, greylevel_error(out, exposure(scene, gbuf, [light]),
                                                            field_.i_max), 0.0))
        smooth.append(smooth_mask(gbuf, field_.grid, [light]))
    return np.stack(errs), np.stack(smooth)


# ----------------------------------------------------------------------------- stiff lobes


def plate_scene(k: float, size: int = 25, i_max: float = 1.0):
    """A mirror-like Lafortune plate (one lobe ``(-1, -1, 1, k)``) at ``z = 1`` facing a camera
    at ``(0, 0, -1)``; the image spans ``x, y`` in ``[-0.1, 0.1]``, whose highlights lie at
    ``q, r`` in ``[-0.15, 0.15]``. ``i_max`` 1 is the peak exposure (``rho = 1, d = 1``)."""
    from rif.theory.brdf import Lafortune
    from rif.scenes.scene import Material, Scene
    from rif.scenes.shapes import Plane

    fov = 2 * math.degrees(math.atan(0.1 / 2.0))
    cam = Camera.looking_down_z(size, size, fov, -1.0)
    mat = Material("stiff", Lafortune(((-1.0, -1.0, 1.0, float(k)),)), np.ones(3))
    plate = Plane(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]), 0, size=(0.4, 0.4))
    grid = LightGrid.covering((-0.2, 0.2), (-0.2, 0.2), 0.05)
    return Scene(f"lafortune-k{k:g}", cam, grid, i_max, 1, (plate,), (mat,))


def _fd_peak(scene, gbuf, h: float) -> float:
    """max |d2E/dq2| and |d2E/dr2| by central differences of the float64 truth, over every
    pixel and a light grid of step ``h`` over the highlights, exposure units."""
    from rif.scenes.truth import render_grid, surface

    surf = surface(scene, gbuf)
    g = LightGrid.covering((-0.16, 0.16), (-0.16, 0.16), h)
    e = np.empty((g.count, surf.count))
    for sl, part in render_grid(scene, surf, g.positions().reshape(-1, 3)):
        e[sl] = part[..., 0]
    e = e.reshape(g.nr, g.nq, -1)
    d2q = np.abs(e[:, 2:] - 2 * e[:, 1:-1] + e[:, :-2]) / g.dq**2
    d2r = np.abs(e[2:] - 2 * e[1:-1] + e[:-2]) / g.dr**2
    return float(max(d2q.max(), d2r.max()))


def lafortune_stiff(rng=0, k: float = 1000.0, lights: int = 50,
                    tolerance: float = DEFAULT_TOLERANCE) -> Case:
    """Lafortune ``k``: the numeric B2 is the real peak of ``|d2Phi/dq2|`` (finite differences
    at its arg-max agree, and nothing on the plate exceeds it) and a field at the 2D-safe
    spacing relights random lights within the tolerance."""
    from rif.theory.phi import b2_numeric, phi_derivatives
    from rif.core.relight import relight
    from rif.theory.sampling import dq_2d, eps_from_tolerance, scene_inputs
    from rif.scenes.scene import gbuffer
    from rif.scenes.truth import synthesize

    rng = _rng(rng)
    scene = plate_scene(k)
    gbuf = gbuffer(scene)
    mats, z_min, views = scene_inputs(scene, gbuf)
    brdf = mats[0][0]
    b2 = b2_numeric(brdf, z_min, views)
    a = b2.argmax
    h = 1e-4 / math.sqrt(k)
    shifted = np.asarray(a["light"]) + np.outer([-h, 0.0, h], [1.0, 0.0, 0.0])
    val = phi_derivatives(brdf, shifted, a["point"], a["normal"], a["tangent"], a["view"]).value
    fd_argmax = abs(val[0] - 2 * val[1] + val[2]) / h**2
    fd_plate = _fd_peak(scene, gbuf, 0.002)
    step = dq_2d(eps_from_tolerance(tolerance, scene.i_max), b2.B2, b2.B2_r)
    grid = LightGrid.covering((-0.2, 0.2), (-0.2, 0.2), step)
    fld = synthesize(scene, grid=grid, gbuf=gbuf, progress=False)
    novel = [PointLight((float(x), float(y), 0.0)) for x, y in rng.uniform(-0.15, 0.15, (lights, 2))]
    err, smooth = _relight_error(fld, scene, gbuf, novel,
                                 lambda x: relight(fld, [x], dtype=np.float64).image)
    bound = tolerance * (max(grid.dq, grid.dr) / step) ** 2
    worst = float(err[smooth].max())
    coarse = LightGrid.covering((-0.2, 0.2), (-0.2, 0.2), 2 * step)  # the bound is not slack
    cfld = synthesize(scene, grid=coarse, gbuf=gbuf, progress=False)
    cerr, _ = _relight_error(cfld, scene, gbuf, novel,
                             lambda x: relight(cfld, [x], dtype=np.float64).image)
    finite = bool(np.isfinite(err).all() and np.isfinite(cerr).all())
    ok = (fd_argmax <= b2.B2 * (1 + FD_REL) and fd_argmax >= b2.B2 * (1 - FD_REL)
          and fd_plate <= b2.B2 * (1 + FD_REL) and worst <= bound and finite)
    figs = {"k": k, "B2": b2.B2, "B2_r": b2.B2_r, "converged": b2.converged,
            "fd_at_argmax": fd_argmax, "fd_max_on_plate": fd_plate, "dq_2d": step,
            "grid": [grid.nq, grid.nr], "max_error": float(err.max()), "max_smooth": worst,
            "smooth_fraction": float(smooth.mean()), "bound": bound, "lights": lights,
            "coarse_grid": [coarse.nq, coarse.nr], "coarse_max": float(cerr.max()),
            "finite": finite}
    return Case(
        f"Lafortune k = {k:g} (mirror-like lobe)",
        "a lobe ~1/sqrt(k) wide: a coarse search misses the peak of d2Phi/dq2 and the "
        "spacing comes out too wide; float32 pow(x, k) near x = 1 loses digits",
        "B2 searched with seeds on the lobe peak (certified maximum); spacing from it",
        f"B2 {b2.B2:.5g}; finite differences at its arg-max {fd_argmax:.5g}, max on the plate "
        f"{fd_plate:.5g}; at dq = {step:.4g} ({grid.nq}x{grid.nr}) max error {worst:.2f} "
        f"over {lights} random lights (at 2 dq: {figs['coarse_max']:.1f})",
        f"FD within {FD_REL:.0%} of B2, none above; error <= {bound:.1f}", bool(ok), figs)


def _patch_grid(scene, gbuf, step: float, half: int) -> LightGrid:
    """A (2 half + 1)^2 patch of spacing ``step`` around the scene-grid light whose
    highlight is brightest (found on the scene's own grid)."""
    from rif.scenes.truth import render_grid, surface

    surf = surface(scene, gbuf)
    pos = scene.grid.positions().reshape(-1, 3)
    peak = np.zeros(len(pos))
    for sl, part in render_grid(scene, surf, pos):
        peak[sl] = part.max(axis=(1, 2))
    q, r = pos[int(np.argmax(peak)), :2]
    return LightGrid(q - half * step, step, 2 * half + 1, r - half * step, step, 2 * half + 1)


def stiff_grazing(rng=0, lights: int = 50, tolerance: float = DEFAULT_TOLERANCE,
                  ctx=None) -> Case:
    """The ``stiff`` preset (k = 800, views and lights at grazing angles) at its own 2D-safe
    bound on a light patch around its brightest highlight: NumPy float32 (and GL hardware
    half when ``ctx`` is given) within the bound on the smooth region."""
    from rif.core.relight import relight
    from rif.theory.sampling import scene_inputs, spacing_for
    from rif.scenes.scene import gbuffer, load_scene
    from rif.scenes.truth import synthesize

    rng = _rng(rng)
    scene = load_scene("stiff").with_resolution(48, 32)
    gbuf = gbuffer(scene)
    mats, z_min, views = scene_inputs(scene, gbuf)
    step = spacing_for([b for b, _ in mats], z_min, tolerance, scene.i_max, views,
                       scales=[s for _, s in mats])
    grid = _patch_grid(scene, gbuf, step, 12)
    fld = synthesize(scene, grid=grid, gbuf=gbuf, progress=False)
    (qa, qb), (ra, rb) = grid.q_range, grid.r_range
    novel = [PointLight((float(rng.uniform(qa, qb)), float(rng.uniform(ra, rb)), 0.0))
             for _ in range(lights)]
    err, smooth = _relight_error(fld, scene, gbuf, novel, lambda x: relight(fld, [x]).image)
    top = float(fld.samples.max())
    bound = tolerance * (max(grid.dq, grid.dr) / step) ** 2
    figs = {"dq_2d": step, "grid": [grid.nq, grid.nr], "patch_q": [qa, qb], "patch_r": [ra, rb],
            "max_smooth_numpy": float(err[smooth].max()), "bound": bound,
            "peak_over_i_max": top / scene.i_max, "smooth_fraction": float(smooth.mean())}
    cov = gbuf.coverage
    nv = np.einsum("hwk,hwk->hw", gbuf.normal, gbuf.view)[cov]
    figs["n_dot_v"] = [float(nv.min()), float(nv.max())]
    to_light = np.asarray([x.position for x in novel])[:, None] - gbuf.position[cov][None]
    nl = np.einsum("lpk,pk->lp", to_light / np.linalg.norm(to_light, axis=-1, keepdims=True),
                   gbuf.normal[cov])
    figs["n_dot_l_min_lit"] = float(nl[nl > 0].min())
    figs["finite"] = bool(np.isfinite(err).all())
    ok = figs["max_smooth_numpy"] <= bound and figs["finite"]
    measured = (f"N.V {nv.min():.2f}-{nv.max():.2f}, N.L down to {figs['n_dot_l_min_lit']:.3f}; "
                f"dq = {step:.3g} ({grid.nq}x{grid.nr} patch): NumPy max {figs['max_smooth_numpy']:.2f}")
    if ctx is not None:
        from rif.gl.relighter import GLRelighter

        with GLRelighter(fld, ctx=ctx, precision="half", variant="hardware") as gl:
            gerr, _ = _relight_error(fld, scene, gbuf, novel, lambda x: gl.relight([x]).image)
        half = 255.0 * top * HALF_UNIT_ROUNDOFF / scene.i_max
        figs.update(max_smooth_gl_half=float(gerr[smooth].max()), half_rounding=half,
                    gl_finite=bool(np.isfinite(gerr).all()))
        ok = ok and figs["max_smooth_gl_half"] <= bound + half and figs["gl_finite"]
        measured += f", GL hardware half {figs['max_smooth_gl_half']:.2f}"
    return Case(
        "stiff preset: k = 800, grazing views and grazing light",
        "grazing N.V magnifies the lobe's curvature (B2 ~ 1e5); highlights at 9 I_max; "
        "the full grid would need ~15000^2 samples",
        "bound from the views the camera produces; the report caps the full grid (and says "
        "so); here a patch at the true bound",
        measured + " greylevels on the smooth region",
        f"<= {bound:.1f} (+ half rounding {255 * top * HALF_UNIT_ROUNDOFF / scene.i_max:.2f})",
        bool(ok), figs)


def grazing_light(rng=0, lights: int = 50, tolerance: float = DEFAULT_TOLERANCE) -> Case:
    """Lights grazing a Lambertian sphere's limb: within the bound where the four samples
    are lit, within ``(dq + dr) B1 / z_min^3`` across the shadow edge."""
    from rif.theory.phi import search
    from rif.core.relight import relight
    from rif.theory.sampling import scene_inputs, spacing_for
    from rif.scenes.scene import gbuffer, load_scene
    from rif.scenes.truth import synthesize

    rng = _rng(rng)
    scene = load_scene("lambert-sphere").with_resolution(40, 30)
    gbuf = gbuffer(scene)
    mats, z_min, views = scene_inputs(scene, gbuf)
    brdf, scale = mats[0]
    step = spacing_for([brdf], z_min, tolerance, scene.i_max, views, scales=[scale])
    b1 = scale * search(brdf, z_min, "b1", views)[0].value
    grid = LightGrid.covering(scene.grid.q_range, scene.grid.r_range, step)
    fld = synthesize(scene, grid=grid, gbuf=gbuf, progress=False)
    (qa, qb), (ra, rb) = grid.q_range, grid.r_range
    novel = [PointLight((float(rng.uniform(qa, qb)), float(rng.uniform(ra, rb)), 0.0))
             for _ in range(lights)]
    err, smooth = _relight_error(fld, scene, gbuf, novel,
                                 lambda x: relight(fld, [x], dtype=np.float64).image)
    bound = tolerance * (max(grid.dq, grid.dr) / step) ** 2
    edge_bound = 255.0 / scene.i_max * (grid.dq + grid.dr) * b1 / z_min**3
    edge = ~smooth & gbuf.coverage[None]
    figs = {"dq_2d": step, "grid": [grid.nq, grid.nr], "B1": b1, "z_min": z_min,
            "max_smooth": float(err[smooth].max()), "bound": bound,
            "max_edge": float(err[edge].max()) if edge.any() else 0.0, "edge_bound": edge_bound,
            "edge_fraction": float(edge.sum() / max(1, smooth.sum() + edge.sum())),
            "finite": bool(np.isfinite(err).all())}
    ok = figs["max_smooth"] <= bound and figs["max_edge"] <= edge_bound and figs["finite"]
    return Case(
        "grazing light (shadow edge, N.L -> 0)",
        "N.L clamped at 0 makes Phi a kink: Eq. (1)'s O(dq^2) bound fails on the terminator",
        "nothing special: bilinear of the samples; the report separates 'max smooth'",
        f"smooth max {figs['max_smooth']:.2f}, across the edge max {figs['max_edge']:.2f} "
        f"({100 * figs['edge_fraction']:.1f}% of pixel-lights)",
        f"smooth <= {bound:.1f}; edge <= (dq+dr) B1/z_min^3 = {edge_bound:.1f}", bool(ok), figs)


# ----------------------------------------------------------------------------- grid cases


def small_field(name: str = "glossy-blob", size: tuple[int, int] = (32, 24), n: int = 7):
    """A preset at ``size`` with an ``n x n`` grid over its own range: ``(scene, gbuf, field)``."""
    from rif.scenes.scene import gbuffer, load_scene
    from rif.scenes.truth import synthesize

    scene = load_scene(name).with_resolution(*size)
    gbuf = gbuffer(scene)
    (qa, qb), (ra, rb) = scene.grid.q_range, scene.grid.r_range
    grid = LightGrid(qa, (qb - qa) / (n - 1), n, ra, (rb - ra) / (n - 1), n)
    return scene, gbuf, synthesize(scene, grid=grid, gbuf=gbuf, progress=False)


def _relighters(field_: Field, ctx):
    """``(name, relight(lights, policy) -> Relit, stated relative error)`` of every backend."""
    from rif.core.relight import relight

    out = [("numpy-float64", lambda ls, p: relight(field_, ls, policy=p, dtype=np.float64), 0.0),
           ("numpy-float32", lambda ls, p: relight(field_, ls, policy=p), 0.0)]
    if ctx is None:
        return out, []
    from rif.gl.relighter import GLRelighter

    renderer = ctx.info["GL_RENDERER"]
    h, w, _ = field_.shape
    made = []
    for variant, precision in GL_METHODS:
        gl = GLRelighter(field_, ctx=ctx, variant=variant, precision=precision)
        made.append(gl)
        rel = ARITH_ULPS * EPS32 + (HALF_UNIT_ROUNDOFF if precision == "half" else 0.0)
        if variant == "hardware":
            rel += filter_weight_error(renderer, w, h, field_.grid.count)
        rel += FLUSH_TINY / max(float(np.abs(field_.samples).max()), FLUSH_TINY)
        out.append((f"gl-{variant}-{precision}",
                    lambda ls, p, gl=gl: gl.relight(ls, policy=p), rel))
    return out, made


def grid_positions(rng=0, ctx=None) -> list[Case]:
    """A light exactly on a sample, on the grid's edge, and outside it (clamp, zero), every
    backend, on a real field: the rows' figures are max |relit - expected| / S."""
    rng = _rng(rng)
    _, gbuf, fld = small_field()
    g = fld.grid
    s = fld.samples.astype(np.float64)
    top = float(np.abs(s).max())
    i, j = int(rng.integers(0, g.nq)), int(rng.integers(0, g.nr))
    on = PointLight((g.q[i], g.r[j], 0.0))
    jr, w = int(rng.integers(0, g.nr - 1)), float(rng.uniform(0.05, 0.95))
    r_edge = g.r0 + (jr + w) * g.dr
    edge = PointLight((g.q_range[1], r_edge, 0.0))
    column = (1 - w) * s[jr, -1] + w * s[jr + 1, -1]
    out_light = PointLight((g.q_range[1] + float(rng.uniform(0.05, 2.0)) * g.dq, r_edge, 0.0))
    runners, made = _relighters(fld, ctx)
    figs: dict[str, dict] = {"on_sample": {}, "edge": {}, "clamp": {}, "zero": {}}
    ok = {"on_sample": True, "edge": True, "outside": True}
    try:
        for name, run, rel in runners:
            a = run([on], "zero")
            d = float(np.abs(a.image - s[j, i]).max()) / top
            figs["on_sample"][name] = d
            ok["on_sample"] &= d <= rel and bool(a.coverage[gbuf.coverage].all())
            b = run([edge], "zero")
            d = float(np.abs(b.image - column).max()) / top
            figs["edge"][name] = d
            ok["edge"] &= d <= rel + 2 * EPS32 and bool(b.coverage[gbuf.coverage].all())
            c = run([out_light], "clamp")
            d = float(np.abs(c.image - column).max()) / top
            figs["clamp"][name] = d
            z = run([out_light], "zero")
            figs["zero"][name] = {"max_abs": float(np.abs(z.image).max()),
                                  "covered": int(z.coverage.sum())}
            ok["outside"] &= (d <= rel + 2 * EPS32 and figs["zero"][name]["max_abs"] == 0.0
                              and figs["zero"][name]["covered"] == 0)
    finally:
        for gl in made:
            gl.release()
    names = [n for n, _, _ in runners]
    worst = {k: max(v.values()) for k, v in figs.items() if k != "zero"}
    common = {"backends": names, "sample": [i, j], "edge_weight": w, "S": top}
    return [
        Case("light exactly on a sample",
             "weights 1 - 1e-16 mix in a neighbour; a snap off by one cell",
             "grid coordinates within 1e-9 of an integer snap to it: weights exactly 0 and 1",
             f"max |relit - sample| / S: {worst['on_sample']:.2e} over {len(names)} backends "
             f"(NumPy {max(figs['on_sample']['numpy-float64'], figs['on_sample']['numpy-float32']):.0e})",
             "NumPy bit-exact; GL storage/filter rounding", ok["on_sample"],
             {**common, "deviation": figs["on_sample"]}),
        Case("light on the grid's edge",
             "the cell index nq - 1 reads past the last sample (or the light counts as outside)",
             "inside; the last cell with weight 1 on its far column",
             f"max |relit - column interpolation| / S: {worst['edge']:.2e}; coverage full",
             "as on a sample", ok["edge"], {**common, "deviation": figs["edge"]}),
        Case("light outside the grid (clamp / zero)",
             "indices past the array: garbage or a crash, silently",
             "declared policy: clamp to the edge sample, or zero with the coverage mask off",
             f"clamp = edge value within {worst['clamp']:.2e} S; zero: image 0, no pixel covered",
             "clamp as on a sample; zero exactly 0", ok["outside"],
             {**common, "clamp": figs["clamp"], "zero": figs["zero"]}),
    ]


# ----------------------------------------------------------------------------- storage


def beyond_half(rng=0, ctx=None, scales: tuple[float, ...] = (1e6, 1e30)) -> Case:
    """Samples beyond half range (65504) in a half field file and in GL half textures:
    scaled by a power of two, never inf; relative error within half's rounding."""
    from rif.io.fieldfile import read_field, read_header, write_field
    from rif.core.relight import relight

    rng = _rng(rng)
    _, _, base = small_field(n=4)
    figs, ok = {}, True
    light = [PointLight((float(rng.uniform(*base.grid.q_range)),
                         float(rng.uniform(*base.grid.r_range)), 0.0))]
    for scale in scales:
        fld = replace(base, samples=(base.samples.astype(np.float64) * scale).astype(np.float32),
                      i_max=base.i_max * scale)
        s = fld.samples.astype(np.float64)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "big.exr"
            write_field(path, fld, precision="half")
            scale_log2 = read_header(path)[0]["scale_log2"]
            back = read_field(path).samples.astype(np.float64)
        big = np.abs(s) >= 2.0**-14 * np.abs(s).max()  # normal after the storage scale
        rel = float(np.max(np.abs(back - s)[big] / np.abs(s)[big]))
        f = {"file_finite": bool(np.isfinite(back).all()), "file_rel_error": rel,
             "max_sample": float(np.abs(s).max()), "file_scale_log2": int(scale_log2)}
        ok &= f["file_finite"] and rel <= HALF_UNIT_ROUNDOFF
        if ctx is not None:
            from rif.gl.relighter import GLRelighter

            want = relight(fld, light, dtype=np.float64).image
            with GLRelighter(fld, ctx=ctx, precision="half") as gl:
                got = gl.relight(light).image
                f["gl_storage_scale"] = gl.storage_scale
            f["gl_finite"] = bool(np.isfinite(got).all())
            f["gl_error_over_S"] = float(np.abs(got - want).max() / np.abs(s).max())
            h, w, _ = fld.shape
            stated = HALF_UNIT_ROUNDOFF + ARITH_ULPS * EPS32 + filter_weight_error(
                ctx.info["GL_RENDERER"], w, h, fld.grid.count)
            f["gl_stated"] = stated
            ok &= f["gl_finite"] and f["gl_error_over_S"] <= stated
        figs[f"{scale:g}"] = f
    worst = max(f["file_rel_error"] for f in figs.values())
    gl_part = ("; GL half error / S "
               + ", ".join(f"{v['gl_error_over_S']:.1e}" for v in figs.values())
               if ctx is not None else "")
    return Case(
        "sample values beyond half range",
        "float16 overflows above 65504: inf in the file or the texture",
        "a power-of-two scale (file: halfScaleLog2; GL: u_storage_scale) keeps the largest "
        "sample below 2^15; exact to undo",
        f"samples up to {max(f['max_sample'] for f in figs.values()):.1e}: all finite, file "
        f"relative error {worst:.2e}{gl_part}",
        f"<= 2^-11 relative (file); GL <= {figs[f'{scales[0]:g}'].get('gl_stated', 0):.1e} S",
        bool(ok), figs)


def nonfinite_input(ctx=None) -> list[Case]:
    """NaN/Inf in a field: ``rif.Field`` refuses non-finite samples, so neither a file
    nor a texture nor a relight ever sees one (``ctx`` is accepted for the shared
    signature of the cases)."""
    _, _, base = small_field(n=4)
    s = base.samples.copy()
    s[1, 2, 5, 7, 0] = np.nan
    s[2, 1, 6, 9, 0] = np.inf
    try:
        replace(base, samples=s)
    except InputError as exc:
        return [Case("NaN/Inf in a field (files, textures, rif.Field)",
                     "NaN spreads through interpolation and superposition; inf in half storage",
                     "rif.Field refuses non-finite samples", "refused by rif.Field", "rejected",
                     True, {"rejected": {"field": str(exc)}, "rejected_by_field": True})]
    return [Case("NaN/Inf in a field (files, textures, rif.Field)",
                 "NaN spreads through interpolation and superposition; inf in half storage",
                 "rif.Field accepted non-finite samples", "accepted", "rejected", False,
                 {"rejected_by_field": False})]


def run_cases(ctx=None, seed: int = 2002) -> list[dict]:
    """Every case with a fixed seed (the report's table), as dicts."""
    rng = np.random.default_rng(seed)
    cases = [lafortune_stiff(rng), stiff_grazing(rng, ctx=ctx), grazing_light(rng),
             *grid_positions(rng, ctx), beyond_half(rng, ctx), *nonfinite_input(ctx),
             *offplane_limits(ctx)]
    return [c.as_dict() for c in cases]




# ----------------------------------------------------------------------------- off-plane


def offplane_limits(ctx=None) -> list[Case]:
    """The off-plane extremes, measured for the report (asserted, with GL against NumPy, by
    ``tests/test_extreme_offplane.py``): a light touching the surface, ``L_z -> 0-``,
    ``L_z -> -inf``, depth at and beyond the infinity depth, grazing rays (``cos phi -> 0``)."""
    from rif.core.layers import layer_depth
    from rif.core.lights import DirectionalLight
    from rif.core.relight import relight, surface_points

    _, _, fld = small_field("lambert-sphere", (40, 30), 9)
    to_g = 255.0 / fld.i_max
    points, valid = surface_points(fld)
    v, u = (int(x) for x in np.argwhere(valid)[len(np.argwhere(valid)) // 3])
    rows = []

    def finite(lights, depth=None) -> bool:
        ok = bool(np.isfinite(relight(fld, lights, depth=depth).image).all())
        if ctx is not None:
            from rif.gl.relighter import GLRelighter

            with GLRelighter(fld, ctx=ctx) as gl:
                ok &= bool(np.isfinite(gl.relight(lights, depth=depth).image).all())
        return ok

    touch = [PointLight(tuple(points[v, u] + (0.0, 0.0, dz))) for dz in (0.0, 1e-9, -1e-9)]
    ok = all(finite([x]) for x in touch)
    rows.append(Case("a light touching the surface (d -> 0)", "1/d^2 -> inf, 0/0 directions",
                     "the light must be on the camera's side (L_z < A_z): else unlit",
                     f"on the point and 1e-9 either side: finite ({'NumPy and GL' if ctx else 'NumPy'})",
                     "finite", ok, {"dz": [0.0, 1e-9, -1e-9]}))
    on = PointLight((0.3, -0.2, 0.0))
    base = relight(fld, [on], dtype=np.float64).image
    gaps = {h: float(np.abs(relight(fld, [PointLight((0.3, -0.2, -h))], dtype=np.float64)
                            .image - base).max() * to_g) for h in (1e-1, 1e-3, 1e-6, 1e-9)}
    slope = [gaps[h] / h for h in (1e-3, 1e-6, 1e-9)]
    ok = gaps[1e-9] < 1e-5 and max(slope) <= 1.02 * min(slope)
    rows.append(Case("off-plane light at L_z -> 0-", "t = A_z / (A_z - L_z) and the attenuation "
                     "jump away from the on-plane result", "the same formula; exact at L_z = 0",
                     "max |off - on| " + ", ".join(f"{g:.2g}" for g in gaps.values())
                     + " greylevels at L_z = -1e-1, -1e-3, -1e-6, -1e-9 (first order)",
                     "-> 0 as O(L_z)", bool(ok), {"gaps": {f"{h:g}": g for h, g in gaps.items()}}))
    w = np.array([0.2, -0.1, -1.0]) / np.linalg.norm([0.2, -0.1, -1.0])
    sun = relight(fld, [DirectionalLight(tuple(w))], dtype=np.float64).image
    centre = np.array([0.0, 0.0, 3.0])
    far = {d: float(np.abs(relight(fld, [PointLight(tuple(centre + d * w), d * d)],
                                   dtype=np.float64).image - sun).max() * to_g)
           for d in (1e2, 1e4, 1e6)}
    ok = far[1e4] <= 1.1e-2 * far[1e2] and far[1e6] <= 1.1e-2 * far[1e4] + 1e-9
    rows.append(Case("off-plane light at L_z -> -inf", "q* and |A q*|^2 / |A L|^2 lose digits",
                     "a point light of intensity d^2 tends to the directional light",
                     "max |point - directional| " + ", ".join(f"{g:.2g}" for g in far.values())
                     + " greylevels at d = 1e2, 1e4, 1e6", "-> 0 as O(1/d)", bool(ok),
                     {"gaps": {f"{d:g}": g for d, g in far.items()}}))
    layered = layer_depth(fld, "auto")
    deep = np.where(np.isfinite(fld.depth), fld.depth.astype(np.float64) * 1e3, np.inf)
    lights = [PointLight((0.3, -0.2, -1.0)), DirectionalLight((0.2, 0.1, -1.0), 0.5)]
    ok = finite(lights, layered) and finite(lights, deep)
    rows.append(Case("depth at and beyond the infinity depth",
                     "Eq. (7) has no root past a_hat = 0.3441: the layer table never ends",
                     "the last auto layer is [a_n, inf); deeper pixels use it",
                     f"auto: {layered.count} layers, last infinite: "
                     f"{not math.isfinite(layered.table.boundaries[-1])}; depth x1e3: finite",
                     "finite", ok and not math.isfinite(layered.table.boundaries[-1]),
                     {"layers": layered.count}))
    tilt = math.radians(84)
    R = np.array([[1, 0, 0], [0, math.cos(tilt), math.sin(tilt)],
                  [0, -math.sin(tilt), math.cos(tilt)]]).T
    h, wd = fld.shape[:2]
    K = np.array([[4.0 * wd, 0, (wd - 1) / 2], [0, 4.0 * wd, (h - 1) / 2], [0, 0, 1]])
    cam = Camera(K, R, np.array([0.0, -2.0, -0.2]), wd, h)
    c = cam.rays()[..., 2]
    grazing = Field(fld.samples, fld.grid, cam, fld.i_max,
                    depth=((1.0 - cam.C[2]) / c).astype(np.float32))
    try:
        layer_depth(grazing, "auto", tolerance=1.0)
        refused = None
    except InputError as exc:
        refused = str(exc)
    img = relight(grazing, lights).image
    ok = refused is not None and bool(np.isfinite(img).all())
    rows.append(Case("grazing rays (cos phi -> 0)", "A = C + a V and q* lose ~1/cos phi digits; "
                     "the radiometric layers thin out without end",
                     "exact depth works; auto layers refuse with a message (give N or exact)",
                     f"cos phi {c.min():.3f}-{c.max():.3f}: exact finite; auto refused",
                     "finite / refused", ok, {"cos_phi": [float(c.min()), float(c.max())],
                                              "auto_refused": refused}))
    return rows


__all__ = ["Case", "beyond_half", "grazing_light", "grid_positions", "lafortune_stiff",
           "nonfinite_input", "offplane_limits", "plate_scene", "run_cases", "small_field",
           "stiff_grazing"]
