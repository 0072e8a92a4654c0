"""Shared fixtures.

GL: ``gl_context`` is one headless EGL context for the whole session (made by
``rif.gl.context.create_context``, the only place contexts are made); ``gl_ctx`` is
the same context for one test, checked for GL errors before and after. With no
OpenGL 3.3 context a GL test fails when ``CI=true`` (CI has Mesa) and is skipped
with the reason elsewhere.
"""

from __future__ import annotations

import os

import pytest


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
