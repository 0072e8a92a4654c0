"""rif: image-based relighting with the reflected irradiance field.

Lin, Wong, Heng, Shum, "Relighting with the Reflected Irradiance Field:
Representation, Sampling and Reconstruction", IJCV 2002. Importing ``rif`` creates
no GL context and imports no GL, window or GUI library.
"""

from importlib import import_module

# Public names and the module each lives in: imported on first use (PEP 562), so that
# ``import rif.errors`` (all ``rif --help`` needs) does not pay for NumPy.
_EXPORTS = {
    "Camera": "rif.core.field", "Field": "rif.core.field", "FieldError": "rif.core.field",
    "LightGrid": "rif.core.field", "DirectionalLight": "rif.core.lights",
    "PointLight": "rif.core.lights", "parse_directional": "rif.core.lights",
    "parse_light": "rif.core.lights", "NumpyRelighter": "rif.core.relight",
    "Relit": "rif.core.relight", "relight": "rif.core.relight",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'rif' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


__version__ = "0.1.0"

__all__ = [
    "Camera",
    "DirectionalLight",
    "Field",
    "FieldError",
    "LightGrid",
    "NumpyRelighter",
    "PointLight",
    "Relit",
    "parse_directional",
    "parse_light",
    "relight",
]
