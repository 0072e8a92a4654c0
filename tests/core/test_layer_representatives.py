"""Where each depth layer's representative sits, computed here independently of the
layer modules: uniform layers at the midpoint of equal slices of the field's
radiometric range, the paper's layers at ``a + a^3`` of their start (Eq. (7)), plane-
parallel ``z`` layers at their midpoints, and every pixel's representative depth along
its own ray from ``z = C_z + a cos phi`` and ``a_hat = kappa(cos phi) z``.
"""

from __future__ import annotations

import numpy as np
import pytest

from rif.core.layers import auto_table, quantise, uniform_table
from rif.recover.depth import DepthResult, uniform_layers

from tests.helpers import fresh_rng, random_field

F64 = 1e-12  # float64 values of order 1 computed along two paths (a few roundings)


def _geometry(field):
    """cos phi (the ray's z) and z = C_z + a cos phi per pixel, from K, R and C directly."""
    cam = field.camera
    h, w = cam.height, cam.width
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    d = np.einsum("ij,hwj->hwi", cam.R @ np.linalg.inv(cam.K), np.stack([u, v, np.ones_like(u)], -1))
    c = d[..., 2] / np.linalg.norm(d, axis=-1)
    return c, cam.C[2] + np.asarray(field.depth, float) * c


def _kappa(c, eps, b0, b1):
    """kappa^2 = 27 eps cos / (4 (3 B0 cos + B1)) (Sec. 5.1, exponent 1/2)."""
    return np.sqrt(27 * eps * c / (4 * (3 * b0 * c + b1)))


def _layer_of(boundaries, x):
    """The layer of each value: boundaries[k] <= x < boundaries[k+1], the last one closed."""
    k = np.array([np.count_nonzero(boundaries[:-1] <= v) - 1 for v in x.ravel()]).reshape(x.shape)
    return np.clip(k, 0, len(boundaries) - 2)


def _field(label):
    rng = fresh_rng(label)
    field = random_field(rng, nq=3, nr=3, w=16, h=12, c=1, depth=True, mask=True)
    return rng, field, float(rng.uniform(0.1, 1)), float(rng.uniform(0.5, 5)), float(rng.uniform(0.01, 0.1))


def test_uniform_layers_are_equal_slices_represented_by_their_midpoints():
    rng, field, b0, b1, eps = _field("uniform-representatives")
    n = int(rng.integers(2, 12))
    c, z = _geometry(field)
    valid = field.mask & np.isfinite(field.depth)
    kappa = _kappa(c, eps, b0, b1)
    a_hat = kappa * z
    bnd = np.linspace(a_hat[valid].min(), a_hat[valid].max(), n + 1)
    mid = 0.5 * (bnd[:-1] + bnd[1:])
    table = uniform_table(field, n, b0, b1, eps)
    np.testing.assert_allclose(table.boundaries, bnd, rtol=F64)
    np.testing.assert_allclose(table.representatives, mid, rtol=F64)
    layered = quantise(field, table)
    k = _layer_of(bnd, a_hat)
    assert np.array_equal(layered.index[valid], k[valid])
    # each pixel's representative depth along its own ray: a = (mid / kappa - C_z) / cos phi
    expect = (mid[k] / kappa - field.camera.C[2]) / c
    got = layered.representative_depth()
    np.testing.assert_allclose(got[valid], expect[valid], rtol=F64)
    assert np.all(np.isinf(got[~valid]))
    # within half a layer of the true depth (in a: the half-thickness over kappa cos phi)
    half = 0.5 * (bnd[1] - bnd[0]) / (kappa * c)
    assert np.all(np.abs(got[valid] - field.depth[valid]) <= half[valid] * (1 + F64))


def test_auto_layers_represent_each_layer_by_a_plus_a_cubed_of_its_start():
    _, field, b0, b1, eps = _field("auto-representatives")
    c, z = _geometry(field)
    valid = field.mask & np.isfinite(field.depth)
    kappa = _kappa(c, eps, b0, b1)
    table = auto_table(field, b0, b1, eps)
    start = table.boundaries[:-1]
    np.testing.assert_allclose(table.representatives, start + start**3, rtol=1e-15)
    assert start[0] == pytest.approx(float((kappa * z)[valid].min()), rel=F64)
    layered = quantise(field, table)
    k = _layer_of(table.boundaries, kappa * z)
    rep = start[k] + start[k] ** 3
    expect = (rep / kappa - field.camera.C[2]) / c
    np.testing.assert_allclose(layered.representative_depth()[valid], expect[valid], rtol=F64)


def test_z_layers_and_depth_results_convert_midpoints_along_each_ray():
    rng, field, *_ = _field("z-representatives")
    n = int(rng.integers(2, 9))
    table = uniform_layers(1.0, 3.0, n)
    bnd = np.linspace(1.0, 3.0, n + 1)
    np.testing.assert_allclose(table.boundaries, bnd, rtol=F64)
    np.testing.assert_allclose(table.representatives, 0.5 * (bnd[:-1] + bnd[1:]), rtol=F64)
    c, _ = _geometry(field)
    h, w = c.shape
    layer = rng.integers(-1, n, (h, w)).astype(np.int16)
    result = DepthResult(np.zeros((h, w), np.float32), layer, np.zeros((h, w), np.float32), table,
                         layer >= 0, np.zeros((h, w)))
    mid = 0.5 * (bnd[:-1] + bnd[1:])
    expect = (mid[np.maximum(layer, 0)] - field.camera.C[2]) / c
    got = result.representative_depth(field.camera)
    seen = layer >= 0
    assert got.dtype == np.float32
    np.testing.assert_allclose(got[seen], expect[seen], rtol=2**-23)  # float32 output
    assert np.all(np.isinf(got[~seen]))
