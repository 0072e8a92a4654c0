"""The bound on |GL - NumPy float64| for off-plane, directional and mixed light sets.

The shader does the geometry of ``rif.core.relight.surface_points`` / ``plane_query`` in
float32; NumPy in float64 is the judge. A first-order forward error analysis, per
pixel and light, with ``u = 2^-24`` (float32 unit roundoff) and every input rounded to
float32 once (the camera, the lights, the depth):

- ray ``V = M p / |M p|``, ``M = R K^-1`` rounded, ``p = (u, v, 1)`` exact: the three
  3-term products carry ``5 u`` of ``sum |M_ij p_j|``, the norm (dot, ``sqrt``) and the
  division ``~8.5 u`` relative: ``|dV_i| <= RAY_ULPS u kappa_ray`` with
  ``kappa_ray = || |M| |p| || / || M p || >= 1``;
- depth ``a``: exact mode, one R32F rounding (``u |a|``); layers,
  ``a = (a_hat / kappa(c) - C_z) / c`` (``c = V_z``): the formula's roundings
  (``LAYER_ULPS u (|z| + |C_z|) / c``) plus ``|da/dc| |dV_z|`` with
  ``|da/dc| <= (|z| / (2 c) + |a|) / c`` (``d ln kappa / d ln c`` is in ``[0, 1/2]``);
- ``A = C + a V``: ``|dA_i| <= POINT_ULPS u (|C_i| + |a V_i|) + |a| |dV| + |V_i| |da|``;
- point light: ``g = A_z - L_z`` (``|dg| <= |dA_z| + u |L_z| + u |g|``),
  ``t = A_z / g`` (``|dt| <= (|dA_z| + t |dg|) / (g - |dg|) + DIV_ULPS u t``),
  ``q* = A + t (L - A)`` (``|dq*| <= |dA| + t (|dL| + |dA|) + |dt| |L - A|
  + 3 u (|A| + t |L - A|)``), gain ``t^2`` (``2 t |dt| + dt^2 + u t^2``);
- directional light ``w``: ``s = -A_z / w_z`` (``|ds| <= (|dA_z| + s |dw_z|) / |w_z|
  + DIV_ULPS u s``), ``q* = A + s w``, gain ``s^2``, likewise.

A query error ``dq*`` moves the grid coordinate by ``dq*_q / dq``; with the shader's own
coordinate rounding and snap (``GRID_ULPS``, as on the plane) the bilinear value moves by
at most ``D_q df_q + D_r df_r + 4 S df_q df_r``, where ``D_q``, ``D_r`` are the pixel's
largest differences between adjacent samples along q and r and ``S`` its largest
|sample|. The storage, filter and arithmetic terms of the on-plane bound
(``tests/test_gl_relight.py``) apply at q*; all of it is scaled by the gain (plus its
error times ``S``) and the light's intensity, and summed over the lights with one
rounding of the running sum per light; float32 subnormals may be flushed to zero on
the way (``FLUSH_TINY`` per step).

Where the two sides may take a different branch the bound does not hold and the pixel
is *ambiguous*: a point light whose gap ``|g|`` is within ``2 |dg|`` (the light touches
the surface: lit on one side, unlit on the other), a depth ``a`` within its error of 0,
and, under the ``zero`` policy, a q* within its error of the grid's edge (inside on one
side, outside on the other). Tests exclude ambiguous pixels from the bound, check they
are finite and few, and state what each side may do there.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

import rif
from rif.gl.textures import storage_exponent
from rif.core.directional import coords_direction, grid_query
from rif.core.layers import LayeredDepth
from rif.core.lights import DirectionalLight, PointLight
from rif.scenes.scene import list_presets, load_scene
from rif.scenes.truth import synthesize

from rif.gl.error_model import (
    ARITH_ULPS, EPS32, FLUSH_TINY, GRID_ULPS, HALF_SUBNORMAL_ROUNDING, HALF_UNIT_ROUNDOFF,
    filter_weight_error,
)

RAY_ULPS = 16  # 5 (rounded M, 3-term products) + 8.5 (norm, sqrt, division), rounded up
EXACT_DEPTH_ULPS = 1  # the R32F depth texture rounds a once
LAYER_ULPS = 16  # a_hat (1), kappa: 2 products, a sum, a division, sqrt (~8), /kappa, -C_z, /c
POINT_ULPS = 3  # A = C + a V: C rounded, the product, the sum
DIV_ULPS = 3  # GLSL division: 2.5 ulp
# FLUSH_TINY (rif.gl.error_model): GPUs (llvmpipe too) may flush float32 subnormals to
# zero: a stored sample or an interpolation step (3 of them) below 2^-126, then the
# product with gain * intensity and the running sum, each lose at most this.


@dataclass(frozen=True)
class Bound:
    """``tol`` float64 ``(H, W)``: the bound on max over channels of |GL - NumPy|;
    ``ambiguous`` bool ``(H, W)``: pixels where it does not apply (module docstring)."""

    tol: np.ndarray
    ambiguous: np.ndarray


def _pixel_terms(field: rif.Field):
    s = field.samples.astype(np.float64)
    d_q = np.abs(np.diff(s, axis=1)).max(axis=(0, 1, 4))
    d_r = np.abs(np.diff(s, axis=0)).max(axis=(0, 1, 4))
    top = np.abs(s).max(axis=(0, 1, 4))
    return d_q, d_r, top, float(s.max() - s.min())


def _ray_error(cam: rif.Camera) -> np.ndarray:
    m = cam.R @ np.linalg.inv(cam.K)
    u, v = np.meshgrid(np.arange(cam.width, dtype=float), np.arange(cam.height, dtype=float))
    p = np.stack([u, v, np.ones_like(u)], axis=-1)
    kappa = np.linalg.norm(np.abs(p) @ np.abs(m).T, axis=-1) / np.linalg.norm(p @ m.T, axis=-1)
    return RAY_ULPS * EPS32 * kappa


def _depth_error(field: rif.Field, depth, a: np.ndarray, rays: np.ndarray, dv: np.ndarray):
    if not isinstance(depth, LayeredDepth):
        return EXACT_DEPTH_ULPS * EPS32 * np.abs(a)
    c = np.abs(rays[..., 2])
    cz = abs(float(field.camera.C[2]))
    z = np.abs(field.camera.C[2] + a * rays[..., 2])
    return LAYER_ULPS * EPS32 * (z + cz) / c + (z / (2 * c) + np.abs(a)) * dv / c


def _query(light, A, dA):
    """q* (H, W, 2), gain, lit, their error bounds and the ambiguity of ``lit``."""
    if isinstance(light, DirectionalLight):
        w = np.asarray(light.direction)
        dw = EPS32 * np.abs(w)
        s = -A[..., 2] / w[2]
        ds = (dA[..., 2] + np.abs(s) * dw[2]) / abs(w[2]) + DIV_ULPS * EPS32 * np.abs(s)
        q = A[..., :2] + s[..., None] * w[:2]
        dq = (dA[..., :2] + ds[..., None] * np.abs(w[:2]) + np.abs(s)[..., None] * dw[:2]
              + 2 * EPS32 * (np.abs(A[..., :2]) + np.abs(s[..., None] * w[:2])))
        gain, dgain = s * s, 2 * np.abs(s) * ds + ds * ds + EPS32 * s * s
        return q, gain, dq, dgain, np.ones(s.shape, bool), np.zeros(s.shape, bool)
    lp = np.asarray(light.position)
    dl = EPS32 * np.abs(lp)
    gap = A[..., 2] - lp[2]
    dgap = dA[..., 2] + dl[2] + EPS32 * np.abs(gap)
    ambiguous = np.abs(gap) <= 2 * dgap
    lit = gap > 0
    safe = lit & ~ambiguous
    g = np.where(safe, gap, 1.0)
    t = np.where(safe, A[..., 2] / g, 0.0)
    dt = np.where(safe, (dA[..., 2] + t * dgap) / np.maximum(g - dgap, 1e-300), 0.0)
    dt += DIV_ULPS * EPS32 * t
    la = lp[:2] - A[..., :2]
    q = A[..., :2] + t[..., None] * la
    dq = (dA[..., :2] + t[..., None] * (dl[:2] + dA[..., :2]) + dt[..., None] * np.abs(la)
          + 3 * EPS32 * (np.abs(A[..., :2]) + t[..., None] * np.abs(la)))
    gain, dgain = t * t, 2 * t * dt + dt * dt + EPS32 * t * t
    return q, gain, dq, dgain, lit, ambiguous


def _direction_query(light, A, dA):
    """:func:`_query` on a directional field (``rif.core.directional.point_query``):
    ``al = L - A``, ``g = -al_z``, ``(u, v) = al_xy / g`` (``|duv| <= (|dal_xy| + |uv| |dg|)
    / (g - |dg|) + DIV_ULPS u |uv|``), gain ``1 / |al|^2`` (relative ``2 |dal| / |al|``
    plus the dot product's and the division's roundings); the same ambiguity of ``lit``."""
    lp = np.asarray(light.position)
    al = lp - A
    dal = EPS32 * np.abs(lp) + dA + EPS32 * np.abs(al)
    gap, dgap = -al[..., 2], dal[..., 2]
    ambiguous = np.abs(gap) <= 2 * dgap
    lit = gap > 0
    safe = lit & ~ambiguous
    g = np.where(safe, gap, 1.0)
    uv = np.where(safe[..., None], al[..., :2] / g[..., None], 0.0)
    duv = np.where(safe[..., None], (dal[..., :2] + np.abs(uv) * dgap[..., None])
                   / np.maximum(g - dgap, 1e-300)[..., None], 0.0) + DIV_ULPS * EPS32 * np.abs(uv)
    norm = np.linalg.norm(al, axis=-1)
    gain = np.where(safe, 1.0 / np.maximum(norm, 1e-300) ** 2, 0.0)
    rel = 2 * np.linalg.norm(dal, axis=-1) / np.maximum(norm, 1e-300) + (3 + DIV_ULPS) * EPS32
    return uv, gain, duv, gain * rel, lit, ambiguous


def _clamped_gain(g, light, A, dA, qr, dq, gain, dgain):
    """Under clamp, outside the grid the gain is ``|A q_c|^2 / |A L|^2`` (or ``|A q_c|^2``)
    from the clamped point (rif.core.relight.clamped_gain); clamping is 1-Lipschitz, so q_c's
    error is at most q*'s, and each squared distance carries 2 |x| |dx| + a few ulps."""
    (qa, qb), (ra, rb) = g.q_range, g.r_range
    qc = np.stack([np.clip(np.nan_to_num(qr[..., 0]), qa, qb),
                   np.clip(np.nan_to_num(qr[..., 1]), ra, rb)], -1)
    outside = np.any(qc != np.nan_to_num(qr), axis=-1)
    aq = np.sqrt(np.sum((qc - A[..., :2]) ** 2, -1) + A[..., 2] ** 2)
    daq = np.linalg.norm(dA, axis=-1) + np.linalg.norm(np.minimum(dq, 1e300), axis=-1)
    rel = 2 * daq / np.maximum(aq, 1e-300) + 8 * EPS32
    # A light touching the surface has a (physically) unbounded gain: inf is its bound.
    with np.errstate(over="ignore"):
        if isinstance(light, DirectionalLight):
            cg = aq * aq
        else:
            al = np.linalg.norm(np.asarray(light.position) - A, axis=-1)
            cg = (aq / np.maximum(al, 1e-300)) ** 2
            dal = np.linalg.norm(dA, axis=-1) + EPS32 * np.abs(light.position).max()
            rel = rel + 2 * dal / np.maximum(al, 1e-300)
        return np.where(outside, cg, gain), np.where(outside, cg * rel, dgain)


