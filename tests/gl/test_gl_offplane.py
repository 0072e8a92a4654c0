"""GLRelighter against the NumPy float64 reference for off-plane point lights,
directional lights and mixed sets, with exact depth and with depth layers, on every
scene preset and on random fields with random cameras and depth; the on-plane program
and no depth upload for on-plane light sets; ``rif relight`` with both backends.

The tolerance is ``tests/offplane_tolerance.py``'s per-pixel bound (its docstring
derives it from the float32 geometry, the field's q/r differences and the on-plane
storage and filter terms); a failure names the case, the max error, the bound and the
worst pixel.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenEXR
import pytest

import rif
from app.cli import main
from rif.gl.relighter import GLRelighter
from rif.io.fieldfile import write_field
from rif.io.images import read_image
from rif.core.layers import layer_depth
from rif.core.lights import DirectionalLight, LightError, PointLight
from rif.core.relight import plane_query, relight, surface_points

from tests.helpers import fresh_rng, random_field
from tests.offplane_tolerance import check, gl_bound, preset_fields, random_offplane_lights

ROOT = Path(__file__).resolve().parents[2]
VARIANTS = ("hardware", "exact")
PRECISIONS = ("float", "half")
POLICIES = ("clamp", "zero")


def _depths(field: rif.Field):
    """The depth modes a relight can use: exact, the auto layers, 7 uniform layers."""
    return {"exact": None, "auto": layer_depth(field, "auto"), "7 layers": layer_depth(field, 7)}


def _compare(gl, field, lights, depth, variant, precision, policy, renderer, case) -> float:
    want = relight(field, lights, policy=policy, dtype=np.float64, depth=depth)
    if policy == "clamp":  # every set has a light behind the plane: it lights every pixel
        assert np.max(np.abs(want.image)) > 0, f"{case}: the reference is black"
    got = gl.relight(lights, policy=policy, depth=depth)
    bound = gl_bound(field, lights, depth, variant, precision, renderer, policy)
    return check(case, got, want, bound)


def test_offplane_gl_matches_numpy_on_every_preset(gl_ctx):
    rng = fresh_rng("gl-offplane-presets")
    renderer = gl_ctx.info["GL_RENDERER"]
    report = []
    for name, field in preset_fields():
        depths = _depths(field)
        lights = random_offplane_lights(rng, field, between=True)
        for variant in VARIANTS:
            for precision in PRECISIONS:
                with GLRelighter(field, ctx=gl_ctx, variant=variant, precision=precision) as gl:
                    worst = 0.0
                    for mode, depth in depths.items():
                        for policy in POLICIES:
                            case = f"preset {name}, {mode}, {variant} {precision} {policy}"
                            worst = max(worst, _compare(gl, field, lights, depth, variant,
                                                        precision, policy, renderer, case))
                report.append(f"{name} {variant} {precision}: {worst:.3g}")
    print("[max error / bound] " + "; ".join(report))
    print("[auto layers] " + ", ".join(f"{n}: {layer_depth(f, 'auto').count}"
                                       for n, f in preset_fields()))


def _random_camera(rng, w: int, h: int) -> rif.Camera:
    """A pinhole camera turned up to 15 degrees about each axis, off-centre, behind the
    plane, with a random principal point and focal length."""
    ax, ay, az = rng.uniform(-1, 1, 3) * math.radians(15)
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    f = rng.uniform(0.6, 1.5) * w
    K = np.array([[f, 0, rng.uniform(0.3, 0.7) * w], [0, f * rng.uniform(0.9, 1.1),
                                                        rng.uniform(0.3, 0.7) * h], [0, 0, 1]])
    C = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-1, -0.2)])
    return rif.Camera(K, rz @ ry @ rx, C, w, h)


def _random_depth_field(rng, least: int = 2, pixels: int = 3) -> tuple[rif.Field, str]:
    """A random field (``least`` to 7 samples per grid axis, ``pixels`` to 39 pixels per
    image axis) seen by a random camera, with random depth and maybe a mask."""
    c = int(rng.choice([1, 3]))
    nq, nr = (int(x) for x in rng.integers(least, 8, 2))
    w, h = (int(x) for x in rng.integers(pixels, 40, 2))
    base = random_field(rng, nq=nq, nr=nr, w=w, h=h, c=c, mask=bool(rng.random() < 0.5),
                        scale=10.0 ** rng.uniform(-2, 2))
    cam = _random_camera(rng, w, h)
    z = rng.uniform(0.5, 2.5, (h, w))  # the surface's distance to the qr plane
    depth = ((z - cam.C[2]) / cam.rays()[..., 2]).astype(np.float32)
    if base.mask is not None:
        depth[~base.mask] = np.inf
    field = rif.Field(base.samples, base.grid, cam, base.i_max, depth=depth, mask=base.mask)
    return field, f"C={c} grid {nq}x{nr} image {w}x{h}"


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("variant", VARIANTS)
def test_offplane_gl_matches_numpy_on_random_fields(gl_ctx, variant, precision):
    rng = fresh_rng(f"gl-offplane-random-{variant}-{precision}")
    renderer = gl_ctx.info["GL_RENDERER"]
    for _ in range(3):
        field, desc = _random_depth_field(rng)
        lights = random_offplane_lights(rng, field, int(rng.integers(1, 4)),
                                        int(rng.integers(0, 3)), int(rng.integers(0, 2)),
                                        between=bool(rng.random() < 0.5))
        with GLRelighter(field, ctx=gl_ctx, variant=variant, precision=precision) as gl:
            for mode, depth in _depths(field).items():
                for policy in POLICIES:
                    case = f"random {desc}, {len(lights)} lights, {mode}, {variant} {precision} " \
                           f"{policy}"
                    _compare(gl, field, lights, depth, variant, precision, policy, renderer, case)


def test_onplane_light_sets_run_the_onplane_program_and_upload_no_depth(gl_ctx):
    rng = fresh_rng("gl-offplane-no-upload")
    field, _ = _random_depth_field(rng)
    no_depth = rif.Field(field.samples, field.grid, field.camera, field.i_max, mask=field.mask)
    on = random_offplane_lights(rng, field, 0, 0, 3)
    with GLRelighter(field, ctx=gl_ctx, variant="exact") as gl, \
            GLRelighter(no_depth, ctx=gl_ctx, variant="exact") as plain:
        image = gl.relight(on).image
        assert gl.depth_bytes == 0 and gl._depth is None, "on-plane lights uploaded depth"
        assert np.array_equal(image, plain.relight(on).image), "not the unchanged program"
        off = random_offplane_lights(rng, field, 1, 1, 0)
        gl.relight(off)
        h, w, _ = field.shape
        assert gl.depth_bytes == 4 * w * h, "exact depth: one R32F texel per pixel"
        gl.relight(on)
        gl.relight(off)
        assert gl.depth_bytes == 4 * w * h, "depth is uploaded once"
        layered = layer_depth(field, 5)
        gl.relight(off, depth=layered)
        assert gl.depth_bytes == 4 * w * h + w * h + 4 * 5, "uint8 index map + float table"
    with pytest.raises(LightError, match=r"not on the qr plane.*depth"):
        with GLRelighter(no_depth, ctx=gl_ctx) as plain:
            plain.relight(off)


@pytest.mark.parametrize("variant", VARIANTS)
def test_split_field_relights_offplane_lights_like_the_whole(gl_ctx, variant, monkeypatch):
    """Pixel tiles and light chunks (rif.gl.textures) and several light batches: the
    depth textures cover the whole framebuffer and every tile reads its own pixels."""
    from rif.gl import passes as gl_passes

    rng = fresh_rng(f"gl-offplane-split-{variant}")
    field, desc = _random_depth_field(rng, least=5, pixels=9)  # over the size 8 below
    lights = random_offplane_lights(rng, field, 3, 2, 1, between=True)
    renderer = gl_ctx.info["GL_RENDERER"]
    monkeypatch.setattr(gl_passes, "LIGHT_BATCH", 2)
    with GLRelighter(field, ctx=gl_ctx, variant=variant, max_texture_size=8) as split:
        assert len({(x.plan.x0, x.plan.y0) for x in split.chunks}) > 1, "pixel tiles"
        assert len({(x.plan.i0, x.plan.j0) for x in split.chunks}) > 1, "light chunks"
        for mode, depth in (("exact", None), ("5 layers", layer_depth(field, 5))):
            _compare(split, field, lights, depth, variant, "float", "clamp", renderer,
                     f"split {desc}, {mode}, {variant}")


def test_changed_depth_or_light_changes_the_image(gl_ctx):
    rng = fresh_rng("gl-offplane-changes")
    _, field = next((n, f) for n, f in preset_fields() if n == "lambert-sphere")
    light = PointLight((0.2, -0.1, -0.9))
    renderer = gl_ctx.info["GL_RENDERER"]
    with GLRelighter(field, ctx=gl_ctx) as gl:
        base = gl.relight([light])
        tol = gl_bound(field, [light], None, "hardware", "float", renderer, "clamp").tol.max()
        nearer = np.where(np.isfinite(field.depth), field.depth * rng.uniform(0.8, 0.9), np.inf)
        assert np.max(np.abs(gl.relight([light], depth=nearer).image - base.image)) > 100 * tol
        moved = PointLight((0.2, -0.1, -0.5))
        assert np.max(np.abs(gl.relight([moved]).image - base.image)) > 100 * tol
        sun = DirectionalLight((0.1, 0.0, -1.0), 2.0)
        assert np.max(np.abs(gl.relight([sun]).image - base.image)) > 100 * tol


def test_mixed_set_in_one_pass_is_the_sum_of_its_lights(gl_ctx):
    rng = fresh_rng("gl-offplane-mixed")
    field, _ = _random_depth_field(rng)
    lights = random_offplane_lights(rng, field, 2, 2, 2, between=True)
    renderer = gl_ctx.info["GL_RENDERER"]
    with GLRelighter(field, ctx=gl_ctx, variant="exact") as gl:
        whole = gl.relight(lights)
        parts = [gl.relight([x]) for x in lights]
    total = sum(p.image.astype(np.float64) for p in parts)
    bound = gl_bound(field, lights, None, "exact", "float", renderer, "clamp")
    separate = sum(gl_bound(field, [x], None, "exact", "float", renderer, "clamp").tol
                   for x in lights)
    both = type(bound)(bound.tol + separate, bound.ambiguous)
    check("one pass vs light by light", whole, rif.Relit(total, whole.coverage), both)
    coverage = np.logical_and.reduce([p.coverage for p in parts])
    assert np.array_equal(whole.coverage | bound.ambiguous, coverage | bound.ambiguous)


def test_gl_offplane_against_ground_truth_on_lambert_sphere(gl_ctx):
    """As tests/test_layers.py's NumPy check: exact depth, light at z = -0.9."""
    from rif.scenes.scene import gbuffer, load_scene
    from rif.scenes.truth import exposure, synthesize

    scene = load_scene("lambert-sphere").with_resolution(64, 48)
    grid = rif.LightGrid.covering(scene.grid.q_range, scene.grid.r_range, 0.2)
    field = synthesize(scene, grid=grid, progress=False)
    light = PointLight((0.3, -0.2, -0.9))
    truth = exposure(scene, gbuffer(scene), [light])
    with GLRelighter(field, ctx=gl_ctx) as gl:
        got = gl.relight([light])
    want = relight(field, [light], dtype=np.float64)
    bound = gl_bound(field, [light], None, "hardware", "float", gl_ctx.info["GL_RENDERER"],
                     "clamp")
    to_grey = 255 / field.i_max
    err = np.abs(got.image - truth).max(axis=-1) * to_grey
    ref = np.abs(want.image - truth).max(axis=-1) * to_grey
    print(f"[lambert-sphere z=-0.9, GL exact depth] max {err[field.mask].max():.3f} "
          f"greylevels (NumPy {ref[field.mask].max():.3f}), p99 "
          f"{np.percentile(err[field.mask], 99):.3f}")
    assert np.all(err <= ref + bound.tol * to_grey), "GL beyond NumPy's error plus its bound"
    assert got.image.max() > 0.5 * truth.max(), "the GL image is (nearly) black"


