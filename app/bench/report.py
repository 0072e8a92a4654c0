"""The benchmark report (``rif bench report``): every way of relighting, its error and its cost.

For each scene preset a matrix of configurations is measured on the same work in one run:

- **spacing** of the light grid: 0.5x, 1x and 2x the 2D-safe bound and the paper's Eq. (3)
  bound (``rif.theory.sampling.scene_spacing``), each grid capped at ``max_axis`` samples per axis
  (a *stretch* multiplies every spacing of the scene by the same factor when the finest
  would exceed it; the achieved spacing and its ratio to the bound are reported);
- **method**: NumPy float64 and float32; GL hardware-filtered and exact, half and float
  storage; the baselines PTM (RGB, LRGB) and HSH (orders 2, 3) fitted to the 1x samples,
  directions per pixel (from depth) or from the object centre (``rif.recover.baselines``),
  evaluated in NumPy float64 and in GLSL with float or half coefficients
  (``rif.gl.baseline``);
- **lights**: on-plane point lights; off-plane point lights and directional lights with
  depth ``exact`` (the field's), ``auto`` (the paper's layers, Eq. 6/7) or ``N`` equal
  layers in ``z``; superposition of 1, 4 and 16 lights.

- **field kind**: spacing ``dir-1x`` is a directional field (lights at infinity over a
  ``(u, v)`` grid, ``rif.core.directional``) at its 2D-safe directional bound: directional
  lights read it without depth, on- and off-plane point lights from each depth spec.

The spacing sweep runs with one light per frame; superposition (4, 16) runs at 1x. A
configuration that cannot run (no GL, a GL path without off-plane lights, layers that
cannot be built) is kept with ``status = "unavailable"`` and the reason, never skipped.

Per configuration: the **error** against the float64 truth (``rif.scenes.truth.exposure``, computed
once per scene for a pool of random novel lights and shared by every configuration; a
frame of ``n`` lights superposes ``n`` pool lights at intensity ``1/n``), in greylevels over
the pixels the method covers (policy ``zero``; ``coverage`` says how many): max, p99,
mean, the fraction over the tolerance and a histogram; the **run time** (median ms per
frame after warm-up, GL synchronised with ``glFinish``) beside the **memory floor** (the
bytes one frame must read at the bandwidth measured in the same run); the **storage**
(bytes the method holds: samples as uploaded, depth, coefficients).

The NumPy core never imports moderngl: the GL pieces are imported when a GL method runs.
Timing and bandwidth come from the caller (``timer``, ``bandwidth``) so the benchmark
command shares its helpers with ``rif bench gpu``.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rif.errors import InputError
from rif.core.field import Field
from rif.core.lights import Light, needs_depth
from rif.core.metrics import DEFAULT_TOLERANCE, greylevel_error
from rif.core.relight import Relit, relight
from app.bench.report_scene import (
    DIRECTIONAL_LABEL, KINDS, SPACINGS, GridChoice, SceneWork, depth_for, frame_lights, frame_truth, prepare_scene,
    smooth_mask,
)

RIF_METHODS = ("numpy-float64", "numpy-float32", "gl-hardware-half", "gl-hardware-float",
               "gl-exact-half", "gl-exact-float")
BASELINE_MODELS = ("ptm-rgb", "ptm-lrgb", "hsh2", "hsh3")
DIRECTION_MODES = ("per-pixel", "centre")
BASELINE_BACKENDS = ("numpy", "gl-float", "gl-half")  # NumPy float64; GLSL with float/half storage
DEPTHS = ("exact", "auto", "1", "4", "16")
COUNTS = (1, 4, 16)
POLICY = "zero"  # uncovered pixels are excluded (and counted), never scored as garbage
HIST_STEP, HIST_BINS = 0.25, 256  # quarter-greylevel bins up to 64, the last open-ended
MIN_FRAMES = 50  # the issue: at least 50 random novel lights per configuration


@dataclass(frozen=True)
class ReportOptions:
    """What to measure. ``width=None`` takes half the scene's width (``64`` with quick)."""

    scenes: tuple[str, ...]
    quick: bool = False
    width: int | None = None
    max_axis: int = 151
    frames: int = MIN_FRAMES
    timing_frames: int = 20
    warmup: int = 3
    tolerance: float = DEFAULT_TOLERANCE
    seed: int = 2002
    spacings: tuple[str, ...] = tuple(SPACINGS)
    methods: tuple[str, ...] = RIF_METHODS
    kinds: tuple[str, ...] = KINDS
    depths: tuple[str, ...] = DEPTHS
    counts: tuple[int, ...] = COUNTS
    baselines: tuple[str, ...] = BASELINE_MODELS
    direction_modes: tuple[str, ...] = DIRECTION_MODES
    baseline_backends: tuple[str, ...] = BASELINE_BACKENDS
    gl: bool = True
    progress: bool = False

    def __post_init__(self) -> None:
        if self.frames < MIN_FRAMES:
            raise InputError(f"frames must be >= {MIN_FRAMES} novel lights, not {self.frames}")
        if self.max_axis < 2:
            raise InputError(f"max_axis must be >= 2 samples per axis, not {self.max_axis}")
        if self.timing_frames < 1 or self.warmup < 0:
            raise InputError(f"timing needs >= 1 frame and >= 0 warm-up, not "
                             f"{self.timing_frames}, {self.warmup}")
        for name, values, known in (("spacing", self.spacings, SPACINGS),
                                    ("method", self.methods, RIF_METHODS),
                                    ("light kind", self.kinds, KINDS),
                                    ("baseline", self.baselines, BASELINE_MODELS),
                                    ("direction mode", self.direction_modes, DIRECTION_MODES),
                                    ("baseline backend", self.baseline_backends,
                                     BASELINE_BACKENDS)):
            bad = [v for v in values if v not in known]
            if bad:
                raise InputError(f"unknown {name} {bad[0]!r}; choose from {tuple(known)}")
        for d in self.depths:
            if d not in ("exact", "auto") and not (d.isdigit() and int(d) >= 1):
                raise InputError(f"depth must be 'exact', 'auto' or a layer count >= 1, not {d!r}")
        if "1x" not in self.spacings:
            raise InputError("the spacings must include '1x' (superposition and baselines "
                             "run there)")

    @classmethod
    def quick_subset(cls, scenes: Sequence[str] = ("glossy-blob",), **kw) -> ReportOptions:
        """The ``--quick`` subset: one scene, 64 px wide, every dimension at fewer values."""
        base = dict(scenes=tuple(scenes), quick=True, width=64, max_axis=101, timing_frames=5,
                    warmup=1, depths=("exact", "auto", "4"), counts=(1, 16),
                    baselines=("ptm-rgb", "hsh3"), baseline_backends=("numpy", "gl-half"))
        return cls(**{**base, **kw})


