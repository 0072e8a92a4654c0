"""The certified writer: code a field so that its added error provably holds.

The codec is asked for a target error (exposure units) a hair below the requested
one; the coded form is then decoded exactly as a reader holds it (float32
coefficients or factors) and the added error is measured on **every** sample
against the original. If the maximum is above the request (float32 rounding can
do that by a few 1e-6 of a greylevel), the field is coded again with a smaller
target, until it holds. The certificate records the request, the measured maximum,
99th percentile and mean, in greylevels (``g = 255 E / I_max``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from tqdm import tqdm

from rif.core.field import Field
from rif.errors import InputError
from rif.store import dct, lowrank
from rif.store.codec import Coded, Reader

CODECS = {dct.NAME: (dct.encode, dct.DctReader), lowrank.NAME: (lowrank.encode, lowrank.LowRankReader)}
CODEC_OPTIONS = {dct.NAME: ("block",), lowrank.NAME: ("tile",)}
# A DCT block side above 255 would overflow the uint16 coefficient counts of a row.
OPTION_RANGES = {"block": (2, 255), "tile": (1, 4096)}
# First coding target as a fraction of the request: the float32 in-memory form rounds
# each decoded sample by ~1e-7 of its size, far below this margin (2**-10 of the target).
FIRST_TARGET = 1 - 2.0**-10
REFINE = 0.9  # each further attempt codes to 90% of the previous target
ATTEMPTS = 8
HISTOGRAM_BINS = 4096  # p99 is the upper edge of its bin: exact to max_added_error / 4096


@dataclass(frozen=True)
class Certificate:
    """The added error of a compressed field, measured on every sample (greylevels)."""

    max_added_error: float  # the request
    measured_max: float
    measured_p99: float  # nearest-rank p99, as the upper edge of its bin (of max_added_error / 4096)
    measured_mean: float
    samples: int  # how many samples were measured (all of them)
    attempts: int  # codings until the maximum held
    coded_target: float  # the target (greylevels) of the coding that held

    def as_dict(self) -> dict:
        return asdict(self)


def reader_for(coded: Coded) -> Reader:
    """The in-memory reader of a coded payload."""
    if coded.codec not in CODECS:
        raise InputError(f"unknown codec {coded.codec!r}; known: {', '.join(CODECS)}")
    return CODECS[coded.codec][1](coded)


def added_error(original: np.ndarray, decoded: np.ndarray, i_max: float, limit: float):
    """Max, p99 and mean of ``|decoded - original|`` over every sample, in greylevels.

    Both ``(nr, nq, H, W, C)``; measured in float64 one light row at a time. The p99
    comes from a histogram over ``[0, limit]`` greylevels (larger errors count in its
    last bin) and is the upper edge of its bin.
    """
    scale = 255.0 / i_max
    largest, total = 0.0, 0.0
    counts = np.zeros(HISTOGRAM_BINS, np.int64)
    for j in range(original.shape[0]):
        err = np.abs(decoded[j].astype(np.float64) - original[j]).reshape(-1) * scale
        largest = max(largest, float(err.max(initial=0.0)))
        total += float(err.sum())
        bins = np.minimum((err / limit * HISTOGRAM_BINS).astype(np.int64), HISTOGRAM_BINS - 1)
        counts += np.bincount(bins, minlength=HISTOGRAM_BINS)
    n = original.size
    p99_bin = int(np.searchsorted(np.cumsum(counts), 0.99 * n))
    return largest, (p99_bin + 1) * limit / HISTOGRAM_BINS, total / n if n else 0.0


def compress_samples(field: Field, codec: str, max_added_error: float, *, progress: bool = False,
                     **options) -> tuple[Coded, Certificate]:
    """Code ``field.samples`` with ``codec`` within ``max_added_error`` greylevels on every
    sample; returns the coded payload and its certificate.

    Parameters
    ----------
    field : the field to compress.
    codec : ``"dct"`` or ``"lowrank"``.
    max_added_error : greylevels (``g = 255 E / I_max``), > 0.
    options : the codec's own (``block`` for dct, ``tile`` for lowrank).
    """
    if codec not in CODECS:
        raise InputError(f"--codec must be one of {', '.join(CODECS)}, not {codec!r}")
    if not max_added_error > 0 or not np.isfinite(max_added_error):
        raise InputError(f"--max-added-error must be a finite number of greylevels > 0, not {max_added_error}")
    unknown = set(options) - set(CODEC_OPTIONS[codec])
    if unknown:
        raise InputError(f"codec {codec!r} takes options {CODEC_OPTIONS[codec]}, not {sorted(unknown)}")
    for name, value in options.items():
        low, high = OPTION_RANGES[name]
        if int(value) != value or not low <= value <= high:
            raise InputError(f"--{name} must be an integer in [{low}, {high}], not {value}")
    encode, reader_class = CODECS[codec]
    target = max_added_error / 255.0 * field.i_max
    coded_target = target * FIRST_TARGET
    with tqdm(total=ATTEMPTS, desc=f"{codec} coding", disable=not progress, leave=False) as bar:
        for attempt in range(1, ATTEMPTS + 1):
            coded = encode(field.samples, coded_target, **options)
            decoded = reader_class(coded).decode()
            worst, p99, mean = added_error(field.samples, decoded, field.i_max, max_added_error)
            bar.update()
            if worst <= max_added_error:
                return coded, Certificate(float(max_added_error), worst, min(p99, worst), mean,
                                          int(field.samples.size), attempt, coded_target * 255.0 / field.i_max)
            coded_target *= REFINE
    raise ArithmeticError(f"{codec} coding did not meet {max_added_error} greylevels in {ATTEMPTS} attempts")
