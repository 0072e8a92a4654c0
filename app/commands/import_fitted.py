"""``rif import FILE.ptm|FILE.rti|FOLDER -o FIELD.exr``: an RTI file as a directional field.

The file's fitted basis (PTM, HSH or relight's bilinear) is sampled on a regular grid
of directions over ``(u, v) = (w_x / -w_z, w_y / -w_z)`` (``--extent E``: ``u, v`` in
``[-E, E]``, default 1, i.e. 45 degrees; ``--spacing`` default 0.1), and written as a
directional field that every rif command takes. The error that sampling adds is
measured: the field, relit (bilinear in ``(u, v)``) at random directions inside the
grid, against the basis itself, in greylevels.
"""

from __future__ import annotations

import math
import time

import numpy as np

from rif.errors import InputError

DEFAULT_SPACING = 0.1
DEFAULT_EXTENT = 1.0
CHECK_LIGHTS = 20  # random directions the sampled field is checked at
SEED = 11


def import_fitted(args) -> int:
    """``rif import`` of a .ptm/.rti/relight folder (called by ``rif import``)."""
    from rif.core.field import LightGrid
    from rif.core.relight import relight
    from rif.io.fieldfile import write_field
    from rif.io.rtifile import directional_field
    from rif.io.rtiformats import read_fitted
    from rif.recover.basis_error import image_error, random_directions

    from ._common import emit

    start = time.perf_counter()
    spacing = DEFAULT_SPACING if args.spacing in (None, "auto") else float(args.spacing)
    extent = DEFAULT_EXTENT
    if not (spacing > 0 and extent > 0):
        raise InputError(f"--spacing and --extent must be > 0, not {spacing}, {extent}")
    file = read_fitted(args.capture)
    grid = LightGrid.covering((-extent, extent), (-extent, extent), spacing)
    field = directional_field(file, grid, args.fov or 40.0)
    write_field(args.out, field)
    lights = random_directions(np.random.default_rng(SEED), CHECK_LIGHTS,
                               max_angle_deg=math.degrees(math.atan(extent)))
    error = image_error([relight(field, [x], dtype=np.float64).image for x in lights],
                        [file.fit.evaluate(x) for x in lights], file.i_max)
    figures = {"out": str(args.out), "source": str(args.capture), "format": file.format,
               "basis": file.fit.model, "light_kind": "directional",
               "grid": {"extent": extent, "spacing": grid.dq, "nq": grid.nq, "nr": grid.nr},
               "i_max": file.i_max, "sampling_error": error,
               "seconds": time.perf_counter() - start}
    emit(args, figures, f"wrote {args.out}: {file.format} {file.fit.model} as a directional "
                        f"field, {grid.nq}x{grid.nr} directions; sampling error max "
                        f"{error['max']:.3g} greylevels at {CHECK_LIGHTS} random lights")
    return 0
