"""A simulated camera: a scene preset photographed under many lights, as a capture folder.

Each image is the float64 ground truth (:func:`rif.scenes.truth.exposure`) under one
light, through a camera model:

1. exposure: ``x = E * k_n / I_max`` (the scene's ``I_max``, :func:`capture_i_max`,
   reaches the top code at the reference exposure; ``k_n`` the image's relative exposure, recorded as EXIF
   exposure time ``k_n / 60`` s or as the CSV's ``exposure`` column);
2. shot noise: ``Poisson(x * full_well) / full_well``, plus Gaussian read noise of
   ``read_noise`` (fraction of the top code), then clipped to [0, 1] (values above 1
   are the saturated highlights);
3. encoding (sRGB, gamma or linear) and rounding to 8 or 16 bits (float EXR/TIFF keep
   the noisy linear value, unclipped above).

Capture kinds: ``grid`` (the scene's light grid, positions), ``jittered`` (the grid with
each light moved by up to ``jitter`` x the spacing), ``random`` (uniform in the grid's
range), ``directions`` (directional lights on a cap of the hemisphere, the ``.lp``'s
unit directions), ``dome`` (point lights on a sphere of radius ``dome_radius`` about the
object centre, ``.lp`` directions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rif.capture.lightfile import lp_to_world
from rif.capture.placement import uv_of
from rif.capture.radiometry import Response
from rif.core.lights import DirectionalLight, PointLight
from rif.errors import InputError
from rif.io.atomic import atomic_path

KINDS = ("grid", "jittered", "random", "directions", "dome")
FORMATS = {"jpeg": ".jpg", "png": ".png", "tiff": ".tif", "exr": ".exr"}


@dataclass(frozen=True)
class CameraModel:
    """The simulated sensor: ``bits`` 8 or 16 (or 32: float), ``response``, ``full_well``
    electrons at the top code, ``read_noise`` (fraction of the top code), ``jpeg_quality``."""

    bits: int = 16
    response: Response = field(default_factory=lambda: Response("srgb"))
    full_well: float = 20000.0
    read_noise: float = 2e-4
    jpeg_quality: int = 95

    def sigma(self, x: np.ndarray) -> np.ndarray:
        """Noise standard deviation of the linear value ``x`` (fraction of the top code)."""
        return np.sqrt(np.maximum(x, 0) / self.full_well + self.read_noise**2)


def lights_for(kind: str, scene, count: int, rng: np.random.Generator, jitter: float = 0.4,
               cap_deg: float = 60.0, dome_radius: float = 4.0) -> list:
    """The lights of a simulated capture (point or directional, see the module doc)."""
    g = scene.grid
    if kind == "grid":
        return [PointLight(tuple(p)) for p in g.positions().reshape(-1, 3)]
    if kind == "jittered":
        p = g.positions().reshape(-1, 3).copy()
        p[:, 0] += rng.uniform(-jitter, jitter, len(p)) * g.dq
        p[:, 1] += rng.uniform(-jitter, jitter, len(p)) * g.dr
        return [PointLight(tuple(x)) for x in p]
    if kind == "random":
        q = rng.uniform(*g.q_range, count)
        r = rng.uniform(*g.r_range, count)
        return [PointLight((a, b, 0.0)) for a, b in zip(q, r, strict=True)]
    if kind in ("directions", "dome"):
        # uniform on the spherical cap about -z of half-angle cap_deg
        cos_t = rng.uniform(math.cos(math.radians(cap_deg)), 1.0, count)
        phi = rng.uniform(0, 2 * math.pi, count)
        s = np.sqrt(1 - cos_t**2)
        w = np.column_stack([s * np.cos(phi), s * np.sin(phi), -cos_t])
        if kind == "directions":
            return [DirectionalLight(tuple(x)) for x in w]
        c = object_centre(scene)
        return [PointLight(tuple(c + dome_radius * x)) for x in w]
    raise InputError(f"capture kind must be one of {KINDS}, not {kind!r}")


def object_centre(scene) -> np.ndarray:
    """Where the camera's optical axis meets the nearest surface (the dome's centre)."""
    from rif.scenes.scene import cast

    o = np.asarray(scene.camera.C, float)[None]
    d = (scene.camera.R @ np.array([0.0, 0.0, 1.0]))[None]
    t = cast(scene.objects, o, d)[0][0]
    if not math.isfinite(t):
        raise InputError(f"scene {scene.name!r}: the optical axis hits nothing; no object centre")
    return o[0] + t * d[0]


def capture_i_max(scene, lights: list) -> float:
    """The exposure the top code stands for in a simulated capture: the scene's ``I_max``
    for point lights; for directional lights (unit irradiance, another scale) 1.25 x the
    largest exposure of a covered pixel under (up to 16 of) the lights, to 2 significant
    digits (the headroom a photographer leaves; a light field at the saturation level
    ``0.98`` of the top code would otherwise mask every pixel some light faces)."""
    if not any(isinstance(x, DirectionalLight) for x in lights):
        return scene.i_max
    from rif.scenes.scene import gbuffer
    from rif.scenes.truth import exposure, surface

    gbuf = gbuffer(scene)
    surf = surface(scene, gbuf)
    step = max(1, len(lights) // 16)
    values = [exposure(scene, gbuf, [x], surf).max(axis=-1)[gbuf.coverage] for x in lights[::step]]
    return float(f"{1.25 * np.concatenate(values).max():.2g}")


def photograph(e: np.ndarray, exposure: float, i_max: float, cam: CameraModel,
               rng: np.random.Generator) -> np.ndarray:
    """Code values of one photograph of exposure image ``e`` ``(H, W, C)``: uint8/uint16,
    or float32 linear for ``bits = 32``."""
    x = e * (exposure / i_max)
    x = rng.poisson(np.maximum(x, 0) * cam.full_well) / cam.full_well + rng.normal(0, cam.read_noise, x.shape)
    if cam.bits == 32:
        return x.astype(np.float32)
    top = 2**cam.bits - 1
    code = np.rint(cam.response.encode(np.clip(x, 0, 1)) * top)
    return code.astype(np.uint8 if cam.bits == 8 else np.uint16)


def _exif(exposure: float):
    from PIL import Image

    exif = Image.Exif()
    sub = exif.get_ifd(0x8769)
    sub[0x829A] = exposure / 60.0  # ExposureTime
    sub[0x8827] = 100  # ISO
    sub[0x829D] = 4.0  # FNumber
    return exif


def write_photo(path: Path, codes: np.ndarray, fmt: str, exposure: float, quality: int = 95) -> None:
    """Write one photograph atomically with its exposure in EXIF (JPEG, PNG, TIFF)."""
    from PIL import Image

    with atomic_path(path) as tmp:
        if fmt == "exr":
            import OpenEXR

            names = ("Y",) if codes.shape[-1] == 1 else ("R", "G", "B")
            ch = {n: np.ascontiguousarray(codes[..., k], np.float32) for k, n in enumerate(names)}
            with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, ch) as f:
                f.write(str(tmp))
        elif fmt == "tiff":
            import tifffile

            tifffile.imwrite(tmp, codes[..., 0] if codes.shape[-1] == 1 else codes, photometric=None
                             if codes.shape[-1] == 3 else "minisblack",
                             extratags=[(33434, 5, 1, (round(exposure * 1e6), 60 * 10**6), False)])
        elif fmt == "png" and codes.dtype == np.uint16:
            import png

            h, w, c = codes.shape
            with open(tmp, "wb") as f:
                png.Writer(w, h, greyscale=c == 1, bitdepth=16).write(f, codes.reshape(h, w * c))
        else:
            im = Image.fromarray(codes[..., 0] if codes.shape[-1] == 1 else codes)
            extra = {"quality": quality} if fmt == "jpeg" else {}
            im.save(tmp, format="JPEG" if fmt == "jpeg" else "PNG", exif=_exif(exposure).tobytes(), **extra)


def light_vector(light) -> np.ndarray:
    """What a light file records: a point light's world position or a directional light's
    direction (world frame)."""
    return np.asarray(light.position if isinstance(light, PointLight) else light.direction, float)


def write_light_file(path: Path, names: list[str], vectors: np.ndarray, exposures: np.ndarray | None) -> None:
    """``.lp`` (vectors in the ``.lp`` frame, no exposure) or ``.csv`` (world frame, with an
    ``exposure`` column), atomically."""
    with atomic_path(path) as tmp:
        if path.suffix == ".lp":
            lp = lp_to_world(vectors)
            lines = [str(len(names))] + [f"{n} {a:.9g} {b:.9g} {c:.9g}" for n, (a, b, c) in zip(names, lp, strict=True)]
        else:
            lines = ["name,x,y,z" + (",exposure" if exposures is not None else "")]
            for k, (n, v) in enumerate(zip(names, vectors, strict=True)):
                tail = f",{exposures[k]:.9g}" if exposures is not None else ""
                lines.append(f"{n},{v[0]:.9g},{v[1]:.9g},{v[2]:.9g}{tail}")
        tmp.write_text("\n".join(lines) + "\n")


def simulate_capture(scene, out: Path, kind: str, fmt: str, cam: CameraModel, rng: np.random.Generator,
                     count: int = 100, brackets: tuple[float, ...] = (1.0,), light_file: str = "lp",
                     dome_radius: float = 4.0, progress: bool = False) -> dict:
    """Photograph ``scene`` under the lights of ``kind`` into folder ``out``; returns a
    description (lights, the ``rif import`` options that read it back)."""
    from rif.scenes.scene import gbuffer
    from rif.scenes.truth import exposure, surface

    if fmt not in FORMATS:
        raise InputError(f"format must be one of {tuple(FORMATS)}, not {fmt!r}")
    if (fmt == "exr") != (cam.bits == 32):
        raise InputError("EXR images are float (bits 32); JPEG, PNG and TIFF are 8 or 16 bit")
    if fmt == "jpeg" and cam.bits != 8:
        raise InputError("JPEG images are 8 bit")
    if light_file not in ("lp", "csv"):
        raise InputError(f"light file must be 'lp' or 'csv', not {light_file!r}")
    if len(set(brackets)) > 1 and light_file == "lp" and (fmt == "exr" or (fmt == "png" and cam.bits == 16)):
        raise InputError("exposure brackets: EXR and 16-bit PNG images carry no EXIF here; "
                         "record the exposures with --light-file csv")
    out.mkdir(parents=True, exist_ok=True)
    lights = lights_for(kind, scene, count, rng, dome_radius=dome_radius)
    gbuf = gbuffer(scene)
    surf = surface(scene, gbuf)
    k = rng.choice(np.asarray(brackets, float), len(lights))
    names = [f"img_{n:04d}{FORMATS[fmt]}" for n in range(len(lights))]
    i_ref = capture_i_max(scene, lights)
    bar = _bar(len(lights), progress)
    for n, light in enumerate(lights):
        e = exposure(scene, gbuf, [light], surf)
        write_photo(out / names[n], photograph(e, float(k[n]), i_ref, cam, rng), fmt, float(k[n]),
                    cam.jpeg_quality)
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    vectors = np.array([light_vector(x) for x in lights])
    centre = object_centre(scene) if kind == "dome" else np.zeros(3)
    if kind == "dome":
        vectors = (vectors - centre) / dome_radius
    lf = out / f"lights.{light_file}"
    write_light_file(lf, names, vectors, k if light_file == "csv" else None)
    return _description(scene, kind, fmt, cam, lf, lights, centre, dome_radius, k, i_ref)


def _description(scene, kind, fmt, cam, lf, lights, centre, dome_radius, k, i_ref) -> dict:
    c = scene.camera
    K = c.K
    args = ["--lights", "directions" if kind in ("directions", "dome") else "positions",
            "--K", f"{K[0, 0]:.9g},{K[1, 1]:.9g},{K[0, 2]:.9g},{K[1, 2]:.9g}",
            "--camera-centre", ",".join(f"{x:.9g}" for x in c.C),
            "--response", "linear" if cam.bits == 32 else cam.response.spec(), "--i-max", f"{i_ref:.9g}"]
    if kind == "dome":
        args += ["--centre", ",".join(f"{x:.9g}" for x in centre), "--dome-radius", f"{dome_radius:g}"]
    desc = {"scene": scene.name, "i_max": i_ref, "kind": kind, "format": fmt, "bits": cam.bits,
            "response": cam.response.spec(),
            "full_well": cam.full_well, "read_noise": cam.read_noise, "images": len(lights),
            "light_file": str(lf), "exposures": sorted({float(x) for x in k}),
            "reference_exposure": float(k[0]), "import_args": args}
    if kind == "directions":
        uv = uv_of(np.array([x.direction for x in lights]))
        desc["uv_range"] = [uv.min(axis=0).tolist(), uv.max(axis=0).tolist()]
    return desc


def _bar(total: int, enabled: bool):
    import sys

    if not (enabled and sys.stderr.isatty()):
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="image", desc="photographing", leave=False)