# --------------------------------------------------------------------------- CLI


def _write_depth(path, depth: np.ndarray, channel: str) -> None:
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {channel: np.ascontiguousarray(depth, np.float32)}) as exr:
        exr.write(str(path))


def _run_json(capsys, argv) -> dict:
    capsys.readouterr()
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


# `rif relight --backend gl` makes its own EGL context; made in this process it would
# disturb the session's (releasing a second standalone context leaves GL errors on the
# first), so the GL runs go to one child process, as from a shell.
_CHILD = """
import json, sys
from app.cli import main
for argv in json.loads(sys.argv[1]):
    if main(argv) != 0:
        sys.exit(1)
"""


def _run_json_child(argvs: list[list[str]]) -> list[dict]:
    done = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(argvs)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]


# NumPy float32 arithmetic on float64 geometry, per light: the two weights rounded
# (one unit roundoff each, times the sample differences <= S), three interpolation
# steps (two roundings each), the gain-times-intensity rounding and its product, and
# the running sum: 12 unit roundoffs of S * gain * I.
NUMPY32_ULPS = 12


def _numpy32_bound(field, lights, depth) -> np.ndarray:
    top = np.abs(field.samples).max(axis=(0, 1, 4)).astype(np.float64)
    points, valid = surface_points(field, depth)
    total = np.zeros(field.shape[:2])
    for light in lights:
        gain = np.ones(total.shape)
        if light.needs_depth:
            _, gain, lit = plane_query(points, light)
            gain = np.where(valid & lit, gain, 0.0)
        total += NUMPY32_ULPS * 2.0**-24 * top * gain * float(np.max(light.intensity))
    return total