# ----------------------------------------------------------------------------- runners


class Unavailable(Exception):  # noqa: N818 -- a status, not an error
    """A configuration that cannot run here; the message says why."""


class Runner:
    """One way of producing relit images: ``relit(lights, depth)`` for the error,
    ``step(lights, depth)`` for the timing (synchronised), and its byte counts."""

    method: str
    sample_bytes: int = 4

    def relit(self, lights: list[Light], depth: np.ndarray | None) -> Relit:
        raise NotImplementedError

    def step(self, lights: list[Light], depth: np.ndarray | None) -> None:
        self.relit(lights, depth)

    def storage_bytes(self, depth_bytes: int) -> int:
        """Bytes held: the field (or coefficients) plus ``depth_bytes`` of depth if used."""
        raise NotImplementedError

    def frame_bytes(self, n: int, depth_bytes: int) -> int:
        """The memory floor's bytes: what one frame of ``n`` lights must read."""
        raise NotImplementedError

    def release(self) -> None:
        pass


class RifRunner(Runner):
    """The RIF relighters: 4 samples per light per pixel; depth as a float32 map."""

    def __init__(self, method: str, field_: Field, ctx=None) -> None:
        self.method, self.field = method, field_
        parts = method.split("-")
        self.gl = None
        if parts[0] == "numpy":
            self.dtype = np.dtype(parts[1])
            self.sample_bytes = 4  # the field is float32 in memory either way
        else:
            from rif.gl.relighter import GLRelighter

            self.variant, self.precision = parts[1], parts[2]
            self.sample_bytes = 2 if self.precision == "half" else 4
            self.gl = GLRelighter(field_, ctx=ctx, precision=self.precision,
                                  variant=self.variant)

    def relit(self, lights, depth):
        if self.gl is None:
            return relight(self.field, lights, policy=POLICY, dtype=self.dtype, depth=depth)
        needs = needs_depth(lights, self.field.light_kind)
        try:
            if needs:
                return self.gl.relight(lights, policy=POLICY, depth=depth)
            return self.gl.relight(lights, policy=POLICY)
        except InputError as exc:
            raise Unavailable(f"{self.method}: {' '.join(str(exc).split())}") from None

    def step(self, lights, depth):
        if self.gl is None:
            self.relit(lights, depth)
            return
        self.gl.render(lights, POLICY, depth=depth if needs_depth(lights, self.field.light_kind) else None)
        self.gl.ctx.finish()

    def storage_bytes(self, depth_bytes):
        h, w, c = self.field.shape
        return self.field.grid.count * h * w * c * self.sample_bytes + depth_bytes

    def frame_bytes(self, n, depth_bytes):
        h, w, c = self.field.shape
        return 4 * n * h * w * c * self.sample_bytes + depth_bytes

    def release(self):
        if self.gl is not None:
            self.gl.release()
            self.gl = None


