"""The GPU and viewer benchmarks' workload: a 16x16-light field and fixed lights."""

from __future__ import annotations

import dataclasses

import numpy as np


def bench_field(kind: str, size: int, progress: bool):
    """The benchmark field (``size`` x ``size`` RGB, 16x16 lights) and its name."""
    import rif

    grid = rif.LightGrid(-2.0, 4.0 / 15, 16, -2.0, 4.0 / 15, 16)
    if kind == "glossy-blob":
        try:
            from rif.scenes.scene import load_scene
            from rif.scenes.truth import synthesize
        except ImportError as exc:
            kind = f"synthetic (glossy-blob unavailable: {exc})"
        else:
            scene = dataclasses.replace(load_scene("glossy-blob").with_resolution(size, size),
                                        channels=3)
            return synthesize(scene, grid=grid, progress=progress), "glossy-blob"
    # Smooth synthetic data: a Gaussian highlight that follows the light over a
    # textured base, the shape of a glossy field without any scene code.
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) / size
    base = (0.5 + 0.25 * np.sin(9 * xx)[..., None] * np.cos(7 * yy)[..., None]
            * np.array([1.0, 0.8, 0.6], np.float32))
    samples = np.empty((16, 16, size, size, 3), np.float32)
    for j in range(16):
        for i in range(16):
            spot = np.exp(-((xx - i / 15) ** 2 + (yy - j / 15) ** 2) * 20.0)
            samples[j, i] = base * (0.2 + spot)[..., None]
    camera = rif.Camera.looking_down_z(size, size, 40.0, -1.0)
    name = "synthetic" if kind == "synthetic" else kind
    return rif.Field(samples, grid, camera, i_max=1.0), name


def bench_lights(field, n: int) -> list:
    """``n`` fixed on-plane lights inside the grid, in distinct cells where possible."""
    from rif.core.lights import PointLight

    rng = np.random.default_rng(n)  # the same lights every run
    g = field.grid
    cells = rng.permutation((g.nq - 1) * (g.nr - 1))[:n]
    return [PointLight((g.q0 + (k % (g.nq - 1) + rng.uniform(0.1, 0.9)) * g.dq,
                        g.r0 + (k // (g.nq - 1) + rng.uniform(0.1, 0.9)) * g.dr, 0.0), 1.0 / n)
            for k in cells]
