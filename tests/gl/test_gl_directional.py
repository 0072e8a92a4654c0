"""GLRelighter against the NumPy float64 reference on directional fields: directional
lights read at their (u, v) without depth, point lights from exact depth and from depth
layers, on every scene preset and on random fields, both variants, both storage
precisions, both out-of-grid policies.

The tolerance is ``tests/offplane_tolerance.py``'s per-pixel bound (directional lights
take the on-plane terms at their float32-rounded (u, v); point lights the float32
geometry of ``(u, v) = (L - A)_xy / (A_z - L_z)`` and ``1 / |AL|^2``); a failure names
the case, the max error, the bound and the worst pixel.
"""

from __future__ import annotations

import numpy as np
import pytest

import rif
from rif.core.directional import coords_direction
from rif.core.layers import LayerModeError, layer_depth
from rif.core.lights import DirectionalLight, LightError, PointLight
from rif.core.relight import relight
from rif.gl.relighter import GLRelighter

from tests.helpers import fresh_rng, random_field
from tests.offplane_tolerance import (
    check, directional_preset_fields, gl_bound, random_directional_field_lights,
)

VARIANTS = ("hardware", "exact")
PRECISIONS = ("float", "half")
POLICIES = ("clamp", "zero")


def _compare(gl, field, lights, depth, variant, precision, policy, renderer, case,
             lit: list | None = None) -> float:
    """GL against NumPy float64 within the bound. A black reference still compares (GL must
    be black too); with ``lit`` it is recorded there, and the caller asserts that most cases
    were lit, so no run passes on black images alone (a k = 800 lobe can miss every pixel)."""
    want = relight(field, lights, policy=policy, dtype=np.float64, depth=depth)
    if lit is None:
        assert np.max(np.abs(want.image)) > 0, f"{case}: the reference is black"
    else:
        lit.append(bool(np.max(np.abs(want.image)) > 0))
    got = gl.relight(lights, policy=policy, depth=depth)
    return check(case, got, want, gl_bound(field, lights, depth, variant, precision, renderer,
                                           policy))


def test_directional_field_gl_matches_numpy_on_every_preset(gl_ctx):
    rng = fresh_rng("gl-directional-presets")
    renderer = gl_ctx.info["GL_RENDERER"]
    report, lit = [], []
    for name, field in directional_preset_fields():
        depths = {"exact": None, "7 layers": layer_depth(field, 7)}
        try:
            depths["auto"] = layer_depth(field, "auto")
        except LayerModeError as exc:  # the directional I_max may ask for too many layers
            print(f"[{name}] no auto layers: {exc}")
        lights = random_directional_field_lights(rng, field, between=True)
        for variant in VARIANTS:
            for precision in PRECISIONS:
                with GLRelighter(field, ctx=gl_ctx, variant=variant, precision=precision) as gl:
                    worst = 0.0
                    for mode, depth in depths.items():
                        for policy in POLICIES:
                            case = f"directional preset {name}, {mode}, {variant} {precision} {policy}"
                            worst = max(worst, _compare(gl, field, lights, depth, variant,
                                                        precision, policy, renderer, case, lit))
                report.append(f"{name} {variant} {precision}: {worst:.3g}")
    print("[max error / bound] " + "; ".join(report))
    assert sum(lit) >= 0.75 * len(lit), f"only {sum(lit)} of {len(lit)} references are lit"


def _directional(field: rif.Field) -> rif.Field:
    return rif.Field(field.samples, field.grid, field.camera, field.i_max, depth=field.depth,
                     mask=field.mask, light_kind="directional")


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("precision", PRECISIONS)
def test_directional_field_gl_matches_numpy_on_random_fields(gl_ctx, variant, precision):
    rng = fresh_rng(f"gl-directional-random-{variant}-{precision}")
    renderer = gl_ctx.info["GL_RENDERER"]
    for trial in range(3):
        field = _directional(random_field(rng, c=int(rng.choice([1, 3])), depth=True,
                                          mask=bool(rng.random() < 0.5)))
        lights = random_directional_field_lights(rng, field, between=bool(trial % 2))
        with GLRelighter(field, ctx=gl_ctx, variant=variant, precision=precision) as gl:
            for policy in POLICIES:
                _compare(gl, field, lights, None, variant, precision, policy, renderer,
                         f"random directional field {trial}, {variant} {precision} {policy}")


def test_directional_lights_on_a_directional_field_need_no_depth(gl_ctx):
    rng = fresh_rng("gl-directional-nodepth")
    field = _directional(random_field(rng, depth=False))
    g = field.grid
    lights = [DirectionalLight(tuple(coords_direction(rng.uniform(*g.q_range),
                                                      rng.uniform(*g.r_range))), 0.7)]
    with GLRelighter(field, ctx=gl_ctx, variant="exact") as gl:
        got = gl.relight(lights)
        assert gl.depth_bytes == 0, "a directional light on a directional field uploaded depth"
        want = relight(field, lights, dtype=np.float64)
        renderer = gl_ctx.info["GL_RENDERER"]
        check("no depth", got, want, gl_bound(field, lights, None, "exact", "float", renderer,
                                              "clamp"))
        moved = [DirectionalLight(tuple(coords_direction(g.q0 + 0.5 * g.dq, g.r0)), 0.7)]
        assert not np.array_equal(gl.relight(moved).image, got.image), "moving the light changed nothing"
        with pytest.raises(LightError, match="depth"):
            gl.relight([PointLight((0.0, 0.0, -1.0))])


def test_exact_variant_reproduces_directional_samples(gl_ctx):
    rng = fresh_rng("gl-directional-samples")
    field = _directional(random_field(rng))
    g = field.grid
    with GLRelighter(field, ctx=gl_ctx, variant="exact") as gl:
        for i, j in ((0, 0), (g.nq - 1, g.nr - 1), (1, 2)):
            w = coords_direction(g.q[i], g.r[j])
            got = gl.relight([DirectionalLight(tuple(w))]).image
            np.testing.assert_array_equal(got, field.sample(i, j), err_msg=f"sample ({i}, {j})")
