"""GL capture (``rif.gl.capture.synthesize_gl``) against the float64 truth.

Tolerance: the issue's bound, ``ACCURACY * I_max`` (``1e-4 I_max``), on every sample of
every preset (the stiff Lafortune k = 800 one included) and of a scene holding every
BRDF model with random parameters. What float32 gives (rif/gl/capture.py): the light
direction and ``1/d^2`` to a few roundings of ``d`` (hi + lo positions), the frame and
view to one rounding each, and a lobe of exponent ``k`` amplifies a direction error
``e`` to at most ``sqrt(k / e_nat) * e`` relative (the steepest slope of
``cos^k``): about ``17 * 3 * 2^-24 = 3e-6`` relative for ``k = 800``, i.e. some 1e-6
I_max measured; naive ``pow(x, k)`` gives 1.7e-4 I_max on stiff and fails this test.

The reference is ``rif.scenes.truth.render_grid`` in float64 (not its float32 field). Light
grids are drawn fresh per run (seed printed); the reference must not be black.
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

from rif.theory import brdf
from rif.errors import InputError
from rif.core.field import LightGrid
from rif.gl.capture import (
    ACCURACY,
    FRAGMENT,
    MODELS,
    GLCapture,
    brdf_define,
    capture_benchmark,
    capture_defines,
    material_uniforms,
    synthesize_gl,
)
from rif.resources import resource_dir
from rif.scenes.scene import Material, Scene, gbuffer, list_presets, load_scene
from rif.scenes.shapes import Sphere
from rif.scenes.truth import render_grid, suggest_i_max, surface, synthesize

from tests.helpers import fresh_rng

SIZE = (64, 48)  # small test resolution (W, H)
GRID_N = 8  # 8 x 8 lights per case: narrow lobes need many to show their worst
LIT_FRACTION = 0.3  # the reference's peak must reach this much of I_max (not a black test)
HOT_SCAN, HOT_N = 16, 6  # hot_grid: coarse scan lights a side, then 6 x 6 around its peak
SHADERS = resource_dir("shaders")


def random_grid(rng: np.random.Generator, grid: LightGrid, n: int = GRID_N) -> LightGrid:
    """``n x n`` lights over 50-95 % of ``grid``'s ranges, at a random offset."""
    axes = []
    for lo, hi in (grid.q_range, grid.r_range):
        step = float(rng.uniform(0.5, 0.95) * (hi - lo) / (n - 1))
        axes += [float(rng.uniform(lo, hi - (n - 1) * step)), step, n]
    return LightGrid(*axes)


def hot_grid(rng: np.random.Generator, scene: Scene, gbuf, n: int = HOT_N) -> LightGrid:
    """``n x n`` lights at a random fine spacing around the light of the brightest sample
    of a coarse truth scan (``HOT_SCAN`` lights a side): where narrow lobes peak."""
    g = scene.grid
    scan = LightGrid(g.q0, (g.q_range[1] - g.q0) / (HOT_SCAN - 1), HOT_SCAN,
                     g.r0, (g.r_range[1] - g.r0) / (HOT_SCAN - 1), HOT_SCAN)
    peak = truth64(scene, gbuf, scan).max(axis=(2, 3, 4))
    j, i = np.unravel_index(int(np.argmax(peak)), peak.shape)
    axes = []
    for centre, span in ((scan.q[i], scan.dq), (scan.r[j], scan.dr)):
        step = float(rng.uniform(0.1, 0.3) * span)
        axes += [float(centre - rng.uniform(0.3, 0.7) * (n - 1) * step), step, n]
    return LightGrid(*axes)


def truth64(scene: Scene, gbuf, grid: LightGrid) -> np.ndarray:
    """float64 samples ``(nr, nq, H, W, C)`` from ``rif.scenes.truth.render_grid``."""
    surf = surface(scene, gbuf)
    h, w = gbuf.shape
    out = np.zeros((grid.count, h * w, scene.channels))
    for sl, e in render_grid(scene, surf, grid.positions().reshape(-1, 3)):
        out[sl][:, surf.pixel] = e
    return out.reshape(grid.nr, grid.nq, h, w, scene.channels)


def assert_matches(case: str, scene: Scene, gbuf, got: np.ndarray, want: np.ndarray) -> None:
    """max |got - want| <= ACCURACY * I_max; the message names the worst sample."""
    tol = ACCURACY * scene.i_max
    assert got.dtype == np.float32 and got.shape == want.shape, case
    assert want.max() >= LIT_FRACTION * scene.i_max, (
        f"{case}: the reference peaks at {want.max():.3g}, under {LIT_FRACTION} I_max "
        f"({scene.i_max:g}): the test would not see the shading")
    err = np.abs(got.astype(np.float64) - want)
    j, i, v, u, c = np.unravel_index(int(np.argmax(err)), err.shape)
    material = scene.materials[gbuf.material[v, u]].brdf.spec() if gbuf.coverage[v, u] else "-"
    print(f"[{case.split()[0]}] max error {err.max() / scene.i_max:.2e} I_max "
          f"(peak {want.max() / scene.i_max:.2f} I_max)")
    assert err.max() <= tol, (
        f"{case}: max error {err.max():.3e} = {err.max() / scene.i_max:.2e} I_max > tolerance "
        f"{tol:.3e} ({ACCURACY:g} I_max) at light (i={i}, j={j}), pixel (u={u}, v={v}), "
        f"channel {c} [{material}]: GL {got[j, i, v, u, c]:.9g}, truth {want[j, i, v, u, c]:.9g}")