def _onplane_error(field, q, r, d_q, d_r, top, spread, variant, precision, renderer):
    """The on-plane bound at a query (q, r): grid coordinate error (in cells), and the
    storage / filter / arithmetic error."""
    g = field.grid
    fq = GRID_ULPS * EPS32 * (np.abs(q) + abs(g.q0)) / g.dq
    fr = GRID_ULPS * EPS32 * (np.abs(r) + abs(g.r0)) / g.dr
    err = ARITH_ULPS * EPS32 * top
    if variant == "hardware":
        h, w, _ = field.shape
        err = err + spread * filter_weight_error(renderer, w, h, g.count)
    if precision == "half":
        scale = 2.0 ** -storage_exponent(field.samples, "half")
        err = err + top * HALF_UNIT_ROUNDOFF + HALF_SUBNORMAL_ROUNDING * scale
    return fq, fr, err


def gl_bound(field: rif.Field, lights, depth, variant: str, precision: str, renderer: str,
             policy: str) -> Bound:
    """The per-pixel bound on |GL - NumPy float64| (module docstring).

    ``depth``: the depth both sides relight from (an array, a ``LayeredDepth``, or None
    for the field's own)."""
    d_q, d_r, top, spread = _pixel_terms(field)
    g = field.grid
    shape = field.shape[:2]
    tol = np.zeros(shape)
    ambiguous = np.zeros(shape, bool)
    powers = np.zeros(shape)
    kind = field.light_kind
    need = [x for x in lights if grid_query(x, kind) is None]
    if need:
        a = np.asarray(field.depth if depth is None else depth, np.float64)
        valid = np.isfinite(a) & (a > 0)
        if field.mask is not None:
            valid &= field.mask
        a = np.where(valid, a, 0.0)
        rays = field.camera.rays()
        dv = _ray_error(field.camera)
        da = _depth_error(field, depth, a, rays, dv)
        ambiguous |= valid & (a <= da)
        C = field.camera.C
        A = C + a[..., None] * rays
        dA = (POINT_ULPS * EPS32 * (np.abs(C) + np.abs(a[..., None] * rays))
              + (np.abs(a) * dv)[..., None] + np.abs(rays) * da[..., None])
    for light in lights:
        power = float(np.max(light.intensity))
        where = grid_query(light, kind)
        if where is not None:  # read at its own grid point, rounded to float32 once
            q = np.full(shape, where[0])
            r = np.full(shape, where[1])
            dq = np.zeros((*shape, 2))
            gain, dgain, usable = np.ones(shape), np.zeros(shape), np.ones(shape, bool)
        else:
            query = _direction_query if kind == "directional" else _query
            qr, gain, dq, dgain, lit, amb = query(light, A, dA)
            q, r = qr[..., 0], qr[..., 1]
            ambiguous |= valid & amb
            usable = valid & lit
            if policy == "clamp" and kind == "point":  # directional: the gain stays
                gain, dgain = _clamped_gain(g, light, A, dA, qr, dq, gain, dgain)
        fq, fr, err = _onplane_error(field, q, r, d_q, d_r, top, spread, variant, precision,
                                     renderer)
        fq = fq + dq[..., 0] / g.dq
        fr = fr + dq[..., 1] / g.dr
        if policy == "zero":
            fi, fj = g.index(q, r)
            near = lambda f, n, df: (np.abs(f) <= df) | (np.abs(f - (n - 1)) <= df)  # noqa: E731
            ambiguous |= usable & (near(fi, g.nq, fq) | near(fj, g.nr, fr))
        value = d_q * fq + d_r * fr + 4 * top * fq * fr + err + 4 * FLUSH_TINY
        per_light = (gain + dgain) * value + dgain * top
        tol += np.where(usable, power * per_light + 2 * FLUSH_TINY, 0.0)
        powers += np.where(usable, power * (gain + dgain), 0.0)
    tol += len(lights) * EPS32 * powers * top
    return Bound(tol, ambiguous)


