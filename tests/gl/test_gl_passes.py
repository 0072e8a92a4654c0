"""The GL pass base (rif.gl.passes) and the strict uniform setter (rif.gl.programs).

- ``set_uniform``: a name no source of the program declares is an error; a declared
  uniform the compiler dropped (a variant that does not read it) is skipped.
- ``GLPass.scope``: a relight leaves the framebuffer and the capabilities that were
  bound before it as they were (checked by a later draw whose result depends on them).
- GL availability: a shader error is a failure, never "GL unavailable".
"""

import numpy as np
import pytest

from rif.core.lights import PointLight
from rif.gl.passes import GLPass, light_bucket, light_uniforms
from rif.gl.programs import ShaderError, get_program, set_uniform
from rif.gl.relighter import GLRelighter

from tests.helpers import fresh_rng, random_field

# A draw of 0.5 blended ONE, ONE onto 0.25 gives 0.75 exactly in float32; unblended 0.5.
CLEAR, DRAWN = 0.25, 0.5

CONSTANT_FS = """#version 330 core
out vec4 f_colour;
void main() { f_colour = vec4(0.5); }
"""
FULLSCREEN_VS = """#version 330 core
void main() {
    vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
    gl_Position = vec4(p, 0.0, 1.0);
}
"""


def test_set_uniform_refuses_an_undeclared_name(gl_ctx):
    prog = get_program(gl_ctx, "fullscreen.vert", "relight.frag",
                       {"DEPTH_MODE": 0, "CHANNELS": 1, "MAX_LIGHTS": 1})
    set_uniform(prog, "u_storage_scale", 0.5)  # active: set
    assert prog["u_storage_scale"].value == pytest.approx(0.5)
    assert "u_depth_layer" not in prog  # declared under DEPTH_MODE == 1 only: dropped
    set_uniform(prog, "u_depth_layer", 2)  # declared, inactive: skipped
    with pytest.raises(ShaderError, match="u_storage_scal'"):
        set_uniform(prog, "u_storage_scal", 0.5)  # a typo is an error, not a no-op


def test_light_batches_and_uniforms():
    assert [light_bucket(n) for n in (0, 1, 2, 3, 5, 256, 300)] == [1, 1, 2, 4, 8, 256, 256]
    pos, power = light_uniforms([PointLight((0.1, 0.2, -0.3), 2.0)], 3)
    assert pos.tolist() == [[pytest.approx(0.1), pytest.approx(0.2), pytest.approx(-0.3), 1.0]]
    assert power.tolist() == [[2.0, 2.0, 2.0]]


def test_a_relight_restores_the_framebuffer_and_blending(gl_ctx):
    rng = fresh_rng("gl-pass-scope")
    field = random_field(rng, nq=3, nr=3, w=6, h=5, c=1, mask=True)
    target = gl_ctx.texture((4, 4), 4, dtype="f4")
    fbo = gl_ctx.framebuffer(color_attachments=[target])
    prog = gl_ctx.program(vertex_shader=FULLSCREEN_VS, fragment_shader=CONSTANT_FS)
    vao = gl_ctx.vertex_array(prog, [])
    try:
        for blend in (True, False):
            fbo.use()
            fbo.clear(CLEAR, CLEAR, CLEAR, CLEAR)
            (gl_ctx.enable if blend else gl_ctx.disable)(gl_ctx.BLEND)
            gl_ctx.blend_func = gl_ctx.ONE, gl_ctx.ONE
            with GLRelighter(field, ctx=gl_ctx) as gl:
                gl.render([PointLight((float(field.grid.q0), float(field.grid.r0), 0.0))])
                assert gl_ctx.fbo is fbo, "the framebuffer bound before is bound again"
            vao.render(gl_ctx.TRIANGLES, vertices=3)
            got = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32)
            want = CLEAR + DRAWN if blend else DRAWN
            assert np.all(got == want), f"blending {'on' if blend else 'off'} before: got {got[:4]}"
    finally:
        gl_ctx.disable(gl_ctx.BLEND)
        gl_ctx.detect_framebuffer(0).use()
        for obj in (vao, prog, fbo, target):
            obj.release()


def test_a_pass_releases_what_it_made(gl_ctx):
    with GLPass(gl_ctx) as p:
        p.target((3, 2), 2)
        p.mask_texture(np.ones((2, 3), bool))
        fbo = p.fbo
        with p.scope():
            pass
    assert p.fbo is None and p.ctx is gl_ctx  # a given context is not released
    with pytest.raises(Exception):  # noqa: B017 (moderngl raises its own error type)
        fbo.read()


def test_a_shader_error_is_not_gl_unavailable(monkeypatch):
    """The GPU bench reports NumPy alone when GL is unavailable, but fails on a shader
    error; the benchmark report's context likewise."""
    from app.bench import report
    from app.commands import bench
    from app.cli import main

    def broken(*_, **__):
        raise ShaderError("relight.frag failed to build: 0:1(1): error: syntax error")

    small = random_field(fresh_rng("gl-pass-bench"), nq=4, nr=4, w=8, h=6, c=1)
    monkeypatch.setattr(bench, "bench_field", lambda *_: (small, "synthetic"))
    monkeypatch.setattr(bench, "copy_bandwidth", lambda: 1e9)  # not what is tested: fast
    monkeypatch.setattr(bench, "time_gl", broken)
    assert main(["bench", "gpu", "--quick", "--field", "synthetic", "--frames", "1"]) == 1
    import rif.gl.context

    monkeypatch.setattr(rif.gl.context, "create_context", broken)
    with pytest.raises(ShaderError):
        report._gl_context(report.ReportOptions(scenes=("glossy-blob",)))
