"""Shared fixtures.

GL: ``gl_context`` is one headless EGL context for the whole session (made by
``rif.gl.context.create_context``, the only place contexts are made); ``gl_ctx`` is
the same context for one test, checked for GL errors before and after. With no
OpenGL 3.3 context a GL test fails when ``CI=true`` (CI has Mesa) and is skipped
with the reason elsewhere.

``RIF_NO_GL=1`` simulates a machine without EGL: ``create_context`` raises
``GLUnavailable`` for the whole session (in this process), so only the GL
comparisons skip and every GL-free assertion still runs. Mutation testing runs
this way.
"""

from __future__ import annotations

import os

import pytest

NO_GL_ENV = "RIF_NO_GL"


def pytest_configure(config):
    """Under ``RIF_NO_GL=1``, replace ``create_context`` before any test module imports it."""
    if os.environ.get(NO_GL_ENV) != "1":
        return
    import rif.gl.context as context

    def no_context(*args, **kwargs):
        raise context.GLUnavailable(f"{NO_GL_ENV}=1 simulates a machine without EGL; or use --backend numpy")

    context.create_context = no_context


@pytest.fixture(scope="session")
def gl_context():
    """The session's headless OpenGL 3.3 core context (EGL)."""
    from rif.gl.context import GLUnavailable, create_context

    try:
        ctx = create_context()
    except GLUnavailable as exc:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"CI=true but no OpenGL context can be made: {exc}")
        pytest.skip(f"no OpenGL 3.3 context: {exc}")
    print(f"[gl] {ctx.info['GL_RENDERER']} / {ctx.info['GL_VERSION']}")
    yield ctx
    ctx.release()


@pytest.fixture
def gl_ctx(gl_context):
    """The session context for one test, made current (a CLI run that made and released
    its own context leaves none current); no GL error may be pending before or after."""
    with gl_context:  # current again, whatever another context's release left current
        error = gl_context.error
        assert error == "GL_NO_ERROR", f"{error} pending before the test (left by an earlier one)"
        yield gl_context
        error = gl_context.error
        assert error == "GL_NO_ERROR", f"the test left {error}"


@pytest.fixture(params=["numpy", "gl"])
def gl_or_none(request):
    """Runs a test twice: ``None`` for its GL-free half (the NumPy assertions, which run
    without EGL), then the ``gl_ctx`` context for the GL comparisons (skipped, or failed
    under CI, where no context can be made)."""
    if request.param == "numpy":
        yield None
    else:
        yield request.getfixturevalue("gl_ctx")


def pytest_terminal_summary(terminalreporter):
    """One summary line for the fuzz cases this session ran (tests/fuzz.py)."""
    import sys

    fuzz = sys.modules.get("tests.fuzz")
    if fuzz is not None and fuzz.TOTALS["cases"]:
        t = fuzz.TOTALS
        terminalreporter.write_line(
            f"fuzz: {t['cases']} cases, {t['failures']} failures; worst peak "
            f"{t['worst_extra_bytes'] / 2**20:+.0f} MiB against the valid case (limit "
            f"{fuzz.MEMORY_MARGIN // 2**20} MiB), slowest case {t['slowest_s']:.2f} s "
            f"(timeout {fuzz.CASE_TIMEOUT:g} s)")
