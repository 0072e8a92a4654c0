"""One entry point for the RTI formats: ``.ptm``, ``.rti`` and relight web folders.

``read_fitted(path)`` returns a ``rif.io.rtifile.FittedFile`` whatever the format;
``write_fitted`` writes a fitted basis in the format asked for; ``fitted_format`` says
which format a path is (None for anything else, e.g. a field ``.exr``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from rif.errors import InputError

if TYPE_CHECKING:  # the readers and writers are imported when used (start-up time)
    import numpy as np

    from rif.io.rtifile import FittedFile
    from rif.recover.baselines import BaselineFit

FORMATS = ("ptm", "rti", "relight")
# The bases each format holds (first: the default).
BASES = {"ptm": ("ptm-lrgb", "ptm-rgb"), "rti": ("hsh3", "hsh2"),
         "relight": ("hsh3", "hsh2", "ptm-lrgb", "ptm-rgb", "bilinear")}


def fitted_format(path: str | os.PathLike) -> str | None:
    """``"ptm"``, ``"rti"``, ``"relight"`` (a folder with ``info.json``) or None."""
    path = Path(path)
    if path.suffix.lower() in (".ptm", ".rti"):
        return path.suffix.lower()[1:]
    if (path.is_dir() and (path / "info.json").is_file()) or path.name == "info.json":
        return "relight"
    return None


def read_fitted(path: str | os.PathLike) -> FittedFile:
    """Read any of the formats (a relight folder or its ``info.json``)."""
    path = Path(path)
    fmt = fitted_format(path)
    if fmt is None:
        raise InputError(f"{path}: not a .ptm, .rti or relight folder (with info.json)")
    if not path.exists():
        raise InputError(f"{path}: no such file or folder")
    if fmt == "ptm":
        from rif.io.ptm import read_ptm

        return read_ptm(path)
    if fmt == "rti":
        from rif.io.rti import read_rti

        return read_rti(path)
    from rif.io.relight_web import read_relight

    return read_relight(path.parent if path.name == "info.json" else path)


def write_fitted(path: str | os.PathLike, fmt: str, fit: BaselineFit, gain: float, *,
                 i_max: float, lights: np.ndarray, planes: int | None = None) -> dict:
    """Write ``fit`` as ``fmt``; returns the writer's facts (``declared_error`` included)."""
    if fmt not in FORMATS:
        raise InputError(f"format must be one of {FORMATS}, not {fmt!r}")
    if fit.model not in BASES[fmt]:
        raise InputError(f"--format {fmt} holds the bases {BASES[fmt]}, not {fit.model}")
    if fmt == "ptm":
        from rif.io.ptm import write_ptm

        return write_ptm(path, fit, gain)
    if fmt == "rti":
        from rif.io.rti import write_rti

        return write_rti(path, fit, gain)
    from rif.io.relight_web import DEFAULT_PLANES, write_relight

    return write_relight(path, fit, gain, i_max=i_max, lights=lights,
                         nplanes=planes or DEFAULT_PLANES)


def size_bytes(path: str | os.PathLike) -> int:
    """Bytes on disk of a file, or of every file in a folder."""
    path = Path(path)
    if path.is_dir():
        return sum(p.stat().st_size for p in path.iterdir() if p.is_file())
    return path.stat().st_size
