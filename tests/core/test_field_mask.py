"""Field masks: bool as is, 0/1 and 0/255 numbers normalised, anything else refused."""

import numpy as np
import pytest

import rif
from rif.core.field import FieldError

from tests.helpers import fresh_rng, random_field


@pytest.mark.parametrize("dtype,on", [(np.uint8, 255), (np.uint8, 1), (np.int32, 1), (np.float32, 1.0)])
def test_numeric_masks_become_bool(dtype, on):
    rng = fresh_rng("mask normalise")
    f = random_field(rng)
    covered = rng.random(f.shape[:2]) > 0.3
    g = rif.Field(f.samples, f.grid, f.camera, f.i_max, mask=np.where(covered, on, 0).astype(dtype))
    assert g.mask.dtype == bool and np.array_equal(g.mask, covered)


@pytest.mark.parametrize("values", [(0, 2), (0, 1, 255), (0, 0.5)])
def test_other_values_are_refused(values):
    rng = fresh_rng("mask refuse")
    f = random_field(rng)
    mask = rng.choice(np.array(values), f.shape[:2])
    mask.flat[: len(values)] = values  # every value present
    with pytest.raises(FieldError, match="mask must hold 0/1"):
        rif.Field(f.samples, f.grid, f.camera, f.i_max, mask=mask)
