"""The codecs: DCT pieces against scipy, entropy streams, and each codec's decode and
its readers (weighted sums, per-pixel cells) against direct computations on the
decoded samples."""

import numpy as np
import pytest
from scipy.fft import dct as scipy_dct

from rif.core.relight import weighted_sum
from rif.store import dct, entropy, lowrank
from rif.store.codec import active_rows, pack_rows, unpack_rows

from tests.helpers import fresh_rng
from tests.store.helpers import smooth_field

# A reader sums at most a few hundred float32 products per value (a block's coefficients,
# or a tile's rank): relative rounding <= 512 * 2**-24 of the largest term's size.
FLOAT32_SUM = 512 * 2.0**-24
CODECS = [(dct, dct.DctReader, {"block": 4}), (lowrank, lowrank.LowRankReader, {"tile": 2})]


def test_dct_basis_is_scipy_orthonormal_dct():
    for n in (1, 2, 5, 16, 31):
        # the DCT of a unit impulse at x is row x of the basis
        expected = scipy_dct(np.eye(n), axis=1, norm="ortho")
        assert np.allclose(dct.dct_basis(n), expected, atol=1e-13), n


def test_zigzag_is_a_permutation_by_rising_frequency():
    for br, bq in ((4, 4), (3, 5), (7, 2)):
        order = dct.zigzag(br, bq)
        assert sorted(order.tolist()) == list(range(br * bq))
        kr, kq = np.divmod(order, bq)
        assert np.all(np.diff(kr + kq) >= 0)
        assert order[0] == 0


def test_block_sizes_split_evenly():
    assert dct.block_sizes(62, 62, 32) == (31, 31)
    assert dct.block_sizes(62, 9, 16) == (16, 9)
    assert dct.block_sizes(7, 9, 4) == (4, 3)


def test_int_streams_round_trip_with_escapes():
    rng = fresh_rng("entropy")
    values = rng.integers(-300, 300, 5000) * (rng.random(5000) < 0.3)
    values[:3] = [2**30, -(2**30), -128]
    streams = entropy.pack_ints(values)
    assert np.array_equal(entropy.unpack_ints(streams), values)
    with pytest.raises(ValueError):
        entropy.unpack_ints({"small": streams["small"], "escape": entropy.compress_bytes(b"")})


def test_active_rows_and_bitmap():
    rng = fresh_rng("rows")
    field = smooth_field(rng)
    rows = active_rows(field.samples)
    flat = field.samples.reshape(*field.samples.shape[:2], -1)
    assert np.array_equal(rows, np.flatnonzero(np.any(flat != 0, axis=(0, 1))))
    assert 0 < rows.size < flat.shape[-1]
    assert np.array_equal(unpack_rows(pack_rows(rows, flat.shape[-1]), flat.shape[-1]), rows)


@pytest.mark.parametrize(("module", "reader_class", "options"), CODECS, ids=["dct", "lowrank"])
@pytest.mark.parametrize("target", [1e-3, 3e-2])
def test_decode_within_target_on_every_sample(module, reader_class, options, target):
    rng = fresh_rng(f"{module.NAME}-decode")
    field = smooth_field(rng)
    decoded = reader_class(module.encode(field.samples, target, **options)).decode()
    err = np.abs(decoded.astype(np.float64) - field.samples)
    # the encoder checks in float64; the reader keeps float32 (a few 1e-8 of a unit sample)
    assert err.max() <= target + FLOAT32_SUM, (err.max(), target)
    background = ~np.any(field.samples != 0, axis=(0, 1))
    assert np.all(decoded[:, :, background] == 0)  # uncoded rows are exactly zero
    assert err.max() > 0  # it really quantised something