# Ambiguous pixels expected: q* within ~1e-5 cells of an edge, a gap within ~1e-6 of 0,
# each ~1e-5 likely per pixel and light -- except that a light close to the plane gathers
# every pixel's q* near its own (q, r), so on a planar preset a band of pixels can sit
# within rounding of a grid edge under the zero policy (44 and 48 of 3072 seen on
# fig4-plane-small and steel-plate). More than this many means a broken bound.
MAX_AMBIGUOUS_FRACTION, MAX_AMBIGUOUS_PIXELS = 0.05, 3


def check(case: str, got: rif.Relit, want: rif.Relit, bound: Bound) -> float:
    """Assert the GL image within the bound of the reference off the ambiguous pixels,
    the same coverage there, finite everywhere; returns the max error / bound ratio."""
    assert np.all(np.isfinite(got.image)), f"{case}: GL image has NaN or inf"
    ref = want.image.astype(np.float64)
    err = np.abs(got.image - ref).max(axis=-1)
    ok = ~bound.ambiguous
    count = int(bound.ambiguous.sum())
    assert count <= max(MAX_AMBIGUOUS_PIXELS, MAX_AMBIGUOUS_FRACTION * bound.ambiguous.size), (
        f"{case}: {count} of {bound.ambiguous.size} pixels are ambiguous")
    ratio = np.divide(err, bound.tol, out=np.zeros_like(err), where=ok & (bound.tol > 0))
    ratio[ok & (bound.tol == 0) & (err > 0)] = np.inf
    worst = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    assert ratio.max() <= 1.0, (
        f"{case}: max error {err[worst]:.4g} > tolerance {bound.tol[worst]:.4g} at pixel "
        f"(v, u) = {worst}: GL {got.image[worst]} vs NumPy {ref[worst]}")
    diff = (got.coverage != want.coverage) & ok
    assert not diff.any(), (
        f"{case}: coverage differs at {int(diff.sum())} pixels, first (v, u) = "
        f"{tuple(int(x) for x in np.argwhere(diff)[0])}")
    return float(ratio.max())


