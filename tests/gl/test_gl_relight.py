"""GLRelighter against the NumPy reference (float64 judge), on random fields, light
sets and every scene preset, for both variants and both storage precisions.

Tolerance, per pixel, summed over the lights ``l`` with intensity ``I_l`` (max over
channels); ``S`` is the largest |sample|, ``R`` the sample range (max - min):

- weights: the shader computes ``f = (q - q0) / dq`` from float32 ``q``, ``q0``, ``dq``
  (3 roundings), a subtraction and GLSL's 2.5-ulp division: 9 unit roundoffs of
  ``(|q| + |q0|) / dq``; it also snaps ``f`` to an integer within 16 of them. A weight
  error ``dw`` moves the bilinear value by at most ``R * dw`` per axis.
- arithmetic: three ``mix`` (two roundings each along a chain of two), the
  intensity product and the storage scale: 8 unit roundoffs of ``S``; then one
  rounding of the running sum per light.
- hardware variant: normalised texture coordinates ``(c + 0.5) / N`` are rounded
  in the sum, the reciprocal, the product and the sampler's scale and offset:
  5 unit roundoffs of ``N`` texels on each axis, so the x/y weights leak up to that
  onto a neighbour and the q weight is off by it (``N`` = W, H and the depth);
  real GPUs instead round the filter weights to 8 fractional bits (2^-9 per axis).
- half storage: each stored sample is rounded to 2^-11 relative (half's unit
  roundoff) or, if subnormal after the power-of-two storage scale, by half its
  2^-24 step; the weights of one light are >= 0 and sum to 1, so at most
  ``S * 2^-11 + 2^-25 / scale``.
"""

import numpy as np
import pytest

import rif
from rif.gl import passes as gl_passes
from rif.gl.relighter import GLRelighter
from rif.gl.error_model import (
    ARITH_ULPS, EPS32, GRID_ULPS, HALF_SUBNORMAL_ROUNDING, HALF_UNIT_ROUNDOFF, filter_weight_error,
)
from rif.gl.textures import storage_exponent
from rif.core.lights import DirectionalLight, LightError, PointLight
from rif.core.relight import relight
from rif.scenes.scene import list_presets, load_scene
from rif.scenes.truth import synthesize

from tests.helpers import fresh_rng, random_field



def tolerance(field: rif.Field, lights, variant: str, precision: str, renderer: str) -> float:
    """The named bound on max |GL - NumPy float64| (module docstring)."""
    s = field.samples.astype(np.float64)
    top, spread = float(np.max(np.abs(s))), float(s.max() - s.min())
    g = field.grid
    h, w, _ = field.shape
    hardware = filter_weight_error(renderer, w, h, g.count)
    total, powers = 0.0, 0.0
    for light in lights:
        power = float(np.max(light.intensity))
        q, r = light.position[:2]
        dw = GRID_ULPS * EPS32 * ((abs(q) + abs(g.q0)) / g.dq + (abs(r) + abs(g.r0)) / g.dr)
        err = spread * dw + ARITH_ULPS * EPS32 * top
        if variant == "hardware":
            err += spread * hardware
        if precision == "half":
            scale = 2.0 ** -storage_exponent(field.samples, "half")
            err += top * HALF_UNIT_ROUNDOFF + HALF_SUBNORMAL_ROUNDING * scale
        total += power * err
        powers += power
    return total + len(lights) * EPS32 * powers * top


def assert_close(case: str, got: rif.Relit, want: rif.Relit, tol: float) -> None:
    """GL image within ``tol`` of the reference, which must not be black."""
    ref = want.image.astype(np.float64)
    assert got.image.dtype == np.float32 and got.image.shape == ref.shape, case
    assert np.max(np.abs(ref)) > 10 * tol, f"{case}: the reference is (nearly) black"
    err = np.abs(got.image - ref)
    worst = np.unravel_index(int(np.argmax(err)), err.shape)
    assert err.max() <= tol, (
        f"{case}: max error {err.max():.4g} > tolerance {tol:.4g} at pixel (v, u, c) = {worst}: "
        f"GL {got.image[worst]:.8g} vs NumPy {ref[worst]:.8g}"
    )
    assert np.array_equal(got.coverage, want.coverage), f"{case}: coverage differs"


