"""Small shared test helpers: seeded random inputs and random fields."""

from __future__ import annotations

import os

import numpy as np

import rif


def fresh_rng(label: str) -> np.random.Generator:
    """A generator with a fresh seed per run; the seed is printed so a failure can be replayed."""
    seed = int(os.environ.get("RIF_TEST_SEED") or np.random.SeedSequence().entropy % 2**32)
    print(f"[{label}] seed = {seed} (replay with RIF_TEST_SEED={seed})")
    return np.random.default_rng(seed)


def random_field(rng: np.random.Generator, nq=5, nr=4, w=12, h=9, c=3, depth=False, mask=False,
                 scale=1.0) -> rif.Field:
    cam = rif.Camera.looking_down_z(w, h, 50.0, -0.5)
    grid = rif.LightGrid(float(rng.uniform(-1, 0)), float(rng.uniform(0.1, 0.5)), nq,
                         float(rng.uniform(-1, 0)), float(rng.uniform(0.1, 0.5)), nr)
    samples = (rng.random((nr, nq, h, w, c)) * scale).astype(np.float32)
    d = (rng.random((h, w)) + 1).astype(np.float32) if depth else None
    m = rng.random((h, w)) > 0.2 if mask else None
    if d is not None and m is not None:
        d[~m] = np.inf
    return rif.Field(samples, grid, cam, i_max=float(scale), depth=d, mask=m, meta={"test": True})


def rewrite_exr(src, dst, *, header=None, drop=(), channels=None) -> None:
    """Copy the EXR ``src`` to ``dst`` with header entries replaced (``header``) or removed
    (``drop``) and the channel dict passed through ``channels`` (a function)."""
    import OpenEXR

    with OpenEXR.File(str(src), separate_channels=True) as exr:
        h = dict(exr.header())
        ch = {n: c.pixels.copy() for n, c in exr.channels().items()}
    h = {k: v for k, v in h.items() if k not in ("channels", "dataWindow", "displayWindow")}
    for key in drop:
        h.pop(key, None)
    h.update(header or {})
    ch = channels(ch) if channels else ch
    with OpenEXR.File(h, ch) as exr:
        exr.write(str(dst))
