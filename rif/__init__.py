"""rif: image-based relighting with the reflected irradiance field.

Lin, Wong, Heng, Shum, "Relighting with the Reflected Irradiance Field:
Representation, Sampling and Reconstruction", IJCV 2002. Importing ``rif`` creates
no GL context and imports no GL, window or GUI library.
"""

from rif.core.field import Camera, Field, FieldError, LightGrid
from rif.core.lights import DirectionalLight, PointLight, parse_directional, parse_light
from rif.core.relight import NumpyRelighter, Relit, relight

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
