"""The one number grammar of the command line: plain ASCII decimals.

Every number a user types (a light, a resolution, a spacing, a tolerance, a BRDF
parameter) goes through :func:`parse_number`. Python's ``float()`` also takes Unicode
digits (``'٣'``), underscores (``'1_0'``), ``'infinity'`` and surrounding whitespace;
this grammar takes only ``[+-]digits[.digits][e[+-]digits]`` (and ``inf`` / ``nan``
where a caller allows non-finite values), so what is read is what was meant.
"""

from __future__ import annotations

import math
import re

from rif.errors import InputError

_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_INTEGER = re.compile(r"[+-]?[0-9]+", re.ASCII)
_NON_FINITE = re.compile(r"[+-]?(?:inf|nan)", re.ASCII | re.IGNORECASE)


class NumberError(InputError):
    """A number that does not follow the grammar or lies outside its range."""


def _range_text(lo: float | None, hi: float | None, lo_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    return f"<= {hi:g}"


def check_range(value: float, what: str, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, text: str | None = None) -> float:
    """``value`` if it is finite and within ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``).

    Raises
    ------
    NumberError
        ``"{what} must be in [lo, hi], not {text}"``.
    """
    shown = text if text is not None else repr(value)
    bad = not math.isfinite(value)
    bad |= lo is not None and (value <= lo if lo_open else value < lo)
    bad |= hi is not None and value > hi
    if bad:
        rule = "a finite number" if lo is None and hi is None else _range_text(lo, hi, lo_open)
        raise NumberError(f"{what} must be {rule}, not {shown}")
    return value


def parse_number(text: str, what: str, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False) -> float:
    """A finite float from plain ASCII decimal ``text``, checked against ``[lo, hi]``.

    Parameters
    ----------
    text : what the user typed, e.g. ``"-0.25"`` or ``"1e-3"``.
    what : the name the message uses, e.g. ``"--tolerance"``.
    lo, hi : the allowed range (None: unbounded on that side); ``lo_open`` excludes ``lo``.

    Raises
    ------
    NumberError
        On anything but ``[+-]digits[.digits][e[+-]digits]``, a non-finite value, or one
        outside the range.
    """
    if not isinstance(text, str) or not _DECIMAL.fullmatch(text):
        if isinstance(text, str) and _NON_FINITE.fullmatch(text):
            return check_range(math.inf, what, lo, hi, lo_open, repr(text))
        raise NumberError(f"{what} must be a plain decimal number (like 0.5, -2 or 1e-3), not {text!r}")
    return check_range(float(text), what, lo, hi, lo_open, repr(text))


def parse_integer(text: str, what: str, lo: int | None = None, hi: int | None = None) -> int:
    """An integer from plain ASCII digits ``text``, checked against ``[lo, hi]``."""
    if not isinstance(text, str) or not _INTEGER.fullmatch(text):
        raise NumberError(f"{what} must be a whole number in plain digits (like 4), not {text!r}")
    value = int(text)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise NumberError(f"{what} must be {_range_text(lo, hi, False)}, not {text!r}")
    return value


def parse_numbers(text: str, what: str, counts: tuple[int, ...], lo: float | None = None,
                  hi: float | None = None, lo_open: bool = False) -> list[float]:
    """Comma-separated numbers (``"0.1,-2,3"``); their count must be one of ``counts``."""
    if not isinstance(text, str):
        raise NumberError(f"{what} must be text like '0,1', not {text!r}")
    parts = text.split(",")
    if len(parts) not in counts:
        want = " or ".join(str(c) for c in counts)
        raise NumberError(f"{what} needs {want} comma-separated numbers, not {len(parts)} in {text!r}")
    return [parse_number(p, f"{what} {text!r}: each value", lo, hi, lo_open) for p in parts]


__all__ = ["NumberError", "check_range", "parse_integer", "parse_number", "parse_numbers"]
