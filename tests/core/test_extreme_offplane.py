"""Off-plane relighting at its extremes, NumPy and GL: a light touching the surface, a
query exactly at a sample and on the grid's edge, ``L_z -> 0-`` (the on-plane result) and
``L_z -> -inf`` (the directional result, intensity scaled by distance^2), depth at and
beyond the infinity depth (the layer table's end), grazing rays. Every image is finite;
GL stays within ``tests/offplane_tolerance.py``'s bound of NumPy off its ambiguous
pixels, and what either side may do on those is stated and checked. Each test runs its
NumPy assertions without GL too (``gl_or_none``); only the GL comparisons need EGL.
"""

from __future__ import annotations

import math
from contextlib import nullcontext

import numpy as np
import pytest

import rif
from rif.recover.depth import uniform_layers
from rif.gl.relighter import GLRelighter
from rif.core.layers import layer_depth, quantise
from rif.core.lights import DirectionalLight, PointLight
from rif.core.relight import plane_query, relight, surface_points

from tests.helpers import fresh_rng
from tests.offplane_tolerance import check, gl_bound, preset_fields

SNAP_REL = 1e-12  # float64 q* of a light built to hit a sample: a few roundings of O(1)
# err(h) / h against its value at h = 1e-3: the O(h) remainder is ~h / z_min = 5e-4
# relative on the sphere; margin for a bilinear cell edge crossed by some pixel's q*.
FIRST_ORDER_REL = 0.02


def _sphere() -> rif.Field:
    return next(f for n, f in preset_fields() if n == "lambert-sphere")


def _relighter(ctx, field, **options):
    """A GLRelighter on ``ctx``, or nothing (None) for a test's GL-free run."""
    return nullcontext(None) if ctx is None else GLRelighter(field, ctx=ctx, **options)


def _both(gl, field, lights, depth=None, policy="clamp", variant="hardware"):
    """NumPy float64 and GL of the same relight, with the GL bound; ``(want, None, None)``
    without GL."""
    want = relight(field, lights, policy=policy, dtype=np.float64, depth=depth)
    assert np.all(np.isfinite(want.image)), "NumPy image has NaN or inf"
    if gl is None:
        return want, None, None
    got = gl.relight(lights, policy=policy, depth=depth)
    bound = gl_bound(field, lights, depth, variant, gl.precision, gl.ctx.info["GL_RENDERER"],
                     policy)
    return want, got, bound


def _check(case, got, want, bound) -> None:
    """GL within its bound of NumPy (nothing to check without GL)."""
    if got is not None:
        check(case, got, want, bound)


def _pixel(rng, field) -> tuple[int, int]:
    covered = np.argwhere(np.isfinite(field.depth) & field.mask)
    v, u = covered[rng.integers(len(covered))]
    return int(v), int(u)


def test_light_touching_the_surface(gl_or_none):
    rng = fresh_rng("extreme-touch")
    field = _sphere()
    points, _ = surface_points(field)
    v, u = _pixel(rng, field)
    with _relighter(gl_or_none, field) as gl:
        for dz in (0.0, 1e-9, -1e-9):  # on the surface point, just behind, just in front
            light = PointLight(tuple(points[v, u] + (0, 0, dz)))
            want, got, bound = _both(gl, field, [light])
            case = f"light at pixel {(v, u)}'s surface point {dz:+g}"
            if dz >= 0:
                assert not want.coverage[v, u] and want.image[v, u].max() == 0, case
            else:
                assert want.coverage[v, u] and want.image[v, u].max() > 1e10, case
            # ambiguous: only pixels at the light's depth (P, and the pixels at P's
            # distance from the axis of the sphere seen head-on): lit on one side only,
            # with a gain up to ~1e14 where lit
            level = np.abs(points[..., 2] - light.position[2]) <= 1e-6 * points[v, u, 2]
            if gl is not None:
                assert np.all(level[bound.ambiguous]), case
            _check(case, got, want, bound)


def test_query_exactly_at_a_sample(gl_or_none):
    """For pixel P, a light on the line from A_P through sample S, beyond the plane:
    q*_P = S, so P's value is the sample times t^2, exactly (NumPy snaps to it)."""
    rng = fresh_rng("extreme-at-sample")
    field = _sphere()
    g = field.grid
    points, _ = surface_points(field)
    v, u = _pixel(rng, field)
    A = points[v, u]
    with _relighter(gl_or_none, field, variant="exact") as gl:
        for j in range(g.nr):
            for i in range(g.nq):
                s = np.array([g.q[i], g.r[j], 0.0])
                lam = rng.uniform(1.2, 3.0)
                light = PointLight(tuple(A + lam * (s - A)))
                t = A[2] / (A[2] - light.position[2])
                for policy in ("clamp", "zero"):
                    want, got, bound = _both(gl, field, [light], policy=policy, variant="exact")
                    expect = field.samples[j, i, v, u].astype(np.float64) * t * t
                    assert want.image[v, u] == pytest.approx(expect, rel=SNAP_REL, abs=0)
                    assert want.coverage[v, u], f"sample {(i, j)}: an edge sample is inside"
                    case = f"q* at sample {(i, j)}, {policy}"
                    edge = i in (0, g.nq - 1) or j in (0, g.nr - 1)
                    if gl is not None and policy == "zero" and edge and bound.ambiguous[v, u]:
                        # float32 q* may fall just outside: then P is uncovered and unlit
                        assert got.coverage[v, u] or got.image[v, u].max() == 0, case
                    _check(case, got, want, bound)


