"""Novel lights: point lights (on or off the qr plane) and directional lights.

A light's ``intensity`` is a scalar or an RGB triple (radiant intensity in W/sr for
point lights, the irradiance scale ``E_dir`` for directional ones, docs/design.md §3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rif.errors import InputError
from rif.numbers import NumberError, parse_numbers


class LightError(InputError):
    """A light specification that cannot be used; the message says why."""


def _intensity(value) -> np.ndarray:
    a = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if a.shape not in ((1,), (3,)) or not np.all(np.isfinite(a)) or np.any(a < 0) or np.any(a > MAX_INTENSITY):
        raise LightError(f"light intensity must be 1 or 3 values in [0, {MAX_INTENSITY:g}], not {value!r}")
    return a


@dataclass(frozen=True, eq=False)
class PointLight:
    """A point light at ``position = (q, r, z)``; ``z = 0`` is on the qr plane."""

    position: tuple[float, float, float]
    intensity: np.ndarray | float = 1.0

    def __post_init__(self) -> None:
        p = tuple(float(x) for x in self.position)
        if len(p) != 3 or not all(math.isfinite(x) and abs(x) <= MAX_COORDINATE for x in p):
            raise LightError(f"point light position must be 3 numbers in [-{MAX_COORDINATE:g}, "
                             f"{MAX_COORDINATE:g}], not {self.position}")
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "intensity", _intensity(self.intensity))

    @property
    def on_plane(self) -> bool:
        return self.position[2] == 0.0

    @property
    def needs_depth(self) -> bool:
        """Off the qr plane: relit from per-pixel depth (paper Sec. 5)."""
        return not self.on_plane

    def __repr__(self) -> str:
        return f"PointLight({self.position}, {self.intensity.tolist()})"


@dataclass(frozen=True, eq=False)
class DirectionalLight:
    """A directional light; ``direction`` points from the surface towards the light.

    The light must come from the camera's side of the qr plane: ``direction_z < 0``.
    """

    direction: tuple[float, float, float]
    intensity: np.ndarray | float = 1.0

    def __post_init__(self) -> None:
        w = np.asarray(self.direction, dtype=np.float64)
        if w.shape != (3,) or not np.all(np.abs(w) <= MAX_COORDINATE):  # also refuses NaN
            raise LightError(f"directional light needs 3 numbers in [-{MAX_COORDINATE:g}, "
                             f"{MAX_COORDINATE:g}], not {self.direction}")
        n = float(np.linalg.norm(w))
        if not (math.isfinite(n) and n > 0):
            raise LightError(f"directional light needs a finite non-zero 3-vector, not {self.direction}")
        w = w / n
        if not w[2] < 0:
            raise LightError(
                f"directional light direction must point towards the qr plane side (z < 0), "
                f"not {tuple(w.round(6))}"
            )
        object.__setattr__(self, "direction", tuple(float(x) for x in w))
        object.__setattr__(self, "intensity", _intensity(self.intensity))

    @property
    def needs_depth(self) -> bool:
        """Always: a directional light is relit from per-pixel depth (paper Sec. 7)."""
        return True

    def __repr__(self) -> str:
        return f"DirectionalLight({self.direction}, {self.intensity.tolist()})"


Light = PointLight | DirectionalLight

# The one message for a light set that needs depth where there is none.
NEEDS_DEPTH = ("lights not on the qr plane (off-plane and directional lights) need depth: the "
               "field has no Z channel and no depth was given; give a depth map (--depth) or "
               "recover one with `rif depth`")
NEEDS_DEPTH_DIRECTIONAL = ("point lights on a directional field need depth: the field has no Z "
                           "channel and no depth was given; give a depth map (--depth) or use "
                           "directional lights")


def light_needs_depth(light: Light, light_kind: str = "point") -> bool:
    """Whether ``light`` is relit from per-pixel depth on a field of ``light_kind``.

    On a point field: a light off the qr plane (``Light.needs_depth``). On a directional
    field: a point light (a directional light is read at its ``(u, v)``, paper Sec. 7).
    """
    if light_kind == "directional":
        return isinstance(light, PointLight)
    return light.needs_depth


def needs_depth(lights, light_kind: str = "point") -> bool:
    """Whether any of ``lights`` is relit from depth on a field of ``light_kind``."""
    return any(light_needs_depth(light, light_kind) for light in lights)


def needs_depth_message(light_kind: str = "point") -> str:
    """The one-line error for lights that need depth on a field of ``light_kind`` without any."""
    return NEEDS_DEPTH_DIRECTIONAL if light_kind == "directional" else NEEDS_DEPTH


# Ranges every light spec is checked against before any arithmetic: beyond them the
# float32 images overflow (intensity) or squared distances do (coordinates).
MAX_COORDINATE = 1e12  # scene units: squared distances stay far inside float32
# W/sr (sample lights are 1): a far light may carry I ~ d^2; relit images are checked
# for overflow after their float32 cast.
MAX_INTENSITY = 1e30


def _split_spec(spec: str, what: str) -> tuple[list[float], np.ndarray]:
    """``(coordinates, intensity)`` of ``"a,b[,c][:I or R,G,B]"`` in the plain decimal grammar."""
    if not isinstance(spec, str):
        raise LightError(f"{what} must be text like {_EXAMPLES[what]}, not {spec!r}")
    where, colon, power = spec.partition(":")
    if colon and not power:
        raise LightError(f"{what} {spec!r} ends in ':': give an intensity after it or leave the ':' out")
    try:
        coords = parse_numbers(where, what, (2, 3), -MAX_COORDINATE, MAX_COORDINATE)
        intensity = (parse_numbers(power, f"{what} intensity", (1, 3), 0.0, MAX_INTENSITY)
                     if power else 1.0)
    except NumberError as exc:
        raise LightError(f"{exc}; write it like {_EXAMPLES[what]}") from None
    return coords, _intensity(intensity)


_EXAMPLES = {"light": "'0.1,-0.2' or '0.1,-0.2,-0.5:2' or '0,0:1,0.5,0.5'", "directional": "'0,0.3,-1:0.8'"}


def parse_light(spec: str) -> PointLight:
    """Parse ``q,r[,z][:I]`` where ``I`` is a scalar or ``R,G,B``."""
    coords, intensity = _split_spec(spec, "light")
    if len(coords) not in (2, 3):
        raise LightError(f"light {spec!r} needs 2 or 3 coordinates (q,r[,z]), not {len(coords)}")
    q, r, *z = coords
    return PointLight((q, r, z[0] if z else 0.0), intensity)


def parse_directional(spec: str) -> DirectionalLight:
    """Parse ``x,y,z[:E]`` (direction towards the light, ``z < 0``)."""
    coords, intensity = _split_spec(spec, "directional")
    if len(coords) != 3:
        raise LightError(f"directional light {spec!r} needs 3 coordinates x,y,z, not {len(coords)}")
    return DirectionalLight(tuple(coords), intensity)


def intensity_for_channels(light: Light, channels: int) -> np.ndarray:
    """The light's intensity as a float64 vector of ``channels`` values.

    A scalar applies to every channel; an RGB intensity on a one-channel field is
    refused rather than guessed.
    """
    a = light.intensity
    if a.shape == (1,):
        return np.repeat(a, channels)
    if channels == 3:
        return a
    raise LightError(f"{light!r} has an RGB intensity but the field has one channel (Y)")