@pytest.mark.parametrize("preset", list_presets())
def test_preset_matches_truth(gl_ctx, preset):
    rng = fresh_rng(f"capture {preset}")
    scene = load_scene(preset).with_resolution(*SIZE)
    gbuf = gbuffer(scene)
    for grid in (random_grid(rng, scene.grid), hot_grid(rng, scene, gbuf)):
        field = synthesize_gl(scene, grid=grid, gbuf=gbuf, ctx=gl_ctx)
        assert field.grid == grid and field.camera == scene.camera
        assert field.i_max == scene.i_max
        np.testing.assert_array_equal(field.depth, gbuf.depth.astype(np.float32))
        np.testing.assert_array_equal(field.mask, gbuf.coverage)
        want = truth64(scene, gbuf, grid)
        assert_matches(f"{preset} {grid}", scene, gbuf, field.samples, want)


def random_brdf(rng: np.random.Generator, model: str) -> brdf.BRDF:
    """A random BRDF of ``model`` with a visible lobe."""
    u = rng.uniform
    if model == "lambert":
        return brdf.Lambert(u(0.05, 0.3))
    if model == "lafortune":
        # a stiff mirror-like lobe and an anisotropic one, each |C_a| = exp(+-1/k) so that
        # the peak |c|^k stays within [1/e, e] (|c| != 1 exercises the lobe's norm term)
        k1, k2 = u(200, 1000), u(5, 60)
        c1 = np.exp(u(-1, 1) / k1)
        cx, cy, cz = np.exp(u(-1, 1, 3) / k2)
        return brdf.Lafortune(((-c1, -c1, c1, k1), (-cx, -cy, cz, k2)), diffuse=u(0, 0.05))
    if model == "blinn":
        return brdf.BlinnPhong(u(0.2, 1.0), u(10, 800), diffuse=u(0, 0.05))
    if model == "ward":
        return brdf.Ward(u(0, 0.3), u(0.05, 0.3), u(0.05, 0.3), u(0.05, 0.3))
    return brdf.OrenNayar(u(0.3, 0.9), u(0, 60))


def test_every_model_in_one_scene(gl_ctx):
    """Five spheres, one per BRDF model (random parameters, RGB colours), one program."""
    rng = fresh_rng("capture models")
    base = load_scene("lambert-sphere").with_resolution(*SIZE)
    centres = [(-1.0, -0.45, 3.4), (0.0, -0.45, 3.4), (1.0, -0.45, 3.4), (-0.5, 0.5, 3.1),
               (0.5, 0.5, 3.1)]
    objects = tuple(Sphere(np.array(c), 0.45, m, np.array([1.0, rng.uniform(-1, 1), 0.0]))
                    for m, c in enumerate(centres))
    materials = tuple(Material(model, random_brdf(rng, model), rng.uniform(0.3, 1.0, 3))
                      for model in MODELS)
    scene = Scene("five-models", base.camera, base.grid, 1.0, 3, objects, materials)
    gbuf = gbuffer(scene)
    scene = replace(scene, i_max=suggest_i_max(scene, max_lights=100, gbuf=gbuf))
    assert capture_defines(material_uniforms(scene))["MATERIALS"] == len(MODELS)
    for k in range(2):
        grid = random_grid(rng, scene.grid)
        field = synthesize_gl(scene, grid=grid, gbuf=gbuf, ctx=gl_ctx)
        case = f"five-models #{k} {grid} " + "; ".join(m.brdf.spec() for m in materials)
        assert_matches(case, scene, gbuf, field.samples, truth64(scene, gbuf, grid))


