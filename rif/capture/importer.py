"""A capture folder (images + light file) -> a reflected irradiance field.

Pipeline: read the light file, find every image (case-insensitive, beside the light
file), place the lights (:mod:`rif.capture.placement`), read the exposure figures,
then stream the images one at a time through the radiometry
(:mod:`rif.capture.radiometry`) into the field:

- lights on a full regular lattice (a planar grid, or a regular grid of directions)
  go straight into their grid slot: the field holds exactly the decoded samples;
- scattered lights are resampled onto a regular grid (:mod:`rif.capture.resample`),
  and the leave-one-out error is reported.

Pixels saturated in any image are left out of the field's mask (they are not truth),
counted in the report. Images are never held twice: the direct path holds only the
field; the scattered path holds the captured stack and writes grid samples into the
field one at a time.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rif.capture.camera import capture_camera
from rif.capture.images import CapturedImage, ImageReadError, read_capture_image, read_exif
from rif.capture.lightfile import LightFile, find_light_file, read_light_file, resolve_images
from rif.capture.placement import Placement, place_lights, regular_lattice
from rif.capture.radiometry import Radiometry, Response, relative_exposures
from rif.capture.resample import (
    choose_interpolator, density_spacing, grid_over, leave_one_out, resample_linear, resample_rbf,
)
from rif.core.field import Field, LightGrid
from rif.errors import InputError

MAX_GRID_LIGHTS = 40000  # a resampled grid larger than this is refused (memory, time)


class CaptureImportError(InputError):
    """A capture that cannot be imported."""


@dataclass(frozen=True)
class ImportOptions:
    """Everything ``rif import`` can be told; see the command's help for each option."""

    lights: str = "auto"  # positions | directions | auto (.lp: directions, CSV/JSON: positions)
    centre: tuple = (0.0, 0.0, 0.0)
    light_plane: float | None = None
    dome_radius: float | None = None
    dome_as: str = "directions"
    radiometry: Radiometry = field(default_factory=lambda: Radiometry(Response("srgb")))
    exposure: str = "auto"
    i_max: float = 1.0  # exposure the top code at the first image's exposure stands for
    K: tuple | None = None
    fov_deg: float | None = None
    sensor_width_mm: float | None = None
    camera_centre: tuple = (0.0, 0.0, 0.0)
    spacing: float | None = None  # None: the bound (with ``bound``) or the capture density
    bound: tuple | None = None  # (BRDF spec, z_min, tolerance in greylevels) for the spacing
    interpolator: str = "auto"
    resample: str = "auto"  # auto | always (never keep a lattice as is)
    progress: bool = False


@dataclass(frozen=True, eq=False)
class ImportResult:
    """The field, the report (JSON-ready), and the per-pixel maps: ``saturated`` uint16
    ``(H, W)`` (images in which each pixel saturated) and ``loo`` (leave-one-out max error
    in greylevels, float64 ``(H, W)``, scattered imports only)."""

    field: Field
    report: dict
    saturated: np.ndarray
    loo: np.ndarray | None = None


def _mode(lights: LightFile, mode: str) -> str:
    if mode != "auto":
        return mode
    return "directions" if lights.path.suffix.lower() == ".lp" else "positions"


def _scales(lights: LightFile, place: Placement, exposures: np.ndarray, i_max: float) -> np.ndarray:
    """Factor per image that makes it a unit-light sample in exposure units."""
    intensity = np.ones(lights.count) if lights.intensity is None else lights.intensity
    return place.gain * i_max / (exposures * intensity)