@functools.cache
def preset_fields() -> tuple[tuple[str, rif.Field], ...]:
    """Every preset at 64x48 with a 6x6 light grid over its own grid's range (computed
    once per session)."""
    out = []
    for name in list_presets():
        scene = load_scene(name).with_resolution(64, 48)
        g = scene.grid
        grid = rif.LightGrid.covering(g.q_range, g.r_range, (g.q_range[1] - g.q_range[0]) / 5)
        out.append((name, synthesize(scene, grid=grid, progress=False)))
    return tuple(out)


@functools.cache
def directional_preset_fields() -> tuple[tuple[str, rif.Field], ...]:
    """Every preset at 64x48 as a directional field with a 6x6 (u, v) grid over the
    directions of its own grid's lights (computed once per session)."""
    from rif.scenes.scene import gbuffer
    from rif.scenes.truth import directional_defaults

    out = []
    for name in list_presets():
        scene = load_scene(name).with_resolution(64, 48)
        gbuf = gbuffer(scene)
        u_range, v_range = directional_defaults(scene, gbuf)
        grid = rif.LightGrid.covering(u_range, v_range, (u_range[1] - u_range[0]) / 5)
        out.append((name, synthesize(scene, grid=grid, gbuf=gbuf, progress=False,
                                     light_kind="directional")))
    return tuple(out)