def test_query_on_the_grid_edge(gl_or_none):
    rng = fresh_rng("extreme-grid-edge")
    field = _sphere()
    g = field.grid
    points, _ = surface_points(field)
    v, u = _pixel(rng, field)
    A = points[v, u]
    (qa, qb), (ra, rb) = g.q_range, g.r_range
    edges = [(qb, rng.uniform(ra, rb)), (qa, rng.uniform(ra, rb)), (rng.uniform(qa, qb), rb),
             (rng.uniform(qa, qb), ra), (qb, rb)]
    with _relighter(gl_or_none, field) as gl:
        for q, r in edges:
            for off in (0.0, 1e-3 * g.dq):  # on the edge, and just outside it
                s = np.array([q + off * np.sign(q), r + off * np.sign(r), 0.0])
                light = PointLight(tuple(A + 1.7 * (s - A)))
                for policy in ("clamp", "zero"):
                    want, got, bound = _both(gl, field, [light], policy=policy)
                    case = f"q* {'on' if off == 0 else 'just off'} edge ({q:.3g}, {r:.3g}), {policy}"
                    if policy == "zero":
                        assert want.coverage[v, u] == (off == 0), case
                        if gl is None:
                            pass
                        elif bound.ambiguous[v, u]:
                            assert got.coverage[v, u] or got.image[v, u].max() == 0, case
                        else:
                            assert got.coverage[v, u] == want.coverage[v, u], case
                    _check(case, got, want, bound)


def _lipschitz(field, points, valid, light, q, r):
    """First-order bound on |relight(light) - relight(on-plane light at (q, r))|:
    the q* shift times the pixel's adjacent-sample differences, plus |gain - 1| times
    its largest sample."""
    s = field.samples.astype(np.float64)
    d_q = np.abs(np.diff(s, axis=1)).max(axis=(0, 1, 4))
    d_r = np.abs(np.diff(s, axis=0)).max(axis=(0, 1, 4))
    top = np.abs(s).max(axis=(0, 1, 4))
    qr, gain, _ = plane_query(points, light)
    fq = np.abs(qr[..., 0] - q) / field.grid.dq
    fr = np.abs(qr[..., 1] - r) / field.grid.dr
    return np.where(valid, d_q * fq + d_r * fr + 4 * top * fq * fr + top * np.abs(gain - 1), 0)


def test_light_approaching_the_plane_gives_the_on_plane_result(gl_or_none):
    rng = fresh_rng("extreme-lz-zero")
    field = _sphere()
    points, valid = surface_points(field)
    q, r = (float(x) for x in rng.uniform(-1, 1, 2))
    on = PointLight((q, r, 0.0))
    with _relighter(gl_or_none, field) as gl:
        want_on, got_on, bound_on = _both(gl, field, [on])
        errors = []
        steps = (1e-1, 1e-3, 1e-6, 1e-9)
        for h in steps:
            light = PointLight((q, r, -h))
            want, got, bound = _both(gl, field, [light])
            _check(f"L_z = {-h:g}", got, want, bound)
            step = _lipschitz(field, points, valid, light, q, r)
            gap = np.abs(want.image - want_on.image).max(axis=-1)
            assert np.all(gap <= step * (1 + 1e-9) + 1e-15), f"L_z = {-h:g}: beyond first order"
            if gl is not None:
                gl_gap = np.abs(got.image - got_on.image).max(axis=-1)
                assert np.all(gl_gap <= step + bound.tol + bound_on.tol), f"GL, L_z = {-h:g}"
            errors.append(gap.max())
        print("[L_z -> 0-] max |off - on| " + ", ".join(f"{e:.3g}" for e in errors))
        # first order in h: |q* - (q, r)| and |t^2 - 1| are h / (A_z + h) times O(1), so
        # err / h tends to a limit; from h = 1e-3 down it stays within FIRST_ORDER_REL
        slope = errors[1] / steps[1]
        for h, e in zip(steps[2:], errors[2:], strict=True):
            assert abs(e / h - slope) <= FIRST_ORDER_REL * slope, f"h = {h:g}: not first order"