@pytest.mark.parametrize("backend", ["numpy", "gl"])
def test_cli_relights_offplane_and_directional_lights(request, tmp_path, capsys, backend):
    # the numpy backend needs no GL: only the gl run asks for the session context
    gl_ctx = request.getfixturevalue("gl_ctx") if backend == "gl" else None
    rng = fresh_rng(f"cli-relight-offplane-{backend}")
    _, field = next((n, f) for n, f in preset_fields() if n == "lambert-sphere")
    path = tmp_path / "field.exr"
    write_field(path, field)
    stored = rif.io.fieldfile.read_field(path)
    q, r, z = (float(x) for x in rng.uniform([-0.5, -0.5, -1.5], [0.5, 0.5, -0.3]))
    lights = [PointLight((q, r, z), 2.0), DirectionalLight((0.1, -0.2, -1), 0.5),
              PointLight((r, q, 0.0))]
    argv = ["relight", str(path), "--light", f"{q!r},{r!r},{z!r}:2",
            "--directional", "0.1,-0.2,-1:0.5", "--light", f"{r!r},{q!r}", "--backend", backend,
            "--json"]
    depth_file = tmp_path / "depth.exr"
    _write_depth(depth_file, stored.depth * 1.05, "Z")
    renderer = gl_ctx.info["GL_RENDERER"] if gl_ctx is not None else None
    cases = {"exact": (["--layers", "exact"], stored.depth),
             "auto": (["--layers", "auto"], layer_depth(stored, "auto")),
             "3": (["--layers", "3", "--brdf", "lambert:0.3"],
                   layer_depth(stored, 3, brdf="lambert:0.3")),
             "file": (["--depth", str(depth_file)], stored.depth * 1.05)}
    runs = [[*argv, *extra, "-o", str(tmp_path / f"relit-{mode}.exr")]
            for mode, (extra, _) in cases.items()]
    if backend == "gl":
        results = _run_json_child(runs)
    else:
        results = [_run_json(capsys, run) for run in runs]
    assert len(results) == len(cases)
    for (mode, (_, depth)), figures in zip(cases.items(), results, strict=True):
        out = tmp_path / f"relit-{mode}.exr"
        ref = tmp_path / f"ref-{mode}.exr"
        assert figures["backend"] == backend and figures["light_kinds"] == {
            "on_plane": 1, "off_plane": 1, "directional": 1}
        if mode in ("auto", "3"):
            assert figures["layers"]["layers"] == depth.count, mode
        want = relight(stored, lights, dtype=np.float64, depth=depth)
        rif.io.images.write_image(ref, want.image, stored.i_max)
        if backend == "gl":
            bound = gl_bound(stored, lights, depth, "hardware", "float", renderer, "clamp")
            tol = float(bound.tol.max())
        else:
            tol = float(_numpy32_bound(stored, lights, depth).max())
        grey = _run_json(capsys, ["compare", str(out), str(ref), "--json"])
        limit = tol * 255 / stored.i_max
        assert grey["max"] <= limit, f"{backend} {mode}: {grey['max']:.3g} > {limit:.3g} greylevels"
        image, _ = read_image(out)
        assert image.max() > 0 and np.all(np.isfinite(image))


def test_cli_depth_errors_are_one_line_and_exit_2(tmp_path, capsys):
    rng = fresh_rng("cli-relight-errors")
    field = random_field(rng, nq=2, nr=2, w=6, h=5, c=1)  # no depth
    path = tmp_path / "field.exr"
    write_field(path, field)
    out = str(tmp_path / "o.exr")
    assert main(["relight", str(path), "--light", "0,0,-0.5", "-o", out, "--backend", "numpy"]) == 2
    assert "need depth" in capsys.readouterr().err
    bad = tmp_path / "bad.exr"
    _write_depth(bad, np.ones((3, 3)), "Z")
    assert main(["relight", str(path), "--light", "0,0,-0.5", "--depth", str(bad), "-o", out]) == 2
    assert "3x3" in capsys.readouterr().err
    assert main(["relight", str(path), "--light", "0,0", "--layers", "x", "-o", out]) == 2
    assert "--layers" in capsys.readouterr().err
    # on-plane lights need no depth, whatever --layers says
    assert main(["relight", str(path), "--light", "0,0", "--layers", "auto", "-o", out,
                 "--backend", "numpy"]) == 0