def random_lights(rng, field: rif.Field, n: int, outside: int = 0):
    """``n`` lights inside the grid and ``outside`` well outside (by >= 5 % of a cell),
    each with a scalar or (for 3 channels) an RGB intensity."""
    g = field.grid
    (qa, qb), (ra, rb) = g.q_range, g.r_range
    lights = []
    for k in range(n + outside):
        q, r = rng.uniform(qa, qb), rng.uniform(ra, rb)
        if k >= n:  # push one or both coordinates out of the grid
            side = rng.choice([-1, 1], 2)
            gap = rng.uniform(0.05, 2.0, 2) * (g.dq, g.dr)
            axes = rng.choice([[1, 0], [0, 1], [1, 1]])
            if axes[0]:
                q = qa - gap[0] if side[0] < 0 else qb + gap[0]
            if axes[1]:
                r = ra - gap[1] if side[1] < 0 else rb + gap[1]
        rgb = field.shape[2] == 3 and rng.random() < 0.5
        power = rng.uniform(0.1, 2.0, 3) if rgb else rng.uniform(0.1, 2.0)
        lights.append(PointLight((q, r, 0.0), power))
    return lights


def _random_case(rng):
    c = int(rng.choice([1, 3]))
    nq, nr = (int(x) for x in rng.integers(2, 9, 2))
    w, h = (int(x) for x in rng.integers(1, 41, 2))
    field = random_field(rng, nq=nq, nr=nr, w=w, h=h, c=c, mask=bool(rng.random() < 0.5),
                         scale=10.0 ** rng.uniform(-3, 3))
    return field, f"C={c} grid {nq}x{nr} image {w}x{h}"


@pytest.mark.parametrize("precision", ["float", "half"])
@pytest.mark.parametrize("variant", ["hardware", "exact"])
def test_gl_matches_numpy_on_random_fields(gl_ctx, variant, precision):
    rng = fresh_rng(f"gl-vs-numpy-{variant}-{precision}")
    renderer = gl_ctx.info["GL_RENDERER"]
    for _ in range(3):
        field, desc = _random_case(rng)
        with GLRelighter(field, ctx=gl_ctx, variant=variant, precision=precision) as gl:
            for policy in ("clamp", "zero"):
                outside = int(rng.integers(0, 3))
                lights = random_lights(rng, field, int(rng.integers(1, 6)), outside)
                case = (f"{desc}, {len(lights)} lights ({outside} outside), {policy}, "
                        f"{variant} {precision}")
                want = relight(field, lights, policy=policy, dtype=np.float64)
                tol = tolerance(field, lights, variant, precision, renderer)
                assert_close(case, gl.relight(lights, policy=policy), want, tol)


def test_exact_variant_reproduces_every_sample(gl_ctx):
    rng = fresh_rng("gl-at-sample")
    field = random_field(rng, nq=5, nr=4, w=13, h=7, c=3)
    g = field.grid
    with GLRelighter(field, ctx=gl_ctx, variant="exact", precision="float") as gl:
        for j in range(g.nr):
            for i in range(g.nq):
                for policy in ("clamp", "zero"):
                    out = gl.relight([PointLight((g.q[i], g.r[j], 0.0))], policy=policy)
                    assert np.array_equal(out.image, field.sample(i, j)), (i, j, policy)
                    assert out.coverage.all(), f"sample {(i, j)} (the grid's edge) counts as inside"


def test_moved_light_changes_the_image(gl_ctx):
    rng = fresh_rng("gl-moved-light")
    field = random_field(rng, nq=6, nr=5, w=16, h=12, c=3)
    g = field.grid
    renderer = gl_ctx.info["GL_RENDERER"]
    with GLRelighter(field, ctx=gl_ctx) as gl:
        a = PointLight((rng.uniform(g.q[0], g.q[2]), rng.uniform(*g.r_range), 0.0))
        b = PointLight((a.position[0] + 2.5 * g.dq, a.position[1], 0.0))
        tol = tolerance(field, [a], "hardware", "float", renderer)
        image_a, image_b = gl.relight([a]).image, gl.relight([b]).image
        assert_close("light A", gl.relight([a]), relight(field, [a], dtype=np.float64), tol)
        assert np.max(np.abs(image_a - image_b)) > 100 * tol, "moving the light changed nothing"
        dim = PointLight(a.position, 0.5)
        np.testing.assert_allclose(gl.relight([dim]).image, 0.5 * image_a, rtol=0, atol=tol)
        assert not gl.relight([PointLight(a.position, 0.0)]).image.any()


