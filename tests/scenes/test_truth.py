"""Ground truth: the exposure formula against closed forms, linearity, limits, fields."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rif.theory.brdf import Lafortune, Lambert
from rif.core.field import Camera, LightGrid
from rif.core.lights import DirectionalLight, LightError, PointLight
from rif.scenes.scene import Material, Scene, gbuffer, load_scene
from rif.scenes.shapes import Plane, Sphere
from rif.scenes.truth import exposure, suggest_i_max, synthesize

from tests.helpers import fresh_rng

EXACT = 1e-12  # relative: the same float64 formula evaluated two ways


def _scene(objects, materials, channels=1, width=48, height=36, z0=-1.0, shadows=False) -> Scene:
    cam = Camera.looking_down_z(width, height, 50.0, z0)
    grid = LightGrid(-1.0, 0.5, 5, -0.75, 0.5, 4)
    return Scene("t", cam, grid, 1.0, channels, tuple(objects), tuple(materials), shadows)


def _lambert(rho=0.3, color=(1.0, 1.0, 1.0)) -> Material:
    return Material("lambert", Lambert(rho), np.array(color, float))


def test_lambert_plane_under_an_on_plane_light_is_the_closed_form():
    rng = fresh_rng("lambert-plane")
    zp, rho = rng.uniform(1.0, 3.0), rng.uniform(0.1, 0.3)
    light = PointLight((rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 0.0))
    sc = _scene([Plane([0, 0, zp], [0, 0, -1], 0)], [_lambert(rho)], z0=rng.uniform(-2, 0))
    g = gbuffer(sc)
    e = exposure(sc, g, [light])[..., 0]
    # E = rho cos(theta) / d^2 with cos(theta) = zp / d for the plane z = zp facing the light.
    d = np.linalg.norm(g.position - np.array(light.position), axis=-1)
    np.testing.assert_allclose(e, rho * zp / d**3, rtol=EXACT, atol=0)


def test_superposition_and_intensity_scaling_are_linear():
    rng = fresh_rng("superposition")
    sc = _scene([Sphere([0, 0, 2.5], 0.8, 0)], [Material("g", Lafortune(((-1, -1, 1, 20.0),), 0.05),
                                                         np.ones(3))])
    g = gbuffer(sc)
    lights = [PointLight((*rng.uniform(-1, 1, 2), rng.uniform(-1, 0.5))) for _ in range(3)]
    lights.append(DirectionalLight((*rng.uniform(-0.5, 0.5, 2), -1.0)))
    alone = [exposure(sc, g, [light]) for light in lights]
    together = exposure(sc, g, lights)
    np.testing.assert_allclose(together, sum(alone), rtol=EXACT, atol=1e-300)
    k = rng.uniform(0.5, 4.0)
    scaled = exposure(sc, g, [PointLight(lights[0].position, k)])
    np.testing.assert_allclose(scaled, k * alone[0], rtol=EXACT)
    assert together.max() > 0


def test_directional_light_is_the_limit_of_a_far_point_light():
    rng = fresh_rng("directional")
    sc = _scene([Sphere([0, 0, 2.5], 0.8, 0)], [_lambert()])
    g = gbuffer(sc)
    w = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), -1.0])
    w /= np.linalg.norm(w)
    ref = np.array([0.0, 0.0, 2.5])
    e_dir = exposure(sc, g, [DirectionalLight(tuple(w))])
    radius = np.linalg.norm(g.position[g.coverage] - ref, axis=1).max()
    errors = []
    for dist in (1e3, 1e5):
        far = PointLight(tuple(ref + dist * w))
        e_pt = exposure(sc, g, [far]) * dist**2
        err = np.abs(e_pt - e_dir).max() / e_dir.max()
        # First order in radius / dist: the direction changes by that angle and 1/d^2 by
        # twice that ratio; N·L and rho are 1-Lipschitz in the direction for Lambert.
        assert err <= 4 * radius / dist, (dist, err)
        errors.append(err)
    assert errors[1] < errors[0] / 50  # and it converges like 1/dist


def test_rgb_intensities_and_material_colours_multiply_per_channel():
    rng = fresh_rng("rgb")
    color = rng.uniform(0.2, 1.0, 3)
    sc = _scene([Sphere([0, 0, 2.5], 0.8, 0)], [_lambert(0.3, color)], channels=3)
    g = gbuffer(sc)
    pos = (0.3, -0.2, 0.0)
    rgb = rng.uniform(0.1, 2.0, 3)
    white = exposure(sc, g, [PointLight(pos)])
    tinted = exposure(sc, g, [PointLight(pos, rgb)])
    np.testing.assert_allclose(tinted, white * rgb, rtol=EXACT)
    grey = exposure(replace(sc, channels=1), g, [PointLight(pos)])
    np.testing.assert_allclose(white, grey * color / color.mean(), rtol=EXACT)  # Y uses the mean
    with pytest.raises(LightError, match="one channel"):
        exposure(replace(sc, channels=1), g, [PointLight(pos, rgb)])


def test_exposure_is_zero_exactly_where_the_light_is_below_the_horizon():
    rng = fresh_rng("horizon")
    c = np.array([0.0, 0.0, 2.5])
    sc = _scene([Sphere(c, 0.9, 0)], [_lambert()], width=64, height=48)
    g = gbuffer(sc)
    # At least 1 off the sphere's axis, so part of the visible cap faces away from the light
    # (about 20 of 1044 pixels at the worst: offset 1, z = -1); nearer the axis it can be 3.
    offset, angle = rng.uniform(1, 2), rng.uniform(0, 2 * np.pi)
    light = PointLight((offset * np.cos(angle), offset * np.sin(angle), rng.uniform(-1, 0)))
    e = exposure(sc, g, [light])[..., 0]
    nl = np.einsum("hwk,hwk->hw", g.normal, np.array(light.position) - g.position)
    assert np.all(e[g.coverage & (nl <= 0)] == 0) and np.all(e[g.coverage & (nl > 1e-9)] > 0)
    assert (g.coverage & (nl <= 0)).sum() > 10 and np.all(e[~g.coverage] == 0)
    # A light beyond the surface (z > plane) lights nothing on a plane facing the camera.
    plane = _scene([Plane([0, 0, 2.0], [0, 0, -1], 0)], [_lambert()])
    assert np.all(exposure(plane, gbuffer(plane), [PointLight((0.0, 0.0, 3.0))]) == 0)


def test_the_brdf_sees_the_tangent_frame():
    """Turning the tangent by 90 degrees equals swapping Cx and Cy (anisotropic Lafortune)."""
    rng = fresh_rng("tangent")
    cx, cy = -1.0, -rng.uniform(0.3, 0.7)
    a = Material("a", Lafortune(((cx, cy, 1.0, 30.0),)), np.ones(3))
    b = Material("b", Lafortune(((cy, cx, 1.0, 30.0),)), np.ones(3))
    n = [0.0, 0.0, -1.0]  # x and y stay orthogonal tangents (a tilt would skew their projections)
    along_x = _scene([Plane([0, 0, 2.0], n, 0, tangent=[1, 0, 0])], [a])
    along_y = _scene([Plane([0, 0, 2.0], n, 0, tangent=[0, 1, 0])], [b])
    light = [PointLight((rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 0.0))]
    ex = exposure(along_x, gbuffer(along_x), light)
    ey = exposure(along_y, gbuffer(along_y), light)
    # The second tangent is (0, 1, 0) projected: b = n x t flips sign of one axis, which
    # Lafortune's products lx*vx, ly*vy do not see.
    np.testing.assert_allclose(ex, ey, rtol=1e-10)
    swapped = exposure(replace(along_x, materials=(b,)), gbuffer(along_x), light)
    assert np.abs(swapped - ex).max() > 0.05 * ex.max()  # and anisotropy really matters


def test_shadows_block_only_when_the_scene_asks():
    ball = Sphere([0.0, 0.0, 1.5], 0.3, 0)
    floor = Plane([0.0, 0.0, 2.5], [0, 0, -1], 0)
    light = [PointLight((0.0, 0.0, 0.0))]
    lit = _scene([ball, floor], [_lambert()], width=40, height=30)
    dark = replace(lit, shadows=True)
    g = gbuffer(lit)
    e_lit, e_dark = exposure(lit, g, light)[..., 0], exposure(dark, g, light)[..., 0]
    on_floor = np.abs(g.position[..., 2] - 2.5) < 1e-9
    # Floor points whose segment to the light passes within the ball's radius are shadowed.
    p = g.position[on_floor]
    seg = p / np.linalg.norm(p, axis=1)[:, None]
    dist = np.linalg.norm(np.cross(seg, ball.center), axis=1)
    along = seg @ ball.center
    blocked = (dist < 0.3 - 1e-6) & (along > 0)
    clear = dist > 0.3 + 1e-6
    assert blocked.sum() > 5 and clear.sum() > 5
    assert np.all(e_dark[on_floor][blocked] == 0) and np.all(e_lit[on_floor][blocked] > 0)
    np.testing.assert_array_equal(e_dark[on_floor][clear], e_lit[on_floor][clear])
    np.testing.assert_array_equal(e_dark[~on_floor], e_lit[~on_floor])  # the ball is unshadowed


def test_synthesize_holds_every_grid_light_image():
    rng = fresh_rng("synthesize")
    sc = load_scene("glossy-blob").with_resolution(32, 24)
    sc = replace(sc, grid=LightGrid(-1.0, 0.5, 5, -1.0, 0.5, 5))
    g = gbuffer(sc)
    field = synthesize(sc, progress=False, gbuf=g)
    assert field.samples.shape == (5, 5, 24, 32, 1) and field.samples.dtype == np.float32
    assert field.meta["scene"] == "glossy-blob"
    for _ in range(4):
        i, j = rng.integers(5, size=2)
        one = exposure(sc, g, [PointLight((sc.grid.q[i], sc.grid.r[j], 0.0))])
        np.testing.assert_array_equal(field.samples[j, i], one.astype(np.float32))
    assert field.samples.max() > 0
    assert np.array_equal(field.mask, g.coverage)
    assert np.all(np.isinf(field.depth[~g.coverage]))
    np.testing.assert_array_equal(field.depth[g.coverage], g.depth[g.coverage].astype(np.float32))
    half = synthesize(sc, precision="half", progress=False, gbuf=g)
    np.testing.assert_array_equal(half.samples, field.samples.astype(np.float16).astype(np.float32))
    other = synthesize(sc, grid=LightGrid(0.0, 0.25, 3, 0.0, 0.25, 2), progress=False, gbuf=g)
    assert other.samples.shape[:2] == (2, 3)
    np.testing.assert_array_equal(other.samples[0, 2], field.samples[2, 3])  # the light (0.5, 0)


def test_the_lambert_sphere_i_max_follows_its_documented_rule():
    sc = load_scene("lambert-sphere")
    assert "99.9th percentile" in open(sc.source).read()
    assert suggest_i_max(sc) == sc.i_max
