"""OpenGL contexts: the one place in ``rif`` where they are made.

``create_context()`` makes a headless OpenGL 3.3 core context through EGL (Mesa
llvmpipe on a machine without a GPU); ``attach_context()`` wraps the context a
window (glfw) has made current. When no context can be made, ``GLUnavailable``
says in one line what is missing (the moderngl package, the EGL library, an EGL
driver, the GL version) and suggests ``--backend numpy``.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import moderngl

REQUIRED_GL = 330  # OpenGL 3.3 core: the shaders are `#version 330 core`
_FALLBACK = "or use --backend numpy"


class GLUnavailable(RuntimeError):  # noqa: N818 (the name the CLI and docs use)
    """No OpenGL 3.3 core context can be made; the message says what is missing."""


def _moderngl():
    try:
        import moderngl
    except ImportError as exc:
        raise GLUnavailable(
            f"the Python package moderngl cannot be imported ({exc}): pip install moderngl, "
            f"{_FALLBACK}"
        ) from None
    return moderngl


def _egl_library_missing(options: dict[str, Any]) -> str | None:
    """The EGL library that cannot be loaded, or None when it loads."""
    name = options.get("libegl") or ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        ctypes.CDLL(name)
    except OSError:
        return name
    return None


def _best_version(moderngl, backend: str | None, options: dict[str, Any]) -> tuple[int, str]:
    """The GL version the driver gives without a version request: ``(code, text)``,
    ``(0, "")`` when it gives none."""
    try:
        ctx = moderngl.create_standalone_context(backend=backend, **options)
    except Exception:
        return 0, ""
    try:
        return ctx.version_code, f"{ctx.info['GL_VERSION']} ({ctx.info['GL_RENDERER']})"
    finally:
        ctx.release()


def create_context(
    backend: str | None = "egl", *, require: int = REQUIRED_GL, **options: Any
) -> moderngl.Context:
    """A new standalone OpenGL context (headless with ``backend="egl"``).

    Parameters
    ----------
    backend : ``"egl"`` (headless, the default) or None for moderngl's platform default.
    require : the least OpenGL version, as ``major * 100 + minor * 10``.
    options : passed to ``moderngl.create_standalone_context`` (e.g. ``device_index``,
        ``libegl``).

    Raises
    ------
    GLUnavailable : one line naming what is missing.
    """
    moderngl = _moderngl()
    try:
        ctx = moderngl.create_standalone_context(backend=backend, require=require, **options)
    except Exception as exc:
        raise GLUnavailable(_diagnose(moderngl, backend, require, options, exc)) from None
    if ctx.version_code < require:  # a driver may hand back less than asked for
        got = ctx.info["GL_VERSION"]
        ctx.release()
        raise GLUnavailable(_version_message(require, got))
    return ctx


def attach_context(*, require: int = REQUIRED_GL) -> moderngl.Context:
    """Wrap the OpenGL context a window has made current (glfw, Qt ...).

    Raises
    ------
    GLUnavailable : no context is current, or it is older than ``require``.
    """
    moderngl = _moderngl()
    try:
        ctx = moderngl.create_context(require=require)
    except Exception as exc:
        raise GLUnavailable(
            f"no current OpenGL {_gl(require)} context to attach to ({_line(exc)}): make the "
            f"window's context current first, {_FALLBACK}"
        ) from None
    if ctx.version_code < require:
        raise GLUnavailable(_version_message(require, ctx.info["GL_VERSION"]))
    return ctx


def _diagnose(moderngl, backend, require, options, exc: Exception) -> str:
    if backend == "egl":
        missing = _egl_library_missing(options)
        if missing is not None:
            return (
                f"the EGL library {missing} cannot be loaded: install it (Debian/Ubuntu: "
                f"apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri), {_FALLBACK}"
            )
    code, got = _best_version(moderngl, backend, options)
    if 0 < code < require:
        return _version_message(require, got)
    where = "EGL" if backend == "egl" else f"the {backend or 'default'} backend"
    return (
        f"{where} cannot make an OpenGL context ({_line(exc)}): no working GL driver (for "
        f"software rendering install Mesa: apt-get install libegl-mesa0 libgl1-mesa-dri), "
        f"{_FALLBACK}"
    )


def _version_message(require: int, got: str) -> str:
    return (
        f"OpenGL {_gl(require)} core is needed but the driver gives only {got}: update the "
        f"GL driver (Mesa >= 20 gives 4.5 in software), {_FALLBACK}"
    )


def _gl(code: int) -> str:
    return f"{code // 100}.{code % 100 // 10}"


def _line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
