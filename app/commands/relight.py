"""``rif relight FIELD --light Q,R[:I] ... -o OUT``: relight a field under novel lights.

Backends: ``gl`` (3D textures + GLSL, the default when an OpenGL 3.3 context can be
made) or ``numpy`` (the float64/float32 reference). PNG output is linear greylevels
``255 * E / I_max`` unless ``--display srgb``.
"""

from __future__ import annotations

import sys

import numpy as np

from rif.io.fieldfile import read_field
from rif.io.images import DISPLAYS, write_image
from rif.relight import POLICIES, NumpyRelighter

from ._common import add_json, add_lights, emit, lights_from


def register(subparsers) -> None:
    p = subparsers.add_parser("relight", help="relight a field under novel lights",
                              description=__doc__)
    p.add_argument("field", help="field file (.exr)")
    add_lights(p)
    p.add_argument("-o", "--out", required=True, help="output image (.exr linear float32 or .png)")
    p.add_argument("--backend", choices=("gl", "numpy"), default=None,
                   help="gl (default when OpenGL 3.3 is available) or numpy")
    p.add_argument("--variant", choices=("hardware", "exact"), default="hardware",
                   help="gl: hardware-filtered q interpolation or exact texelFetch+mix")
    p.add_argument("--precision", choices=("half", "float"), default="float",
                   help="gl: texture storage precision")
    p.add_argument("--dtype", choices=("float32", "float64"), default="float32",
                   help="numpy: arithmetic precision")
    p.add_argument("--policy", choices=POLICIES, default="clamp",
                   help="lights outside the grid: clamp to the edge sample, or zero (+ coverage)")
    p.add_argument("--display", choices=DISPLAYS, default="linear", help="PNG encoding")
    add_json(p)
    p.set_defaults(func=run)


def make_relighter(field, backend: str | None, variant: str, precision: str, dtype: str):
    """The relighter the options ask for, and the backend actually used.

    With no explicit backend, GL is tried and NumPy used (with a note) if no context
    can be made; an explicit ``--backend gl`` that cannot run is an error.
    """
    if backend in (None, "gl"):
        try:
            from rif.gl.context import GLUnavailable
            from rif.gl.relighter import GLRelighter
        except ImportError as exc:
            if backend == "gl":
                raise RuntimeError(f"the GL backend is not available: {exc}") from None
        else:
            try:
                return GLRelighter(field, precision=precision, variant=variant), "gl"
            except GLUnavailable as exc:
                if backend == "gl":
                    raise
                print(f"rif relight: note: {exc}; using --backend numpy", file=sys.stderr)
    return NumpyRelighter(field, dtype=np.dtype(dtype)), "numpy"


def run(args) -> int:
    lights = lights_from(args)
    field = read_field(args.field)
    relighter, backend = make_relighter(field, args.backend, args.variant, args.precision, args.dtype)
    relit = relighter.relight(lights, policy=args.policy)
    write_image(args.out, relit.image, field.i_max, display=args.display)
    covered = float(np.mean(relit.coverage))
    figures = {"out": str(args.out), "backend": backend, "lights": len(lights),
               "coverage": covered, "max_exposure": float(relit.image.max()), "i_max": field.i_max}
    emit(args, figures, f"wrote {args.out} ({backend}, {len(lights)} light(s), "
                        f"{100 * covered:.1f}% of pixels covered)")
    return 0
