"""Size limits: refuse work that cannot fit in memory before allocating any of it.

Every size a user or a file declares (an image resolution, a light grid, a layer
count, a search subdivision) is turned into the bytes the work would hold at once
and checked here against a budget: half the memory the system has available now
(``MemAvailable`` of ``/proc/meminfo``), or ``RIF_MEMORY_LIMIT`` bytes if that is set.
The error says how much the request would need and how much may be used.
"""

from __future__ import annotations

import os

from rif.errors import InputError

BUDGET_FRACTION = 0.5  # leave the other half to the system and to what the command keeps
FALLBACK_BYTES = 2 * 2**30  # when available memory cannot be read
ENV_LIMIT = "RIF_MEMORY_LIMIT"


class SizeLimitError(InputError):
    """A size whose work would need more memory than the budget allows."""


def available_bytes() -> int:
    """Memory the system can give now, in bytes (``MemAvailable``), or a fallback."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return FALLBACK_BYTES


def budget_bytes() -> int:
    """The most bytes one request may need: ``RIF_MEMORY_LIMIT`` or half of available memory."""
    env = os.environ.get(ENV_LIMIT)
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            raise SizeLimitError(f"{ENV_LIMIT} must be a byte count, not {env!r}") from None
    return int(available_bytes() * BUDGET_FRACTION)


def format_bytes(n: float) -> str:
    """``n`` bytes as a short human figure (``"3.5 GiB"``)."""
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} bytes"


def check_bytes(nbytes: float, what: str) -> None:
    """Refuse ``what`` if it would need more than :func:`budget_bytes`.

    Parameters
    ----------
    nbytes : the bytes the work would hold at once (a float: products of declared sizes
        may exceed any integer type's range).
    what : the request in the user's words, e.g. ``"--resolution 100000x100000"``.

    Raises
    ------
    SizeLimitError
        ``"{what} would need 75 GiB of memory; at most 11 GiB may be used here ..."``.
    """
    budget = budget_bytes()
    if not nbytes <= budget:
        raise SizeLimitError(
            f"{what} would need {format_bytes(nbytes)} of memory; at most {format_bytes(budget)} "
            f"may be used here (half the available memory, or {ENV_LIMIT})")


def check_count(count: float, per_item_bytes: float, what: str) -> None:
    """Refuse ``count`` items of ``per_item_bytes`` each beyond the budget."""
    check_bytes(float(count) * float(per_item_bytes), what)


__all__ = ["SizeLimitError", "available_bytes", "budget_bytes", "check_bytes", "check_count",
           "format_bytes"]