def _stream(paths: list[Path], radiometry: Radiometry, scales: np.ndarray, first: CapturedImage,
            progress: bool) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """``(n, sample float32 (H, W, C), saturated (H, W))`` per image, in light-file order."""
    bar = None
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(paths), unit="image", desc="importing", leave=False)
    try:
        for n, path in enumerate(paths):
            img = first if n == 0 else read_capture_image(path)
            if img.codes.shape != first.codes.shape:
                raise ImageReadError(f"{path}: image is {img.size[0]}x{img.size[1]} with {img.codes.shape[-1]} "
                                     f"channels, the first ({paths[0].name}) is {first.size[0]}x{first.size[1]} "
                                     f"with {first.codes.shape[-1]}; all images must match")
            linear, saturated = radiometry.linearise(img)
            if scales[n] != 1.0:
                linear = linear * np.float32(scales[n])
            yield n, linear, saturated
            if bar is not None:
                bar.update()
    finally:
        if bar is not None:
            bar.close()


def import_capture(capture: str | Path, opts: ImportOptions) -> ImportResult:
    """Import a capture folder or light file (see the module doc)."""
    lights = read_light_file(find_light_file(capture))
    paths, unused = resolve_images(lights)
    place = place_lights(lights.vectors, _mode(lights, opts.lights), opts.centre, opts.light_plane,
                         opts.dome_radius, opts.dome_as)
    exifs = [read_exif(p) for p in paths]
    exposures, exposure_source = relative_exposures(opts.exposure, exifs, lights.exposure)
    if not (math.isfinite(opts.i_max) and opts.i_max > 0):
        raise CaptureImportError(f"--i-max must be > 0, not {opts.i_max}")
    first = read_capture_image(paths[0])
    w, h = first.size
    camera, camera_source = capture_camera(
        w, h, K=opts.K, fov_deg=opts.fov_deg, focal_mm=exifs[0].get("focal_length_mm"),
        sensor_width_mm=opts.sensor_width_mm,
        centre=np.asarray(opts.camera_centre, float) - [0.0, 0.0, place.plane_z])
    i_max = opts.i_max * place.i_max_scale
    scales = _scales(lights, place, exposures, opts.i_max)
    stream = _stream(paths, opts.radiometry, scales, first, opts.progress)
    lattice = regular_lattice(place.coords) if opts.resample == "auto" else None
    if lattice is not None:
        samples, saturated, grid_info = _direct(stream, lattice, (h, w, first.codes.shape[-1]))
        loo = None
    else:
        samples, saturated, grid_info, loo = _scattered(stream, place, opts, i_max, (h, w, first.codes.shape[-1]))
    mask, sat_report = _saturation_mask(saturated)
    grid = grid_info.pop("grid")
    meta = {"generator": "rif.capture.importer", "capture": str(lights.path), "lights_placed": place.how,
            "response": opts.radiometry.response.spec(), "exposure_source": exposure_source}
    fld = Field(samples, grid, camera, i_max, mask=mask, meta=meta, light_kind=place.kind)
    report = {"capture": str(lights.path), "images": len(paths), "unused_images": unused,
              "width": w, "height": h, "channels": int(first.codes.shape[-1]),
              "light_kind": place.kind, "lights_placed": place.how, "plane_z": place.plane_z,
              "camera": camera_source, "K": camera.K.tolist(), "camera_centre": camera.C.tolist(),
              "response": opts.radiometry.response.spec(), "black": opts.radiometry.black,
              "top_code": first.top, "exposure_source": exposure_source,
              "exposure_range": [float(exposures.min()), float(exposures.max())],
              "i_max": i_max, **sat_report, **grid_info,
              "grid": {"q0": grid.q0, "dq": grid.dq, "nq": grid.nq, "r0": grid.r0, "dr": grid.dr, "nr": grid.nr},
              "field_bytes": fld.nbytes}
    return ImportResult(fld, report, saturated, loo)


def planar_samples(nr: int, nq: int, shape: tuple) -> np.ndarray:
    """An empty float32 field array ``(nr, nq, H, W, C)`` stored channel-planar (a transposed
    view of ``(nr, nq, C, H, W)``), so every sample channel is one contiguous plane: the
    field file is written from it without a copy."""
    h, w, c = shape
    return np.empty((nr, nq, c, h, w), np.float32).transpose(0, 1, 3, 4, 2)