class BaselineRunner(Runner):
    """A PTM/HSH fit (``rif.recover.baselines``, one per scene, model and direction mode, shared by
    its backends) evaluated in NumPy float64 or in GLSL (``rif.gl.baseline``): one
    coefficient read per pixel per frame."""

    def __init__(self, model: str, mode: str, field_: Field, fits: dict, backend: str = "numpy",
                 ctx=None) -> None:
        from rif.recover.baselines import fit

        self.method = f"{model}/{mode}" + ("" if backend == "numpy" else f"/{backend}")
        self.model, self.mode, self.field, self.backend = model, mode, field_, backend
        if (model, mode) not in fits:
            t = time.perf_counter()
            fits[(model, mode)] = (fit(field_, model, direction_mode=mode),
                                   time.perf_counter() - t)
        self.fit, self.fit_seconds = fits[(model, mode)]
        mask = field_.mask if field_.mask is not None else np.ones(field_.shape[:2], bool)
        self._coverage = mask
        self.gl = None
        if backend != "numpy":
            from rif.gl.baseline import GLBaseline

            self.gl = GLBaseline(self.fit, ctx=ctx, precision=backend.split("-")[1],
                                 mask=field_.mask)

    def relit(self, lights, depth):
        if self.gl is not None:
            return self.gl.relight(lights)
        return Relit(self.fit.evaluate(lights), self._coverage)

    def step(self, lights, depth):
        if self.gl is None:
            self.relit(lights, depth)
            return
        self.gl.render(lights)
        self.gl.ctx.finish()

    def storage_bytes(self, depth_bytes):
        if self.gl is not None:
            return self.gl.nbytes  # coefficients (+ chroma) as stored, points as float32 xyz
        h, w, _ = self.field.shape  # per-pixel directions need each pixel's depth
        return self.fit.storage_bytes("float32") + 4 * h * w * (self.mode == "per-pixel")

    def frame_bytes(self, n, depth_bytes):
        return self.storage_bytes(depth_bytes)

    def release(self):
        if self.gl is not None:
            self.gl.release()
            self.gl = None


# ----------------------------------------------------------------------------- measuring


def hist_edges() -> np.ndarray:
    """The greylevel bin edges of every histogram, float64 ``(HIST_BINS + 1,)``."""
    return HIST_STEP * np.arange(HIST_BINS + 1, dtype=np.float64)


def _hist(values: np.ndarray) -> list[int]:
    """Counts per bin of ``hist_edges()``, trailing empty bins left out."""
    edges = hist_edges()
    counts, _ = np.histogram(np.minimum(values, edges[-2] + 0.5 * HIST_STEP), bins=edges)
    used = np.nonzero(counts)[0]
    return counts[: used[-1] + 1 if used.size else 0].tolist()


