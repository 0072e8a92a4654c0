"""Where the shipped shaders and assets are: inside an installed wheel they are the
packages ``rif.shaders`` / ``rif.assets``; in a source checkout (or an editable
install) they are the top-level ``shaders/`` and ``assets/`` folders."""

from __future__ import annotations

import importlib.util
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
    # rif.shaders / rif.assets are namespace packages (no __init__.py): their spec's
    # search locations are real folders, where importlib.resources.files() would give
    # a MultiplexedPath whose str() is not a path.
    try:
        spec = importlib.util.find_spec(f"rif.{name}")
    except ModuleNotFoundError:
        spec = None
    for location in (spec.submodule_search_locations or []) if spec else []:
        if Path(location).is_dir():
            return Path(location)
    raise RuntimeError(f"rif's {name}/ folder is missing from this installation")
