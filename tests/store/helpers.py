"""A small smooth field with background rows, like a real one, for the codec tests."""

from __future__ import annotations

import numpy as np

import rif


def smooth_field(rng: np.random.Generator, nq=9, nr=7, w=5, h=6, c=3, depth=False) -> rif.Field:
    """Per pixel channel a broad lobe plus a narrow one over the light grid, times a
    random gain; about a third of the pixels are background (all samples exactly 0)."""
    cam = rif.Camera.looking_down_z(w, h, 50.0, -0.5)
    grid = rif.LightGrid(-1.0, 2.0 / (nq - 1), nq, -1.0, 2.0 / (nr - 1), nr)
    qq, rr = np.meshgrid(grid.q, grid.r)  # (nr, nq)
    samples = np.zeros((nr, nq, h, w, c), np.float32)
    for y in range(h):
        for x in range(w):
            if rng.random() < 0.35:
                continue
            for k in range(c):
                q0, r0 = rng.uniform(-1, 1, 2)
                broad = np.exp(-((qq - q0) ** 2 + (rr - r0) ** 2) / 1.5)
                narrow = np.exp(-((qq + r0) ** 2 + (rr - q0) ** 2) / rng.uniform(0.05, 0.3))
                samples[:, :, y, x, k] = rng.uniform(0.2, 1.0) * broad + rng.uniform(0, 0.5) * narrow
    d = (rng.random((h, w)) + 1.5).astype(np.float32) if depth else None
    return rif.Field(samples, grid, cam, i_max=1.0, depth=d, meta={"test": "smooth"})