def measure_error(runner: Runner, work: SceneWork, kind: str, n: int, depth,
                  tolerance: float) -> dict:
    """Error statistics of ``runner`` over the frames of ``(kind, n)``, in greylevels, over
    the pixels it covers: ``max, p99, mean, over_fraction, histogram``; ``max_smooth`` and
    ``smooth_fraction`` over the pixels off every shadow edge (``smooth_mask``);
    ``coverage`` (mean fraction of the scene's pixels covered), ``nonfinite`` (covered
    pixels holding NaN/Inf: excluded from the statistics and counted here)."""
    pool = work.pools[kind]
    mask = work.gbuf.coverage
    grid = runner.field.grid
    values, smooth, covered, nonfinite = [], [], [], 0
    for idx in work.frames[(kind, n)]:
        lights = frame_lights(pool, idx)
        out = runner.relit(lights, depth)
        cov = out.coverage & mask
        bad = cov & ~np.all(np.isfinite(out.image), axis=-1)
        nonfinite += int(np.count_nonzero(bad))
        err = greylevel_error(np.where(bad[..., None], 0.0, out.image), frame_truth(pool, idx),
                              work.i_max)
        use = cov & ~bad
        values.append(err[use])
        smooth.append(err[use & smooth_mask(work.gbuf, grid, lights, runner.field.light_kind)])
        covered.append(np.count_nonzero(cov) / max(1, np.count_nonzero(mask)))
    v, vs = np.concatenate(values), np.concatenate(smooth)
    if v.size == 0:
        return {"max": None, "p99": None, "mean": None, "over_fraction": None,
                "max_smooth": None, "smooth_fraction": 0.0, "coverage": 0.0,
                "nonfinite": nonfinite, "pixels": 0, "histogram": []}
    return {"max": float(v.max()), "p99": float(np.percentile(v, 99)), "mean": float(v.mean()),
            "over_fraction": float(np.mean(v > tolerance)),
            "max_smooth": float(vs.max()) if vs.size else None,
            "smooth_fraction": vs.size / v.size, "coverage": float(np.mean(covered)),
            "nonfinite": nonfinite, "pixels": int(v.size), "histogram": _hist(v)}


def measure_time(runner: Runner, work: SceneWork, kind: str, n: int, depth, timer: Callable,
                 frames: int, warmup: int) -> float:
    """Median ms per frame of the first frame's lights (``timer(step, frames, warmup)``)."""
    lights = frame_lights(work.pools[kind], work.frames[(kind, n)][0])
    return float(timer(lambda: runner.step(lights, depth), frames, warmup))


def config_cells(opts: ReportOptions, grids: dict[str, GridChoice]) -> list[dict]:
    """Every (spacing, method, kind, depth, count) cell, in report order."""
    cells = []
    lights = [(k, None) for k in opts.kinds if k == "on-plane"] + [
        (k, d) for k in opts.kinds if k != "on-plane" for d in opts.depths]
    # on a directional field, directional lights need no depth and point lights need it
    on_directional = [(k, None) for k in opts.kinds if k == "directional"] + [
        (k, d) for k in opts.kinds if k != "directional" for d in opts.depths]
    for label in opts.spacings:
        counts = opts.counts if label == "1x" else tuple(c for c in opts.counts if c == 1)
        for method in opts.methods:
            for kind, d in (on_directional if label == DIRECTIONAL_LABEL else lights):
                for n in counts:
                    cells.append({"spacing": label, "method": method, "family": "rif",
                                  "kind": kind, "depth": d, "lights": n})
    for model in opts.baselines:
        for mode in opts.direction_modes:
            for backend in opts.baseline_backends:
                method = f"{model}/{mode}" + ("" if backend == "numpy" else f"/{backend}")
                for kind in opts.kinds:
                    for n in opts.counts:
                        cells.append({"spacing": "1x", "method": method,
                                      "family": "ptm" if model.startswith("ptm") else "hsh",
                                      "kind": kind,
                                      "depth": None if kind == "on-plane" else "exact",
                                      "lights": n})
    return cells


def config_id(cell: dict) -> str:
    d = "" if cell["depth"] is None else f"/depth={cell['depth']}"
    return f"{cell['spacing']}/{cell['method']}/{cell['kind']}{d}/n={cell['lights']}"




# ----------------------------------------------------------------------------- driver


def _split_method(method: str) -> dict:
    """``backend``, ``variant``, ``precision`` of a method name (a baseline's variant is its
    direction mode; NumPy baselines evaluate in float64)."""
    parts = method.split("-")
    if parts[0] == "numpy":
        return {"backend": "numpy", "variant": "reference", "precision": parts[1]}
    if parts[0] == "gl":
        return {"backend": "gl", "variant": parts[1], "precision": parts[2]}
    model_mode_backend = method.split("/")
    if len(model_mode_backend) == 3:
        return {"backend": "gl", "variant": model_mode_backend[1],
                "precision": model_mode_backend[2].split("-")[1]}
    return {"backend": "numpy", "variant": model_mode_backend[1], "precision": "float64"}


