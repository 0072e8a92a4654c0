"""The certified writer and relighting from the compressed form.

The certificate is checked against an independent measurement of every sample; the
relight from the coded form against relighting the decoded field (float rounding)
and against the uncompressed field (the certified error times the lights' gains)."""

import numpy as np
import pytest

from rif.core.lights import DirectionalLight, PointLight
from rif.core.relight import NumpyRelighter, plane_query, surface_points
from rif.errors import InputError
from rif.store.certify import HISTOGRAM_BINS, compress_samples
from rif.store.compressed import CompressedField

from tests.helpers import fresh_rng
from tests.store.helpers import smooth_field

# float32 relighting sums a few hundred products per value (see test_codecs)
FLOAT32_SUM = 512 * 2.0**-24
OPTIONS = {"dct": {"block": 4}, "lowrank": {"tile": 2}}


@pytest.mark.parametrize("codec", ["dct", "lowrank"])
def test_certificate_is_the_measured_error_of_every_sample(codec):
    rng = fresh_rng(f"certificate-{codec}")
    field = smooth_field(rng)
    g = float(rng.uniform(0.3, 4.0))
    coded, cert = compress_samples(field, codec, g, **OPTIONS[codec])
    cf = CompressedField(coded, cert, field.grid, field.camera, field.i_max)
    err = np.abs(cf.decoded().samples.astype(np.float64) - field.samples) * 255 / field.i_max
    assert cert.measured_max <= g
    assert cert.measured_max == pytest.approx(err.max(), rel=1e-12, abs=1e-12)
    p99 = np.percentile(err, 99, method="inverted_cdf")  # nearest rank, as the certificate's
    assert p99 - 1e-9 <= cert.measured_p99 <= p99 + g / HISTOGRAM_BINS + 1e-9
    assert cert.measured_mean == pytest.approx(err.mean(), rel=1e-9)
    assert cert.samples == field.samples.size and cert.attempts >= 1
    assert cf.ratio_to_half > 1


def test_bad_requests_are_input_errors():
    field = smooth_field(fresh_rng("certificate-bad"))
    for codec, g, options in (("jpeg", 1.0, {}), ("dct", 0.0, {}), ("dct", float("nan"), {}),
                              ("dct", 1.0, {"tile": 3}), ("dct", 1.0, {"block": 1}),
                              ("dct", 1.0, {"block": 256}), ("lowrank", 1.0, {"tile": 0})):
        with pytest.raises(InputError):
            compress_samples(field, codec, g, **options)


def _lights(rng):
    return [PointLight((float(rng.uniform(-0.9, 0.9)), float(rng.uniform(-0.9, 0.9)), 0.0), 1.5),
            PointLight((float(rng.uniform(-0.9, 0.9)), float(rng.uniform(-0.9, 0.9)), 0.0),
                       (0.2, 1.0, 0.6)),
            PointLight((float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.3, 0.3)), -0.4), 0.8),
            DirectionalLight(tuple(np.array([0.05, -0.08, -1.0]) / np.linalg.norm([0.05, -0.08, -1.0])),
                             0.5)]


def _gain_bound(field, lights):
    """Per pixel ``sum_l |I_l| * gain_l``: the factor the certified sample error can grow by."""
    points, _ = surface_points(field)
    bound = np.zeros(field.shape[:2])
    for light in lights:
        power = float(np.max(np.abs(np.atleast_1d(light.intensity))))
        if isinstance(light, PointLight) and light.on_plane:
            bound += power
        else:
            _, factor, lit = plane_query(points, light)
            bound += power * np.where(lit, np.nan_to_num(factor), 0.0)
    return bound[..., None]


@pytest.mark.parametrize("codec", ["dct", "lowrank"])
def test_relight_from_compressed_form(codec):
    rng = fresh_rng(f"relight-{codec}")
    field = smooth_field(rng, depth=True)
    cf = CompressedField.from_field(field, codec, float(rng.uniform(0.5, 3.0)), **OPTIONS[codec])
    lights = _lights(rng)
    for dtype in (np.float32, np.float64):
        got = cf.relighter(dtype=dtype).relight(lights, policy="zero")
        on_decoded = NumpyRelighter(cf.decoded(), dtype=np.float64).relight(lights, policy="zero")
        gain = _gain_bound(field, lights)
        tol = FLOAT32_SUM * gain * np.abs(field.samples).max()
        assert np.all(np.abs(got.image - on_decoded.image) <= tol), np.abs(got.image - on_decoded.image).max()
        assert np.array_equal(got.coverage, on_decoded.coverage)
        exact = NumpyRelighter(field, dtype=np.float64).relight(lights, policy="zero").image
        certified = cf.certificate.measured_max / 255 * field.i_max * gain
        excess = np.abs(got.image - exact) - certified - tol
        assert excess.max() <= 0, f"relight beyond the certified error by {excess.max()}"
        assert np.abs(got.image).max() > 0
