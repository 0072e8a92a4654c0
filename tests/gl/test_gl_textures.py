"""Texture packing: chunk plans cover every pixel and bilinear cell once, uploads
round-trip, half storage is scaled by a power of two and never overflows."""

import numpy as np
import pytest

from rif.errors import InputError
from rif.gl.textures import HALF_TOP_EXPONENT, plan_chunks, storage_exponent, upload_field

from tests.helpers import fresh_rng, random_field

HALF_UNIT_ROUNDOFF = 2.0**-11  # float16 keeps 10 fraction bits: rounding <= 2^-11 relative


def _check_plan(shape, texel_bytes, max_size, budget, plans):
    nr, nq, h, w, _ = shape
    pixels = np.zeros((h, w), int)
    cells = {}
    for p in plans:
        assert max(p.width, p.height, p.depth) <= max_size, p
        assert p.nbytes(texel_bytes) <= budget, p
        assert p.nq >= 2 and p.nr >= 2 and p.i0 + p.nq <= nq and p.j0 + p.nr <= nr, p
        if (p.i0, p.j0) == (0, 0):
            pixels[p.y0:p.y0 + p.height, p.x0:p.x0 + p.width] += 1
        for j0 in range(p.j0, p.last_cell[1] + 1):
            for i0 in range(p.i0, p.last_cell[0] + 1):
                key = (p.x0, p.y0, i0, j0)
                assert key not in cells, f"cell {(i0, j0)} of tile {(p.x0, p.y0)} drawn twice"
                cells[key] = p
    assert np.all(pixels == 1), "every pixel in exactly one tile"
    tiles = {(p.x0, p.y0) for p in plans}
    assert len(cells) == len(tiles) * (nq - 1) * (nr - 1), "every cell in every tile"


def test_plans_cover_pixels_and_cells_exactly_once():
    rng = fresh_rng("plan")
    for _ in range(200):
        shape = (int(rng.integers(2, 40)), int(rng.integers(2, 40)), int(rng.integers(1, 50)),
                 int(rng.integers(1, 50)), int(rng.choice([1, 3])))
        texel = shape[4] * int(rng.choice([2, 4]))
        max_size = int(rng.integers(4, 64))
        budget = int(rng.integers(4 * texel, 10**6))
        plans = plan_chunks(shape, texel, max_size, budget)
        _check_plan(shape, texel, max_size, budget, plans)


def test_plan_is_one_texture_when_it_fits():
    (plan,) = plan_chunks((16, 16, 512, 512, 3), 6, 2048, 512 * 2**20)
    assert (plan.width, plan.height, plan.depth) == (512, 512, 256)


def test_plan_refuses_impossible_limits():
    with pytest.raises(InputError, match="max_texture_size"):
        plan_chunks((2, 2, 4, 4, 1), 4, 3, 10**6)
    with pytest.raises(InputError, match="byte_budget"):
        plan_chunks((2, 2, 4, 4, 1), 4, 64, 15)


def test_half_exponent_puts_the_largest_value_below_2_to_15():
    rng = fresh_rng("half-exponent")
    for _ in range(50):
        top = 10.0 ** rng.uniform(-30, 30)
        samples = np.float32(rng.random((3, 4)) * top)
        k = storage_exponent(samples, "half")
        scaled = float(np.max(np.abs(samples))) * 2.0**k
        assert 2.0 ** (HALF_TOP_EXPONENT - 1) <= scaled < 2.0**HALF_TOP_EXPONENT, (top, k)
    assert storage_exponent(np.zeros(3, np.float32), "half") == 0
    assert storage_exponent(samples, "float") == 0
    with pytest.raises(InputError, match="inf or NaN"):
        storage_exponent(np.array([1.0, np.inf], np.float32), "half")


@pytest.mark.parametrize("precision", ["float", "half"])
def test_upload_round_trips_every_chunk(gl_ctx, precision):
    rng = fresh_rng(f"upload-{precision}")
    field = random_field(rng, nq=3, nr=4, w=7, h=5, c=3, scale=10.0 ** rng.uniform(-8, 8))
    chunks, scale = upload_field(gl_ctx, field, precision=precision, max_texture_size=4,
                                 byte_budget=4 * 4 * 6 * 12)
    assert len(chunks) > 1
    dtype = {"float": np.float32, "half": np.float16}[precision]
    tol = 0.0 if precision == "float" else HALF_UNIT_ROUNDOFF
    for chunk in chunks:
        p = chunk.plan
        got = np.frombuffer(chunk.texture.read(), dtype).reshape(p.nr, p.nq, p.height, p.width, 3)
        want = field.samples[p.j0:p.j0 + p.nr, p.i0:p.i0 + p.nq, p.y0:p.y0 + p.height,
                             p.x0:p.x0 + p.width]
        back = got.astype(np.float64) * scale
        assert np.all(np.isfinite(back))
        if precision == "float":
            assert np.array_equal(got, want), p
        err = np.abs(back - want) - tol * np.abs(want)
        assert np.all(err <= 2.0**-25 * scale), (p, float(err.max()))  # + half's subnormal step
        chunk.texture.release()
