"""GL contexts: import-light package, one-line diagnoses, an OpenGL 3.3 context."""

import subprocess
import sys
from pathlib import Path

import pytest

from rif.gl.context import REQUIRED_GL, GLUnavailable, create_context

ROOT = Path(__file__).resolve().parents[2]


def test_importing_rif_gl_makes_no_context_and_loads_no_gl():
    code = ("import sys, rif.gl, rif.gl.context, rif.gl.programs, rif.gl.textures, "
            "rif.gl.relighter; bad = [m for m in ('moderngl', 'glcontext') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr


def test_session_context_is_gl33_core(gl_ctx):
    assert gl_ctx.version_code >= REQUIRED_GL, gl_ctx.info["GL_VERSION"]
    assert gl_ctx.info["GL_MAX_3D_TEXTURE_SIZE"] >= 256  # the GL 3.3 minimum


def test_missing_egl_library_is_named_in_one_line(gl_ctx):
    with pytest.raises(GLUnavailable) as err:
        create_context(libegl="libEGL-not-installed.so.1")
    msg = str(err.value)
    assert "\n" not in msg
    assert "libEGL-not-installed.so.1" in msg and "--backend numpy" in msg


def test_too_old_driver_names_both_versions(gl_ctx):
    need = gl_ctx.version_code + 10  # one minor version more than this driver gives
    with pytest.raises(GLUnavailable) as err:
        create_context(require=need)
    msg = str(err.value)
    assert "\n" not in msg and "--backend numpy" in msg
    assert f"{need // 100}.{need % 100 // 10}" in msg and gl_ctx.info["GL_VERSION"] in msg


def test_unknown_backend_is_a_gl_unavailable(gl_ctx):
    with pytest.raises(GLUnavailable, match="--backend numpy"):
        create_context(backend="no-such-backend")


def test_attach_without_a_current_context_says_so(gl_ctx):
    # A fresh process: no window has made a context current.
    code = ("from rif.gl.context import GLUnavailable, attach_context\n"
            "try:\n    attach_context()\nexcept GLUnavailable as exc:\n    print(exc)\n"
            "else:\n    print('attached')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 1 and "current" in lines[0] and "--backend numpy" in lines[0], out