@pytest.mark.parametrize("variant", ["hardware", "exact"])
def test_split_render_equals_unsplit(gl_ctx, variant, monkeypatch):
    rng = fresh_rng(f"gl-split-{variant}")
    field = random_field(rng, nq=5, nr=7, w=11, h=9, c=3, mask=True)
    renderer = gl_ctx.info["GL_RENDERER"]
    lights = random_lights(rng, field, 6, outside=2)
    one = lights[:1]
    with GLRelighter(field, ctx=gl_ctx, variant=variant) as whole:
        full, full_one = whole.relight(lights), whole.relight(one)
        assert len(whole.chunks) == 1
    monkeypatch.setattr(gl_passes, "LIGHT_BATCH", 4)  # and several light batches
    with GLRelighter(field, ctx=gl_ctx, variant=variant, max_texture_size=4,
                     byte_budget=3 * 3 * 4 * 12) as split:
        assert len({(c.plan.x0, c.plan.y0) for c in split.chunks}) > 1, "pixel tiles"
        assert len({(c.plan.i0, c.plan.j0) for c in split.chunks}) > 1, "light chunks"
        parts, parts_one = split.relight(lights), split.relight(one)
    want = relight(field, lights, dtype=np.float64)
    tol = tolerance(field, lights, variant, "float", renderer)
    assert_close(f"split {variant} vs NumPy", parts, want, tol)
    # The same samples and weights: only the order of the sum over lights differs.
    reorder = len(lights) * EPS32 * float(np.max(np.abs(field.samples))) * sum(
        float(np.max(x.intensity)) for x in lights)
    if variant == "exact":
        assert np.array_equal(parts_one.image, full_one.image), "one light: bit-identical"
        assert_close("split vs unsplit", parts, rif.Relit(full.image, full.coverage), 2 * reorder)
    else:
        assert_close("split vs unsplit", parts, rif.Relit(full.image, full.coverage), 2 * tol)


def test_zero_policy_coverage_matches_numpy(gl_ctx):
    rng = fresh_rng("gl-coverage")
    field = random_field(rng, nq=4, nr=3, w=10, h=8, c=1, mask=True)
    inside = random_lights(rng, field, 3)
    with GLRelighter(field, ctx=gl_ctx) as gl:
        for lights in (inside, inside + random_lights(rng, field, 0, outside=1)):
            for policy in ("clamp", "zero"):
                got = gl.relight(lights, policy=policy).coverage
                want = relight(field, lights, policy=policy).coverage
                assert np.array_equal(got, want), (len(lights), policy)
        assert np.array_equal(gl.relight(inside, policy="zero").coverage, field.mask)
        one_out = inside[:1] + random_lights(rng, field, 0, outside=1)
        assert not gl.relight(one_out, policy="zero").coverage.any()
        empty = gl.relight([])
        assert not empty.image.any() and np.array_equal(empty.coverage, field.mask)


@pytest.mark.parametrize("scale", [1e6, 1e-7])
def test_half_storage_beyond_half_range(gl_ctx, scale):
    rng = fresh_rng(f"gl-half-range-{scale:g}")
    field = random_field(rng, nq=3, nr=3, w=9, h=6, c=3, scale=scale)
    lights = random_lights(rng, field, 3)
    with GLRelighter(field, ctx=gl_ctx, precision="half") as gl:
        got = gl.relight(lights)
    assert np.all(np.isfinite(got.image))
    tol = tolerance(field, lights, "hardware", "half", gl_ctx.info["GL_RENDERER"])
    want = relight(field, lights, dtype=np.float64)
    assert_close(f"half, samples up to {scale:g}", got, want, tol)


def test_lights_and_options_it_cannot_use_are_refused(gl_ctx):
    rng = fresh_rng("gl-refuse")
    field = random_field(rng, c=1)
    with GLRelighter(field, ctx=gl_ctx) as gl:
        with pytest.raises(LightError, match="not on the qr plane"):
            gl.relight([PointLight((0.0, 0.0, -0.5))])
        with pytest.raises(LightError, match="not on the qr plane"):
            gl.relight([DirectionalLight((0.0, 0.0, -1.0))])
        with pytest.raises(LightError, match="RGB"):
            gl.relight([PointLight((0.0, 0.0, 0.0), [1.0, 2.0, 3.0])])
        with pytest.raises(ValueError, match="policy"):
            gl.relight([], policy="wrap")
    with pytest.raises(rif.errors.InputError, match="variant"):
        GLRelighter(field, ctx=gl_ctx, variant="fast")
    with pytest.raises(rif.errors.InputError, match="precision"):
        GLRelighter(field, ctx=gl_ctx, precision="double")