def _make_runner(work: SceneWork, cell: dict, ctx, gl_reason: str | None) -> Runner:
    field_ = work.field_for(cell["spacing"])
    if cell["family"] != "rif":
        model, mode, *gl = cell["method"].split("/")
        if gl and gl_reason is not None:
            raise Unavailable(gl_reason)
        return BaselineRunner(model, mode, field_, work.fits, gl[0] if gl else "numpy", ctx)
    if cell["method"].startswith("gl"):
        if gl_reason is not None:
            raise Unavailable(gl_reason)
        try:
            return RifRunner(cell["method"], field_, ctx)
        except InputError as exc:
            raise Unavailable(f"{cell['method']}: {' '.join(str(exc).split())}") from None
    return RifRunner(cell["method"], field_)


def _row(work: SceneWork, cell: dict) -> dict:
    """The row's description; ``bound`` is the 2D-safe on-plane error bound at the achieved
    spacing, ``n_e (max(dq, dr) / dq_2d)^2`` greylevels (RIF methods, on-plane lights)."""
    g = work.grids[cell["spacing"]]
    directional = cell["spacing"] == DIRECTIONAL_LABEL
    ratio = max(g.grid.dq, g.grid.dr) / (g.bound if directional else work.bounds["dq_2d"])
    no_depth = "directional" if directional else "on-plane"  # the kind read without depth
    bound = (work.bounds["tolerance"] * ratio**2
             if cell["family"] == "rif" and cell["kind"] == no_depth else None)
    return {"id": f"{work.name}/{config_id(cell)}", "scene": work.name, **cell,
            **_split_method(cell["method"]), "status": "ok", "reason": None,
            "grid": [g.grid.nq, g.grid.nr], "dq": g.grid.dq, "dr": g.grid.dr,
            "capped": g.stretch > 1.0, "achieved_over_bound": g.as_dict()["achieved_over_bound"],
            "bound": bound, "field_kind": "directional" if directional else "point"}


def measure_cell(work: SceneWork, cell: dict, runner: Runner, opts: ReportOptions,
                 timer: Callable, bandwidth: float) -> dict:
    """One configuration's row: error, time, floor, storage (or why it is unavailable)."""
    row = _row(work, cell)
    depth, info = None, {}
    try:
        if cell["depth"] is not None:
            depth, info = depth_for(work, runner.field, cell["depth"], opts.tolerance)
        row.update(measure_error(runner, work, cell["kind"], cell["lights"], depth,
                                 opts.tolerance))
        ms = measure_time(runner, work, cell["kind"], cell["lights"], depth, timer,
                          opts.timing_frames, opts.warmup)
    except (Unavailable, InputError) as exc:
        row.update(status="unavailable", reason=" ".join(str(exc).split()))
        return row
    dbytes = info.get("bytes", 0)
    nbytes = runner.frame_bytes(cell["lights"], dbytes)
    floor = nbytes / bandwidth * 1e3
    row.update(ms=ms, frame_bytes=nbytes, floor_ms=floor, ratio_to_floor=ms / floor,
               storage_bytes=runner.storage_bytes(dbytes), depth_layers=info.get("layers"))
    if isinstance(runner, BaselineRunner):
        row["fit_seconds"] = runner.fit_seconds
    return row


def _bar(total: int, desc: str, enabled: bool):
    if not (enabled and sys.stderr.isatty()):
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="config", leave=False, file=sys.stderr)


def run_scene(work: SceneWork, opts: ReportOptions, timer: Callable, bandwidth: float,
              ctx=None, gl_reason: str | None = None) -> list[dict]:
    """Every configuration of one scene, grouped so each field and relighter is made once."""
    cells = config_cells(opts, work.grids)
    rows, bar = [], _bar(len(cells), work.name, opts.progress)
    groups: dict[tuple[str, str], list[dict]] = {}
    for cell in cells:
        groups.setdefault((cell["spacing"], cell["method"]), []).append(cell)
    spacing_done = None
    for (spacing, _method), group in groups.items():
        if spacing_done not in (None, spacing, "1x"):
            work.release_fields(keep="1x")
        spacing_done = spacing
        try:
            runner = _make_runner(work, group[0], ctx, gl_reason)
        except (Unavailable, InputError) as exc:
            for cell in group:
                rows.append({**_row(work, cell), "status": "unavailable",
                             "reason": " ".join(str(exc).split())})
            if bar is not None:
                bar.update(len(group))
            continue
        try:
            for cell in group:
                rows.append(measure_cell(work, cell, runner, opts, timer, bandwidth))
                if bar is not None:
                    bar.update()
        finally:
            runner.release()
    if bar is not None:
        bar.close()
    work.release_fields(keep="")
    return rows


