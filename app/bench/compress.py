"""The compression benchmark: per preset and codec, storage against raw half samples,
the certified added error, and relight ms per frame from the coded form beside the
uncompressed field in the same run.

Each preset is synthesised at its 2D-safe spacing (``rif synth --spacing auto``) unless
that grid would exceed ``MAX_LIGHTS`` (``stiff``), where the scene's own grid is used.
"""

from __future__ import annotations

import time

import numpy as np

from app.bench.timing import median_ms
from app.bench.workload import bench_lights

MAX_LIGHTS = 40000  # rif synth's own limit
ZSTD_BASELINE_LEVEL = 19  # plain zstd of the raw half samples, for scale


def preset_field(name: str, resolution: tuple[int, int], progress: bool):
    """The preset's field at ``resolution`` and its spacing rule."""
    from rif.core.field import LightGrid
    from rif.scenes.scene import gbuffer, load_scene
    from rif.scenes.truth import synthesize
    from rif.theory.sampling import scene_spacing

    scene = load_scene(name).with_resolution(*resolution)
    gbuf = gbuffer(scene)
    step, _ = scene_spacing(scene, gbuf, tolerance=16.0, mode="2d")
    grid, rule = LightGrid.covering(scene.grid.q_range, scene.grid.r_range, step), "auto (2D-safe)"
    if grid.count > MAX_LIGHTS:
        grid, rule = scene.grid, f"scene grid (the 2D-safe grid would hold {grid.count} lights)"
    return synthesize(scene, grid=grid, gbuf=gbuf, progress=progress), rule


def frame_lights(field) -> dict[str, list]:
    """The timed frames: one on-plane light, and one off-plane light where there is depth."""
    from rif.core.lights import PointLight

    lights = {"on_plane": bench_lights(field, 1)}
    if field.depth is not None:
        q, r, _ = lights["on_plane"][0].position
        lights["off_plane"] = [PointLight((q, r, -0.5), 1.0)]
    return lights


def zstd_half_ratio(field) -> float:
    """Raw half samples over their plain zstd size."""
    from rif.store.entropy import compress_bytes

    raw = field.samples.astype(np.float16).tobytes()
    return len(raw) / len(compress_bytes(raw, ZSTD_BASELINE_LEVEL))


def measure_preset(name: str, resolution: tuple[int, int], codecs: list[str], max_added_error: float,
                   frames: int, progress: bool) -> dict:
    """Every figure of one preset (see the module docstring)."""
    from rif.core.relight import NumpyRelighter
    from rif.store.compressed import CompressedField

    field, rule = preset_field(name, resolution, progress)
    lights = frame_lights(field)
    plain = NumpyRelighter(field)
    plain_ms = {kind: median_ms(lambda ls=ls: plain.relight(ls), frames, 2) for kind, ls in lights.items()}
    out = {"preset": name, "resolution": list(resolution), "channels": field.shape[-1],
           "grid": [field.grid.nq, field.grid.nr], "spacing_rule": rule,
           "raw_half_bytes": field.samples.size * 2, "zstd_half_ratio": zstd_half_ratio(field),
           "uncompressed_ms": plain_ms, "codecs": {}}
    for codec in codecs:
        start = time.perf_counter()
        cf = CompressedField.from_field(field, codec, max_added_error, progress=progress)
        seconds = time.perf_counter() - start
        start = time.perf_counter()
        relighter = cf.relighter()
        load_seconds = time.perf_counter() - start
        ms, worst = {}, 0.0
        for kind, ls in lights.items():
            ms[kind] = median_ms(lambda ls=ls, r=relighter: r.relight(ls), frames, 2)
            diff = relighter.relight(ls).image - plain.relight(ls).image
            worst = max(worst, float(np.abs(diff).max()) * 255 / field.i_max)
        out["codecs"][codec] = {
            "params": {k: cf.coded.params[k] for k in ("block", "tile") if k in cf.coded.params},
            "payload_bytes": cf.coded.nbytes, "ratio_to_half": cf.ratio_to_half,
            "certificate": cf.certificate.as_dict(), "compress_seconds": seconds,
            "reader_bytes": int(cf.reader.nbytes), "reader_build_seconds": load_seconds,
            "relight_ms": ms, "relight_ms_over_uncompressed": {k: ms[k] / plain_ms[k] for k in ms},
            "relit_max_difference_greylevels": worst,
        }
    best = max(out["codecs"], key=lambda c: out["codecs"][c]["ratio_to_half"]) if codecs else None
    out["smallest"] = best
    return out


def table(figures: dict) -> str:
    """The benchmark as a Markdown table."""
    lines = [f"rif bench compress: max added error {figures['max_added_error']:g} greylevels, "
             f"{figures['resolution'][0]}x{figures['resolution'][1]} px, median of {figures['frames']} frames",
             "",
             "| preset | grid | codec | ratio vs half | max / p99 added (grey) | relight ms: coded / "
             "uncompressed (on-plane) | off-plane | coding s |",
             "|---|---|---|---|---|---|---|---|"]
    for p in figures["presets"]:
        for codec, c in p["codecs"].items():
            cert, ms, base = c["certificate"], c["relight_ms"], p["uncompressed_ms"]
            off = (f"{ms['off_plane']:.2f} / {base['off_plane']:.2f}" if "off_plane" in ms else "-")
            lines.append(f"| {p['preset']} | {p['grid'][0]}x{p['grid'][1]} | {codec} | "
                         f"{c['ratio_to_half']:.1f}x | {cert['measured_max']:.3f} / {cert['measured_p99']:.3f} | "
                         f"{ms['on_plane']:.2f} / {base['on_plane']:.2f} | {off} | {c['compress_seconds']:.1f} |")
        lines.append(f"| {p['preset']} | | zstd of half | {p['zstd_half_ratio']:.1f}x | 0 | | | |")
    return "\n".join(lines)