def _direct(stream, lattice: tuple[LightGrid, np.ndarray], shape: tuple) -> tuple:
    grid, flat = lattice
    samples = planar_samples(grid.nr, grid.nq, shape)
    saturated = np.zeros(shape[:2], np.uint16)
    for n, sample, sat in stream:
        j, i = divmod(int(flat[n]), grid.nq)
        samples[j, i] = sample
        saturated += sat
    return samples, saturated, {"grid": grid, "method": "regular lattice (samples as decoded)"}


def _scattered(stream, place: Placement, opts: ImportOptions, i_max: float, shape: tuple) -> tuple:
    n_lights = len(place.coords)
    density = density_spacing(place.coords)
    spacing, rule = (float(opts.spacing), "given") if opts.spacing is not None else (density, "capture density")
    if opts.spacing is None and opts.bound is not None:
        spacing, rule = bound_spacing(opts.bound, i_max, place.kind), "2D-safe bound of --brdf at --zmin"
    if not spacing > 0:
        raise CaptureImportError(f"--spacing must be > 0, not {spacing}")
    grid = grid_over(place.coords, spacing)
    if grid.count > MAX_GRID_LIGHTS:
        raise CaptureImportError(f"a spacing of {spacing:.4g} gives {grid.count} grid lights ({grid.nq}x{grid.nr}); "
                           "give a larger --spacing")
    stack = np.empty((n_lights, *shape), np.float32)
    saturated = np.zeros(shape[:2], np.uint16)
    for n, sample, sat in stream:
        stack[n] = sample
        saturated += sat
    samples = planar_samples(grid.nr, grid.nq, shape)
    method = choose_interpolator(opts.interpolator, stack)
    resample = resample_linear if method == "linear" else resample_rbf
    for g, out in resample(place.coords, stack, grid):
        samples[divmod(g, grid.nq)] = out
    loo = leave_one_out(place.coords, stack, i_max, method, usable=saturated == 0, progress=opts.progress)
    good = saturated == 0
    info = {"grid": grid, "method": f"scattered, resampled ({method})", "interpolator": method,
            "density_spacing": density, "spacing": spacing, "spacing_rule": rule,
            "loo_lights": loo["lights"], "loo_skipped_hull": loo["skipped_hull"],
            "loo_max": float(loo["max_map"][good].max()) if good.any() else None,
            "loo_p99": float(np.percentile(loo["max_map"][good], 99)) if good.any() else None,
            "loo_rms": float(np.sqrt(np.mean(loo["rms_map"][good] ** 2))) if good.any() else None}
    return samples, saturated, info, loo["max_map"]


def bound_spacing(bound: tuple, i_max: float, kind: str) -> float:
    """The grid spacing the 2D-safe bound asks for: ``(brdf spec, z_min, tolerance)`` at the
    field's ``I_max``; for a directional field, in ``(u, v)``: the spacing over ``z_min``
    (near the axis ``du = dtheta``, rif.theory.sampling.dtheta)."""
    from rif.theory.brdf import parse_brdf
    from rif.theory.sampling import ViewCone, spacing_for

    spec, z_min, tolerance = bound
    step = spacing_for([parse_brdf(spec)], z_min, tolerance, i_max, ViewCone((0.0, 0.0, -1.0), math.radians(25.0)))
    return step / z_min if kind == "directional" else step


def _saturation_mask(saturated: np.ndarray) -> tuple[np.ndarray | None, dict]:
    pixels = int(np.count_nonzero(saturated))
    report = {"saturated_samples": int(saturated.sum(dtype=np.int64)), "saturated_pixels": pixels,
              "saturation_policy": "pixels saturated in any image are left out of the field's mask"}
    if pixels == saturated.size:
        raise CaptureImportError(f"every pixel is saturated in at least one image ({pixels} pixels): lower the "
                           "exposure, or raise --saturation / check --black")
    return (saturated == 0) if pixels else None, report