@pytest.mark.parametrize(("module", "reader_class", "options"), CODECS, ids=["dct", "lowrank"])
def test_weighted_sum_matches_decoded_samples(module, reader_class, options):
    rng = fresh_rng(f"{module.NAME}-weighted-sum")
    field = smooth_field(rng)
    reader = reader_class(module.encode(field.samples, 1e-2, **options))
    decoded = reader.decode()
    nr, nq, h, w, c = field.samples.shape
    for rgb in (False, True):
        weights = np.zeros((nr, nq, c))
        for _ in range(3):  # three lights' cells, anywhere (across block edges too)
            j, i = rng.integers(0, nr - 1), rng.integers(0, nq - 1)
            power = rng.uniform(0.1, 2.0, c) if rgb else np.full(c, rng.uniform(0.1, 2.0))
            weights[j:j + 2, i:i + 2] += rng.dirichlet(np.ones(4)).reshape(2, 2, 1) * power
        got = np.zeros((h, w, c), np.float64)
        reader.weighted_sum(weights, got)
        expected = np.einsum("jic,jihwc->hwc", weights, decoded.astype(np.float64))
        tol = FLOAT32_SUM * np.abs(weights).sum() * np.abs(decoded).max()
        assert np.abs(got - expected).max() <= tol, (rgb, np.abs(got - expected).max(), tol)
        also = np.zeros((h, w, c), np.float32)
        weighted_sum(decoded, weights, also)  # the uncompressed path on the decoded samples
        assert np.abs(also - got).max() <= 2 * tol


@pytest.mark.parametrize(("module", "reader_class", "options"), CODECS, ids=["dct", "lowrank"])
def test_gather_matches_decoded_cells(module, reader_class, options):
    rng = fresh_rng(f"{module.NAME}-gather")
    field = smooth_field(rng)
    reader = reader_class(module.encode(field.samples, 1e-2, **options))
    decoded = reader.decode().astype(np.float64)
    nr, nq, h, w, c = field.samples.shape
    i0, j0 = rng.integers(0, nq - 1, (h, w)), rng.integers(0, nr - 1, (h, w))
    wq, wr = rng.random((h, w)), rng.random((h, w))
    got = reader.gather(i0, j0, wq, wr, np.dtype(np.float64))
    expected = np.zeros((h, w, c))
    for y in range(h):
        for x in range(w):
            cell = decoded[j0[y, x]:j0[y, x] + 2, i0[y, x]:i0[y, x] + 2, y, x]  # (2, 2, C)
            a, b = wq[y, x], wr[y, x]
            expected[y, x] = ((1 - b) * ((1 - a) * cell[0, 0] + a * cell[0, 1])
                              + b * ((1 - a) * cell[1, 0] + a * cell[1, 1]))
    tol = FLOAT32_SUM * np.abs(decoded).max()
    assert np.abs(got - expected).max() <= tol, np.abs(got - expected).max()
    assert np.abs(expected).max() > 0


def test_lowrank_rank_zero_tile():
    rng = fresh_rng("lowrank-rank-zero")
    field = smooth_field(rng, c=1)
    samples = field.samples.copy()
    samples[:, :, :2, :2] = 1e-4 + 1e-3 * samples[:, :, 2:4, 2:4]  # active, within target/2 of 0
    coded = lowrank.encode(samples, 0.01, tile=2)
    assert {key: k for key, k, *_ in coded.params["tiles"]}[0] == 0  # tile 0 is rank 0
    reader = lowrank.LowRankReader(coded)
    decoded = reader.decode()
    assert np.abs(decoded.astype(np.float64) - samples).max() <= 0.01 + FLOAT32_SUM
    assert np.all(decoded[:, :, :2, :2] == 0)


def test_dct_zero_blocks_and_escape_values():
    rng = fresh_rng("dct-extremes")
    field = smooth_field(rng, c=1)
    samples = field.samples * 1e4  # large values: the coefficients need the escape stream
    samples[:4, :3] = 0  # a whole block of lights dark everywhere: not coded
    coded = dct.encode(samples, 1.0, block=4)
    decoded = dct.DctReader(coded).decode()
    assert np.abs(decoded.astype(np.float64) - samples).max() <= 1.0 + FLOAT32_SUM * samples.max()
    assert len(entropy.decompress_bytes(coded.streams["coefficients.escape"])) > 0
    assert np.all(decoded[:4, :3] == 0)
