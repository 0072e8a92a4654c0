"""JSON for figures: NumPy scalars and arrays become plain numbers and lists."""

from __future__ import annotations

import numpy as np


def plain(value):
    """``json.dump(..., default=plain)``: NumPy scalars and arrays as Python values."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
