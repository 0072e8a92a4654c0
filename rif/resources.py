"""Where the shipped shaders and assets are: inside an installed wheel they are the
packages ``rif.shaders`` / ``rif.assets``; in a source checkout (or an editable
install) they are the top-level ``shaders/`` and ``assets/`` folders."""

from __future__ import annotations

import importlib.resources
from functools import cache
from pathlib import Path


@cache
def resource_dir(name: str) -> Path:
    """The folder of the ``shaders`` or ``assets`` resources."""
    if name not in ("shaders", "assets"):
        raise ValueError(f"unknown resource folder {name!r}")
    checkout = Path(__file__).resolve().parent.parent / name
    if checkout.is_dir():
        return checkout
    try:
        return Path(str(importlib.resources.files(f"rif.{name}")))
    except ModuleNotFoundError:
        raise RuntimeError(f"rif's {name}/ folder is missing from this installation") from None