def random_directional_field_lights(rng: np.random.Generator, field: rif.Field,
                                    between: bool = False):
    """Lights for a directional field: two directional lights over its (u, v) grid and a
    little beyond (no depth), two point lights behind the plane and one on it (from
    depth), scalar or RGB; ``between`` adds one in front of the plane (it lights only
    the points beyond it)."""
    g = field.grid
    (ua, ub), (va, vb) = g.q_range, g.r_range
    pad = 0.1 * np.array([ub - ua, vb - va])
    lights = [DirectionalLight(tuple(coords_direction(rng.uniform(ua - pad[0], ub + pad[0]),
                                                      rng.uniform(va - pad[1], vb + pad[1]))),
                               _power(rng, field)) for _ in range(2)]
    return lights + random_offplane_lights(rng, field, directional=0, between=between)


def _power(rng: np.random.Generator, field: rif.Field):
    rgb = field.shape[2] == 3 and rng.random() < 0.5
    return rng.uniform(0.2, 2.0, 3) if rgb else float(rng.uniform(0.2, 2.0))


def random_offplane_lights(rng: np.random.Generator, field: rif.Field, points: int = 2,
                           directional: int = 1, on_plane: int = 1, between: bool = False):
    """Off-plane point lights behind the plane (``z`` down to ``-z_min`` of the field's
    surface), directional lights within 50 degrees of ``-z``, on-plane lights, with
    ``q, r`` over the grid (and a little beyond); scalar or (3 channels) RGB intensities.
    ``between``: one more point light in front of the plane, ``0 < z < z_max``, which
    lights only the pixels beyond it."""
    g = field.grid
    (qa, qb), (ra, rb) = g.q_range, g.r_range
    a = np.asarray(field.depth, np.float64)
    seen = np.isfinite(a) & (field.mask if field.mask is not None else True)
    z = (field.camera.C[2] + np.where(seen, a, 0) * field.camera.rays()[..., 2])[seen]
    z_min, z_max = float(z.min()), float(z.max())
    pad = 0.1 * np.array([qb - qa, rb - ra])

    def qr():
        return rng.uniform(qa - pad[0], qb + pad[0]), rng.uniform(ra - pad[1], rb + pad[1])

    def power():
        return _power(rng, field)

    lights = [PointLight((*qr(), -z_min * rng.uniform(0.05, 1.0)), power()) for _ in range(points)]
    for _ in range(directional):
        tilt, turn = rng.uniform(0, np.radians(50)), rng.uniform(0, 2 * np.pi)
        w = (np.sin(tilt) * np.cos(turn), np.sin(tilt) * np.sin(turn), -np.cos(tilt))
        lights.append(DirectionalLight(w, power()))
    lights += [PointLight((*qr(), 0.0), power()) for _ in range(on_plane)]
    if between:
        lights.append(PointLight((*qr(), rng.uniform(0.3, 0.9) * z_max), power()))
    return lights
