"""rif's PNG writer, decoded by Pillow (an independent PNG reader)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from rif.io.png import encode_png
from tests.helpers import fresh_rng


@pytest.mark.parametrize("shape,mode", [((5, 7), "L"), ((5, 7, 1), "L"), ((6, 4, 3), "RGB")])
def test_png_decodes_to_the_same_pixels(shape, mode):
    rng = fresh_rng("png")
    pixels = rng.integers(0, 256, shape, dtype=np.uint8)
    img = Image.open(io.BytesIO(encode_png(pixels)))
    img.load()
    assert img.mode == mode and img.size == (shape[1], shape[0])
    assert np.array_equal(np.asarray(img), pixels.reshape(shape[:2] + ((3,) if mode == "RGB" else ())))


def test_png_refuses_other_dtypes_and_channels():
    with pytest.raises(ValueError, match="uint8"):
        encode_png(np.zeros((2, 2), np.float32))
    with pytest.raises(ValueError, match="H, W"):
        encode_png(np.zeros((2, 2, 4), np.uint8))