def test_render_draws_what_relight_reads(gl_ctx):
    rng = fresh_rng("gl-render")
    field = random_field(rng, c=3)
    lights = random_lights(rng, field, 2)
    with GLRelighter(field, ctx=gl_ctx) as gl:
        want = gl.relight(lights).image
        gl.relight([])  # clear the output
        gl.render(lights)
        h, w, _ = field.shape
        raw = np.frombuffer(gl.output_texture.read(), np.float32).reshape(h, w, 4)
    assert np.array_equal(raw[..., :3], want) and want.any()


def _preset_fields():
    """Every preset at 64x48 with a 6x6 light grid over its own grid's range."""
    for name in list_presets():
        scene = load_scene(name).with_resolution(64, 48)
        g = scene.grid
        grid = rif.LightGrid.covering(g.q_range, g.r_range, (g.q_range[1] - g.q_range[0]) / 5)
        yield name, synthesize(scene, grid=grid, progress=False)


def test_gl_matches_numpy_on_every_scene_preset(gl_ctx):
    rng = fresh_rng("gl-presets")
    renderer = gl_ctx.info["GL_RENDERER"]
    names = []
    for name, field in _preset_fields():
        names.append(name)
        lights = random_lights(rng, field, 3, outside=1)
        for variant in ("hardware", "exact"):
            for precision in ("float", "half"):
                with GLRelighter(field, ctx=gl_ctx, variant=variant, precision=precision) as gl:
                    for policy in ("clamp", "zero"):
                        want = relight(field, lights, policy=policy, dtype=np.float64)
                        tol = tolerance(field, lights, variant, precision, renderer)
                        case = f"preset {name} 64x48, {variant} {precision} {policy}"
                        assert_close(case, gl.relight(lights, policy=policy), want, tol)
    assert names, "no scene presets"


def test_relighters_sharing_a_context_keep_their_own_field(gl_ctx):
    rng = fresh_rng("gl-shared-context")
    a, b = random_field(rng, c=3), random_field(rng, c=3)  # same shape, other grid and samples
    lights_a, lights_b = random_lights(rng, a, 2), random_lights(rng, b, 2)
    renderer = gl_ctx.info["GL_RENDERER"]
    with GLRelighter(a, ctx=gl_ctx) as gl_a, GLRelighter(b, ctx=gl_ctx) as gl_b:
        for _ in range(2):  # interleaved: the shared program must not keep b's uniforms
            for gl, field, lights in ((gl_a, a, lights_a), (gl_b, b, lights_b)):
                want = relight(field, lights, dtype=np.float64)
                tol = tolerance(field, lights, "hardware", "float", renderer)
                assert_close("shared context", gl.relight(lights), want, tol)


def test_an_8bit_mask_covers_the_same_pixels_on_both_paths(gl_ctx):
    """A 0/255 uint8 mask (as a mask PNG loads) means covered where 255, on GL and NumPy."""
    rng = fresh_rng("gl-uint8-mask")
    base = random_field(rng, nq=3, nr=3, w=9, h=7, c=1, depth=True)
    covered = rng.random(base.shape[:2]) > 0.4
    field = rif.Field(base.samples, base.grid, base.camera, base.i_max, depth=base.depth,
                      mask=np.where(covered, 255, 0).astype(np.uint8))
    on_plane = random_lights(rng, field, 1)
    with GLRelighter(field, ctx=gl_ctx) as gl:
        got = gl.relight(on_plane, policy="zero")
        off = gl.relight([PointLight((0.0, 0.0, -0.3))], policy="zero")  # uses depth and the mask
    want = relight(field, on_plane, policy="zero")
    assert np.array_equal(want.coverage, covered) and np.array_equal(got.coverage, covered)
    want_off = relight(field, [PointLight((0.0, 0.0, -0.3))], policy="zero")
    assert np.array_equal(off.coverage, want_off.coverage) and not off.coverage[~covered].any()