def test_batches_give_the_same_samples(gl_ctx):
    """A framebuffer for 2 lights (4 draws for 7 lights, the last one short), also with
    the lights split over two light textures, reads back exactly what one draw of all 7
    gives, light by light."""
    rng = fresh_rng("capture batches")
    scene = load_scene("coin").with_resolution(*SIZE)
    gbuf = gbuffer(scene)
    grid = random_grid(rng, scene.grid)
    positions = grid.positions().reshape(-1, 3)[:7]
    frame_bytes = 16 * SIZE[0] * SIZE[1]  # RGB renders to RGBA32F: 16 bytes per pixel
    with GLCapture(scene, gbuf, ctx=gl_ctx) as whole, \
            GLCapture(scene, gbuf, ctx=gl_ctx, framebuffer_bytes=2 * frame_bytes) as split:
        assert whole.lights_per_batch >= 7 and split.lights_per_batch == 2
        a, b = whole.render(positions), split.render(positions)
        split._limit = 2  # light textures of 2 rows: 4 lights each, 2 of them for 7 lights
        c = split.render(positions)
    assert a.max() > 0
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    moved = synthesize(scene, grid=grid, gbuf=gbuf, progress=False).samples
    assert not np.array_equal(moved[0, 0], moved[0, 1]), "neighbouring lights give one image"


def test_only_the_scene_models_are_compiled(gl_ctx):
    for preset, used in (("lambert-sphere", {"lambert"}), ("coin", {"lambert", "lafortune"}),
                         ("stiff", {"lafortune"})):
        scene = load_scene(preset)
        uniforms = material_uniforms(scene)
        defines = capture_defines(uniforms)
        assert {m for m in MODELS if defines[brdf_define(m)]} == used, preset
        with GLCapture(scene.with_resolution(8, 6), ctx=gl_ctx) as cap:
            assert ("u_lafortune_lobe" in cap.program) == ("lafortune" in used), preset
        if "lafortune" in used:
            lobes = sum(len(m.brdf.lobes) for m in scene.materials if m.brdf.name == "lafortune")
            assert defines["LAFORTUNE_LOBES"] == lobes, preset


def test_glsl_names_and_guards_are_python_s():
    """One include per model of rif.theory.brdf with its flag; the guards hold the same values;
    capture.frag's model ids are rif.gl.capture.MODELS."""
    frag = (SHADERS / FRAGMENT).read_text()
    for index, model in enumerate(MODELS):
        name = model.replace("-", "_")
        text = (SHADERS / "include" / f"brdf_{name}.glsl").read_text()
        assert f"#define {brdf_define(model)} 1" in text, model
        assert f"float brdf_{name}(" in text, model
        assert f'#include "include/brdf_{name}.glsl"' in frag, model
        assert re.search(rf"const int MODEL_{name.upper()} = {index};", frag), model
    guards = (("WARD_Z_MIN", "brdf_ward.glsl"), ("ON_COS_MIN", "brdf_oren_nayar.glsl"))
    for const, include in guards:
        text = (SHADERS / "include" / include).read_text()
        m = re.search(rf"const float {const} = ([0-9.eE+-]+);", text)
        assert m and float(m.group(1)) == getattr(brdf, const), const
    names = {b.name for b in (brdf.Lambert(), brdf.GLOSSY, brdf.BlinnPhong(1, 2),
                              brdf.Ward(0, 1, 0.1, 0.1), brdf.OrenNayar(0.5, 20))}
    assert names == set(MODELS)


def test_refusals(gl_ctx):
    scene = load_scene("lambert-sphere").with_resolution(8, 6)
    with pytest.raises(InputError, match="shadows"):
        synthesize_gl(replace(scene, shadows=True), ctx=gl_ctx)
    limit = int(gl_ctx.info["GL_MAX_TEXTURE_SIZE"])
    wide = scene.with_resolution(limit + 1, 1)
    with pytest.raises(InputError, match="largest framebuffer"):
        GLCapture(wide, gbuffer(wide), ctx=gl_ctx)


def test_benchmark_reports_both_paths(gl_ctx):
    figures = capture_benchmark("lambert-sphere", lights=4, resolution=(32, 24), repeats=1,
                                ctx=gl_ctx)
    assert figures["lights"] == 4 and (figures["width"], figures["height"]) == (32, 24)
    for key in ("gl_seconds", "numpy_seconds", "gl_samples_per_second",
                "numpy_samples_per_second", "speedup"):
        assert figures[key] > 0, key
    assert figures["max_error_over_i_max"] <= ACCURACY


def test_synth_cli_gl_backend(gl_ctx, tmp_path):
    """`rif synth --backend gl` writes the field the NumPy backend writes, within the bound."""
    from app.cli import main
    from rif.io.fieldfile import read_field

    paths = {b: tmp_path / f"{b}.exr" for b in ("gl", "numpy")}
    for backend, path in paths.items():
        argv = ["synth", "glossy-blob", "-o", str(path), "--backend", backend,
                "--resolution", "32x24", "--spacing", "2.0"]
        assert main(argv) == 0, backend
    gl, ref = read_field(paths["gl"]), read_field(paths["numpy"])
    assert gl.grid == ref.grid and gl.samples.shape == ref.samples.shape
    assert ref.samples.max() > 0
    err = np.max(np.abs(gl.samples.astype(np.float64) - ref.samples))
    assert err <= ACCURACY * ref.i_max, f"CLI gl vs numpy: {err:.3e} > {ACCURACY * ref.i_max:.3e}"