def test_light_receding_to_infinity_gives_the_directional_result(gl_or_none):
    rng = fresh_rng("extreme-lz-inf")
    field = _sphere()
    tilt, turn = rng.uniform(0, math.radians(40)), rng.uniform(0, 2 * math.pi)
    w = np.array([math.sin(tilt) * math.cos(turn), math.sin(tilt) * math.sin(turn),
                  -math.cos(tilt)])
    power = float(rng.uniform(0.5, 2))
    sun = DirectionalLight(tuple(w), power)
    centre = np.array([0.0, 0.0, 2.5])  # the sphere's middle depth
    with _relighter(gl_or_none, field) as gl:
        want_sun, got_sun, bound_sun = _both(gl, field, [sun])
        errors = {}
        for dist in (1e2, 1e4, 1e6):
            light = PointLight(tuple(centre + dist * w), power * dist**2)
            want, got, bound = _both(gl, field, [light])
            _check(f"point light at distance {dist:g}", got, want, bound)
            errors[dist] = float(np.abs(want.image - want_sun.image).max())
            if gl is not None:
                gl_gap = np.abs(got.image - got_sun.image).max(axis=-1)
                assert np.all(gl_gap <= errors[dist] + bound.tol + bound_sun.tol), f"GL, {dist:g}"
        print("[L_z -> -inf] max |point d^2 - directional| " +
              ", ".join(f"d={d:g}: {e:.3g}" for d, e in errors.items()))
        # first order in 1/d: the direction from A to L is w + O(|A - centre| / d)
        assert 0 < errors[1e4] <= 1.1e-2 * errors[1e2]
        assert errors[1e6] <= 1.1e-2 * errors[1e4] + 1e-12 * float(want_sun.image.max())


def test_depth_at_and_beyond_the_infinity_depth(gl_or_none):
    field = _sphere()
    layered = layer_depth(field, "auto")
    assert not math.isfinite(layered.table.boundaries[-1])
    last = layered.index == layered.count - 1
    assert 0 < last.sum() < layered.valid.sum(), "the sphere straddles the infinity depth"
    far = np.where(np.isfinite(field.depth), field.depth.astype(np.float64) * 1e3, np.inf)
    z_table = uniform_layers(2.0, 2.5, 4)  # a z table ending before the sphere's back
    lights = [PointLight((0.3, -0.2, -1.0)), DirectionalLight((0.2, 0.1, -1), 0.5)]
    cases = {"auto layers": layered, "exact x1e3": far,
             "auto table, x1e3": quantise(field, layered.table, depth=far),
             "z table end": quantise(field, z_table)}
    assert np.all(cases["auto table, x1e3"].index[layered.valid] == layered.count - 1)
    with _relighter(gl_or_none, field) as gl:
        for case, depth in cases.items():
            for policy in ("clamp", "zero"):
                want, got, bound = _both(gl, field, lights, depth=depth, policy=policy)
                _check(f"{case}, {policy}", got, want, bound)
                assert want.image.max() > 0, case


def test_grazing_rays(gl_or_none):
    """A camera 84 degrees off the plane's normal (cos phi from 0.013 to 0.19): long rays,
    float32 A and q* errors ~ 1/cos phi larger, still within the bound; auto layers
    refuse with a clear message."""
    rng = fresh_rng("extreme-grazing")
    sphere = _sphere()
    tilt = math.radians(84)
    R = np.array([[1, 0, 0], [0, math.cos(tilt), math.sin(tilt)],
                  [0, -math.sin(tilt), math.cos(tilt)]]).T
    h, w = sphere.shape[:2]
    K = np.array([[4.0 * w, 0, (w - 1) / 2], [0, 4.0 * w, (h - 1) / 2], [0, 0, 1]])
    cam = rif.Camera(K, R, np.array([0.0, -2.0, -0.2]), w, h)
    c = cam.rays()[..., 2]
    assert np.all((c > 0.01) & (c < 0.2))
    z = rng.uniform(0.5, 1.5, (h, w))
    depth = ((z - cam.C[2]) / c).astype(np.float32)
    field = rif.Field(sphere.samples, sphere.grid, cam, sphere.i_max, depth=depth)
    lights = [PointLight((0.2, -1.0, -0.5)), DirectionalLight((0.0, 0.3, -1.0))]
    with _relighter(gl_or_none, field) as gl:
        for mode in ("exact", 6):
            depth_used = layer_depth(field, mode, brdf="lambert:0.25")
            for policy in ("clamp", "zero"):
                want, got, bound = _both(gl, field, lights, depth=depth_used, policy=policy)
                _check(f"grazing, {mode}, {policy}", got, want, bound)
    with pytest.raises(rif.errors.InputError, match="cos phi"):
        layer_depth(field, "auto", tolerance=1.0)