def pareto_front(rows: Sequence[dict], x: str = "ms", y: str = "p99") -> list[str]:
    """Ids of the rows no other row beats on both ``x`` and ``y`` (lower is better)."""
    ok = sorted((r for r in rows if r["status"] == "ok" and r.get(y) is not None),
                key=lambda r: (r[x], r[y]))
    front, best = [], math.inf
    for r in ok:
        if r[y] < best:
            front.append(r["id"])
            best = r[y]
    return front


def scene_summary(work: SceneWork, rows: list[dict]) -> dict:
    """The per-scene figures of ``report.json``: resolution, bounds, grids, pools, fronts."""
    cam = work.scene.camera
    depths = {k: v[1] for k, v in work.depths.items()}
    return {
        "resolution": [cam.width, cam.height], "channels": work.scene.channels,
        "i_max": work.i_max, "covered_pixels": int(work.gbuf.coverage.sum()),
        "grid_range": {"q": list(work.scene.grid.q_range), "r": list(work.scene.grid.r_range)},
        "bounds": work.bounds, "grids": {k: g.as_dict() for k, g in work.grids.items()},
        "novel_lights": {k: len(p.lights) for k, p in work.pools.items()},
        "centre": work.centre.tolist(), "depths": depths, "seconds": work.seconds,
        "pareto_time_p99": pareto_front(rows, "ms", "p99"),
        "pareto_time_max": pareto_front(rows, "ms", "max"),
        "pareto_storage_p99": pareto_front(rows, "storage_bytes", "p99"),
        "configurations": len(rows),
        "unavailable": sum(r["status"] != "ok" for r in rows),
    }


def _gl_context(opts: ReportOptions):
    """``(ctx, reason)``: one context for every GL method, or why there is none."""
    wanted = any(m.startswith("gl") for m in opts.methods) or (
        bool(opts.baselines) and any(b.startswith("gl") for b in opts.baseline_backends))
    if not opts.gl or not wanted:
        return None, "GL disabled (--no-gl)" if not opts.gl else None
    from rif.gl.context import GLUnavailable, create_context

    try:
        return create_context(), None
    except GLUnavailable as exc:
        return None, f"GL unavailable: {' '.join(str(exc).split())}"


def run_report(opts: ReportOptions, *, timer: Callable, bandwidth: Callable[[], float],
               extreme: bool = True) -> dict:
    """Measure every configuration of every scene; the ``report.json`` figures.

    ``timer(step, frames, warmup) -> ms`` and ``bandwidth() -> bytes/s`` come from the
    benchmark command (``app.commands.bench``). Keys: see ``app.bench.report_files``.
    """
    t0 = time.perf_counter()
    rng = np.random.default_rng(opts.seed)
    load = os.getloadavg()[0]
    bw = float(bandwidth())
    ctx, gl_reason = _gl_context(opts)
    out = {"options": _options_dict(opts), "scenes": {}, "configs": [],
           "histogram_edges": hist_edges().tolist(), "histogram_last_open": True}
    try:
        machine = {"cpus": os.cpu_count(), "bandwidth_gbs": bw / 1e9,
                   "gl_renderer": None if ctx is None else ctx.info["GL_RENDERER"],
                   "gl_version": None if ctx is None else ctx.info["GL_VERSION"],
                   "gl_unavailable": gl_reason}
        for name in opts.scenes:
            work = prepare_scene(name, rng, width=opts.width, tolerance=opts.tolerance,
                                 spacings=opts.spacings, max_axis=opts.max_axis,
                                 frames=opts.frames, kinds=opts.kinds, counts=opts.counts)
            rows = run_scene(work, opts, timer, bw, ctx, gl_reason)
            for r in rows:
                r["pareto"] = False
            summary = scene_summary(work, rows)
            front = set(summary["pareto_time_p99"])
            for r in rows:
                r["pareto"] = r["id"] in front
            out["scenes"][name] = summary
            out["configs"] += rows
        if extreme:
            from app.bench.extreme import run_cases

            out["extreme"] = run_cases(ctx=ctx)
    finally:
        if ctx is not None:
            ctx.release()
    machine["load_average"] = [load, os.getloadavg()[0]]
    out["machine"] = machine
    out["seconds"] = time.perf_counter() - t0
    return out


def _options_dict(opts: ReportOptions) -> dict:
    from dataclasses import asdict

    d = asdict(opts)
    d.pop("progress")
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}
