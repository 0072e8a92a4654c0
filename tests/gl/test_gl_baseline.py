"""GLBaseline (``shaders/baseline.frag``) against the NumPy baselines (``rif.recover.baselines``), every
model, direction mode and storage precision, on preset fields, for point (on and off the
plane) and directional lights.

Tolerance per pixel and channel, from ``A = sum_l I_l s_l sum_k |w_k| |c_k|`` (float64, the
magnitude of the dot products' terms; ``s_l`` the irradiance scale, times the chroma for LRGB):

- float32 arithmetic: the K-term dot product (K roundings), the weight vector (normalise,
  square roots, products: ``BASIS_ULPS``), the intensity and scale products and the sum
  over lights (4 more): ``(K + BASIS_ULPS + 4 + n_lights)`` unit roundoffs of ``A``;
- the direction from float32 positions: ``L - P`` carries ``(|L| + |P|) 2^-24`` absolute,
  so the unit direction turns by that over ``d``; the weights have derivatives of order 3
  (HSH order 3 is the steepest: ``|dw/dl| <= 3 max|w|``), and ``1/d^2`` moves by twice
  that relatively: ``DIRECTION_GAIN (|L| + |P|) / d`` unit roundoffs of ``A``;
- half storage: every coefficient rounded to ``2^-11`` relative (``A`` once; LRGB's chroma
  is half too: twice), or, subnormal after the storage scale ``2^k``, by half its step
  ``2^-24``: ``2^-25 2^-k |w_k|`` per term;
- GL may flush float32 subnormals to zero: a flushed coefficient moves its term by less than
  ``FLT_MIN |w_k|``, and the result by ``FLT_MIN``.
"""

import numpy as np
import pytest

from rif.recover import baselines
from app.bench.extreme import small_field
from rif.gl.baseline import GLBaseline
from rif.gl.textures import storage_exponent
from rif.core.lights import DirectionalLight, PointLight

from tests.helpers import fresh_rng

EPS32 = 2.0**-24
BASIS_ULPS = 16  # normalize (3), sqrt(w/(1+w)) (3), t = 2w - 1 and the products (<= 6), margin
DIRECTION_GAIN = 3 + 2  # weight slope (HSH order 3) + the 1/d^2 scale
HALF_UNIT_ROUNDOFF = 2.0**-11
FLT_MIN = float(np.finfo(np.float32).tiny)
HALF_SUBNORMAL_ROUNDING = 2.0**-25  # half of float16's smallest step


def _lights(rng, fld, centre):
    (qa, qb), (ra, rb) = fld.grid.q_range, fld.grid.r_range
    on = PointLight((rng.uniform(qa, qb), rng.uniform(ra, rb), 0.0), rng.uniform(0.2, 1.0))
    off = PointLight((rng.uniform(qa, qb), rng.uniform(ra, rb), -rng.uniform(0.1, 2.0)),
                     rng.uniform(0.2, 1.0))
    t = np.array([rng.uniform(qa, qb), rng.uniform(ra, rb), 0.0])
    direc = DirectionalLight(tuple(t - centre), rng.uniform(0.2, 1.0))
    return [on, off, direc]


def _tolerance(fit, lights, precision: str) -> np.ndarray:
    """Per pixel and channel, ``(H, W, C)`` (module docstring)."""
    coef = np.abs(fit.coefficients.astype(np.float64))
    h, w, c = fit.shape
    a = np.zeros((h, w, c))
    wsum = np.zeros((h, w, c))  # sum_l I_l s_l sum_k |w_k| (chroma)
    spread = np.zeros((h, w))
    origin = fit.points if fit.points is not None else np.broadcast_to(fit.centre, (h, w, 3))
    for light in lights:
        weights, scale = fit.light_weights(light)
        wk = np.abs(np.broadcast_to(weights, (h, w, fit.terms)))
        term = (np.einsum("hwk,hwk->hw", coef, wk)[..., None] * fit.chroma if fit.chroma is not None
                else np.einsum("hwck,hwk->hwc", coef, wk))
        gain = np.asarray(scale)[..., None] * float(np.max(light.intensity))
        a += term * gain
        chroma = 1.0 if fit.chroma is None else np.abs(fit.chroma)
        wsum += wk.sum(-1)[..., None] * chroma * gain
        if isinstance(light, PointLight):
            lp = np.asarray(light.position)
            d = np.linalg.norm(lp - origin, axis=-1)
            spread = np.maximum(spread, (np.abs(lp).sum() + np.abs(origin).sum(-1)) / d)
    ulps = fit.terms + BASIS_ULPS + 4 + len(lights) + DIRECTION_GAIN * spread[..., None]
    tol = ulps * EPS32 * a + FLT_MIN * (1 + wsum)
    if precision == "half":
        stored = fit.coefficients if fit.chroma is None else fit.coefficients[:, :, None]
        scale = 2.0 ** -storage_exponent(stored, "half")
        tol += (HALF_UNIT_ROUNDOFF * a * (2 if fit.chroma is not None else 1)
                + HALF_SUBNORMAL_ROUNDING * scale * wsum)
    return tol


@pytest.mark.parametrize("scene", ["glossy-blob", "coin"])
def test_gl_baseline_matches_numpy(gl_ctx, scene):
    rng = fresh_rng(f"gl-baseline-{scene}")
    _, _, fld = small_field(scene, n=int(rng.integers(4, 8)))
    for model in baselines.MODELS:
        for mode in baselines.DIRECTION_MODES:
            fit = baselines.fit(fld, model, direction_mode=mode)
            lights = _lights(rng, fld, fit.centre)
            for subset in (lights[:1], lights):
                want = fit.evaluate(subset)
                assert np.abs(want).max() > 0, "black reference"
                for precision in ("float", "half"):
                    with GLBaseline(fit, ctx=gl_ctx, precision=precision, mask=fld.mask) as gl:
                        got = gl.relight(subset)
                    err = np.abs(got.image - want)
                    tol = _tolerance(fit, subset, precision)
                    case = f"{scene} {model} {mode} {precision} {len(subset)} light(s)"
                    worst = np.unravel_index(int(np.argmax(err - tol)), err.shape)
                    assert np.all(err <= tol), (
                        f"{case}: error {err[worst]:.3g} > tolerance {tol[worst]:.3g} at {worst}")
                    assert np.array_equal(got.coverage, fld.mask), case


def test_gl_baseline_changes_with_the_light_and_counts_its_bytes(gl_ctx):
    rng = fresh_rng("gl-baseline-moved")
    _, _, fld = small_field("glossy-blob", n=5)
    fit = baselines.fit(fld, "hsh3", direction_mode="per-pixel")
    a, b = _lights(rng, fld, fit.centre)[:2]
    with GLBaseline(fit, ctx=gl_ctx, precision="half") as gl:
        one, two = gl.relight([a]).image, gl.relight([b]).image
        h, w, c = fit.shape
        assert gl.nbytes == h * w * c * fit.terms * 2 + h * w * 3 * 4  # half coefs + points
    assert np.abs(one - two).max() > 0.01 * np.abs(one).max()
