"""The error a fitted basis (or its 8-bit file) adds, in greylevels.

Three comparisons, each over covered pixels and a set of lights, summarised as
``{"max", "p99", "mean", "lights"}`` greylevels (``g = 255 E / I_max``, the worst
channel per pixel):

- ``sample_error``: the basis against the field on the field's own sample lights (point
  lights at the grid positions, or the capture's directions for a directional field);
- ``pair_error``: two bases under the same lights (a file read back against the basis it
  was written from: the quantisation it added);
- ``image_error``: images against references (the truth of a known scene).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from rif.core.field import Field
from rif.core.lights import DirectionalLight, Light, PointLight
from rif.recover.baselines import BaselineFit, capture_directions

# At most this many sample lights are compared (evenly strided over the grid): the error
# of a 41 x 41 grid is measured on every 9th light, enough for max and p99.
MAX_SAMPLE_LIGHTS = 200


def summarise(errors: Sequence[np.ndarray], mask: np.ndarray | None) -> dict:
    """Statistics of per-light error maps ``(H, W)`` over the covered pixels."""
    e = np.stack(errors)
    values = e[:, mask] if mask is not None else e.reshape(len(e), -1)
    return {"max": float(values.max()), "p99": float(np.percentile(values, 99)),
            "mean": float(values.mean()), "lights": len(errors)}


def _grey(a: np.ndarray, b: np.ndarray, i_max: float) -> np.ndarray:
    return (np.abs(np.asarray(a, np.float64) - b) * (255.0 / i_max)).max(axis=-1)


def sample_lights(field: Field, limit: int = MAX_SAMPLE_LIGHTS) -> tuple[list[Light], np.ndarray]:
    """Up to ``limit`` of the field's own sample lights, and their flat sample indices."""
    count = field.grid.count
    index = np.arange(0, count, max(1, -(-count // limit)))
    if field.light_kind == "directional":
        dirs = capture_directions(field)[index]
        return [DirectionalLight(tuple(d)) for d in dirs], index
    pos = field.grid.positions().reshape(-1, 3)[index]
    return [PointLight(tuple(p)) for p in pos], index


def sample_error(fit: BaselineFit, field: Field, limit: int = MAX_SAMPLE_LIGHTS,
                 progress: Callable | None = None) -> dict:
    """``fit`` against the field's samples at (up to ``limit`` of) its own lights."""
    lights, index = sample_lights(field, limit)
    flat = field.samples.reshape(field.grid.count, *field.shape)
    it = progress(list(zip(lights, index, strict=True))) if progress else zip(lights, index,
                                                                              strict=True)
    errors = [_grey(fit.evaluate(light), flat[i], field.i_max) for light, i in it]
    return summarise(errors, field.mask)


def pair_error(a: BaselineFit, b: BaselineFit, lights: Sequence[Light], i_max: float,
               mask: np.ndarray | None = None) -> dict:
    """Two bases under the same lights, both in units where ``i_max`` is greylevel 255."""
    return summarise([_grey(a.evaluate(x), b.evaluate(x), i_max) for x in lights], mask)


def image_error(images: Sequence[np.ndarray], references: Sequence[np.ndarray], i_max: float,
                mask: np.ndarray | None = None) -> dict:
    """Images (a basis or a relighter under some lights) against reference images."""
    return summarise([_grey(a, b, i_max) for a, b in zip(images, references, strict=True)],
                     mask)


def random_directions(rng: np.random.Generator, count: int, irradiance: float = 1.0,
                      max_angle_deg: float = 60.0) -> list[DirectionalLight]:
    """``count`` directional lights of ``irradiance``, uniform in solid angle within
    ``max_angle_deg`` of the camera axis (towards the camera side, ``z < 0``)."""
    cos_min = np.cos(np.radians(max_angle_deg))
    z = rng.uniform(cos_min, 1.0, count)
    phi = rng.uniform(0, 2 * np.pi, count)
    s = np.sqrt(1 - z * z)
    return [DirectionalLight((float(a), float(b), float(-c)), irradiance)
            for a, b, c in zip(s * np.cos(phi), s * np.sin(phi), z, strict=True)]
