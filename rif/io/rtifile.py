"""What an RTI file holds once read: a fitted basis, its units and its declared error.

The RTI formats (``.ptm``, ``.rti``, relight folders) store per-pixel coefficients of a
light basis as 8-bit planes in *display units*: evaluated under a unit directional light
they give greylevels 0..255 (``.rti``: 0..1). rif writes them with a ``gain``:
``file value = gain * model``, ``model`` the fit's irradiance-normalised exposure and
``gain = 255 / (I_max * d_ref^2)`` (``d_ref`` the reference light distance, so that a
light at ``d_ref`` shows the field's greylevels). A file that does not record rif's gain
(every ``.ptm`` and ``.rti``, and foreign relight folders) is read with ``I_max = 1`` and
``gain = 255``: greylevel = the file's own display value.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rif.recover.baselines import BaselineFit

# Imported files carry no geometry: point lights cannot be placed, directional ones can.
NO_CENTRE = np.full(3, np.nan)


@dataclass(frozen=True, eq=False)
class FittedFile:
    """A fitted basis read from (or written to) an RTI file.

    Attributes
    ----------
    fit : the basis; ``fit.evaluate(lights)`` is exposure in units where ``i_max`` is
        greylevel 255.
    i_max : exposure of greylevel 255 for ``fit``.
    format : ``"ptm"``, ``"rti"`` or ``"relight"``.
    path : the file or folder.
    details : format facts (colorspace, planes, size; ``units`` ``"rif"`` when the file
        records rif's gain, else ``"display"``).
    """

    fit: BaselineFit
    i_max: float
    format: str
    path: Path
    details: dict = field(default_factory=dict)


def imported_fit(model: str, coefficients: np.ndarray, chroma: np.ndarray | None) -> BaselineFit:
    """A basis with no geometry (directional lights only), float32 coefficients."""
    chroma = None if chroma is None else chroma.astype(np.float32)
    return BaselineFit(model, coefficients.astype(np.float32), chroma, "centre", NO_CENTRE)


def with_coefficients(fit: BaselineFit, coefficients: np.ndarray,
                      chroma: np.ndarray | None) -> BaselineFit:
    """``fit``'s geometry with other coefficients (a file's, read back and rescaled)."""
    return replace(fit, coefficients=coefficients.astype(np.float32),
                   chroma=None if chroma is None else chroma.astype(np.float32))


def flip_rows(a: np.ndarray) -> np.ndarray:
    """Rows bottom-to-top (the PTM file order) <-> top-to-bottom (rif's image order)."""
    return np.ascontiguousarray(a[::-1])


def directional_field(file: FittedFile, grid, fov_deg: float = 40.0):
    """The basis sampled as a directional field: sample ``[j, i]`` is the basis under a
    unit-irradiance directional light towards ``(u, v) = (grid.q[i], grid.r[j])``
    (``w = (u, v, -1) / |(u, v, -1)|``). The file records no camera: a default one
    looking down ``+z`` with ``fov_deg`` of horizontal field of view, and no depth.
    """
    from rif.core.directional import coords_direction
    from rif.core.field import Camera, Field
    from rif.core.lights import DirectionalLight

    h, w, _ = file.fit.shape
    uu, vv = np.meshgrid(grid.q, grid.r)
    dirs = coords_direction(uu, vv)
    samples = np.stack([np.stack([file.fit.evaluate(DirectionalLight(tuple(d))) for d in row])
                        for row in dirs]).astype(np.float32)
    camera = Camera.looking_down_z(w, h, fov_deg, -1.0)
    meta = {"source": str(file.path), "generator": "rif.io.rtifile.directional_field",
            "basis": file.fit.model, "format": file.format}
    return Field(samples, grid, camera, file.i_max, meta=meta, light_kind="directional")
