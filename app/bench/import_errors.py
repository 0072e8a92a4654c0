"""Errors of imported simulated captures against the float64 truth, per capture kind.

``python -m app.bench.import_errors [--scene S] [--resolution WxH]`` photographs the scene
with the simulated camera (16-bit and 8-bit sRGB PNG), imports each capture, relights
novel lights inside the capture's light range and reports the greylevel error (of the
capture's ``I_max``) against the truth (max, p99, mean over unmasked pixels), and the
leave-one-out error the import reports. A directional field is relit by a directional light (pure interpolation at
its ``(u, v)``); a dome captured as directions is relit by the direction with irradiance ``1 / R^2``, as a
tangent-plane grid as the on-plane query of the light moved onto that plane, scaled by
``(R / t)^2``; both are compared with the truth of the real point light on the dome.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from rif.capture.importer import ImportOptions, import_capture
from rif.capture.radiometry import Radiometry, Response
from rif.capture.simulate import CameraModel, object_centre, simulate_capture
from rif.core.lights import DirectionalLight, PointLight
from rif.core.metrics import error_stats, greylevel_error
from rif.core.relight import relight
from rif.scenes.scene import gbuffer, load_scene
from rif.scenes.truth import exposure, surface

DOME_RADIUS = 4.0


def _novel(kind: str, rng, n: int):
    if kind in ("grid", "jittered", "random"):
        return [PointLight((*rng.uniform(-1.6, 1.6, 2), 0.0)) for _ in range(n)]
    cos_t = rng.uniform(np.cos(np.radians(45)), 1, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    s = np.sqrt(1 - cos_t**2)
    return [np.array([s[k] * np.cos(phi[k]), s[k] * np.sin(phi[k]), -cos_t[k]]) for k in range(n)]


def _relit(f, kind: str, w, centre, dome_as: str, radius: float):
    if kind in ("grid", "jittered", "random"):
        return relight(f, [w], dtype=np.float64).image
    if kind == "directions" or dome_as == "directions":  # a directional light on a directional field
        scale = 1.0 if kind == "directions" else 1 / radius**2
        return relight(f, [DirectionalLight(tuple(w), scale)], dtype=np.float64).image
    t = radius / -w[2]
    p = centre + t * w
    return relight(f, [PointLight((p[0], p[1], 0.0), (radius / t) ** 2)], dtype=np.float64).image


def measure(scene, kind: str, bits: int, dome_as: str, rng, radius: float = DOME_RADIUS) -> dict:
    cam = CameraModel(bits=bits, response=Response("srgb"))
    with tempfile.TemporaryDirectory() as tmp:
        desc = simulate_capture(scene, Path(tmp), "dome" if kind == "dome" else kind, "png", cam,
                         np.random.default_rng(int(rng.integers(2**31))), count=120, dome_radius=radius)
        K = scene.camera.K
        centre = object_centre(scene)
        opts = ImportOptions(lights="positions" if kind in ("grid", "jittered", "random") else "directions",
                             radiometry=Radiometry(cam.response), K=(K[0, 0], K[1, 1], K[0, 2], K[1, 2]),
                             camera_centre=tuple(scene.camera.C), i_max=desc["i_max"],
                             centre=tuple(centre) if kind == "dome" else (0.0, 0.0, 0.0),
                             dome_radius=radius if kind == "dome" else None, dome_as=dome_as)
        result = import_capture(tmp, opts)
    f = result.field
    gbuf = gbuffer(scene)
    surf = surface(scene, gbuf)
    worst, p99, mean = [], [], []
    for light in _novel(kind, rng, 6):
        if kind in ("grid", "jittered", "random"):
            truth_light = light
        elif kind == "directions":
            truth_light = DirectionalLight(tuple(light))
        else:
            truth_light = PointLight(tuple(centre + radius * light))
        truth = exposure(scene, gbuf, [truth_light], surf)
        s = error_stats(greylevel_error(_relit(f, kind, light, centre, dome_as, radius), truth, desc["i_max"]), f.mask)
        worst.append(s.max)
        p99.append(s.p99)
        mean.append(s.mean)
    rep = result.report
    return {"kind": kind if kind != "dome" else f"dome-as-{dome_as}", "bits": bits, "images": rep["images"],
            "grid": f"{f.grid.nq}x{f.grid.nr}", "max": max(worst), "p99": float(np.max(p99)),
            "mean": float(np.mean(mean)), "loo_max": rep.get("loo_max"), "loo_rms": rep.get("loo_rms"),
            "saturated_pixels": rep["saturated_pixels"]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", default="lambert-sphere")
    p.add_argument("--resolution", default="64x48")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--dome-radius", type=float, default=DOME_RADIUS)
    p.add_argument("--kinds", default="grid,jittered,random,directions,dome-as-directions,dome-as-tangent",
                   help="comma-separated rows to measure")
    args = p.parse_args(argv)
    w, h = (int(x) for x in args.resolution.split("x"))
    scene = load_scene(args.scene).with_resolution(w, h)
    from rif.core.field import LightGrid

    scene = replace(scene, grid=LightGrid.covering(scene.grid.q_range, scene.grid.r_range, 0.4))
    rng = np.random.default_rng(args.seed)
    rows = []
    for name in args.kinds.split(","):
        kind, _, dome_as = name.partition("-as-")
        for bits in (16, 8):
            rows.append(measure(scene, kind, bits, dome_as or "directions", rng, args.dome_radius))
            print(json.dumps(rows[-1]), file=sys.stderr)
    print(json.dumps({"scene": scene.name, "resolution": args.resolution, "dome_radius": args.dome_radius,
                      "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
