"""The GPU path (docs/design.md §5): OpenGL 3.3 core through moderngl.

``rif.gl.context``   the only place contexts are made (headless EGL, or a window's).
``rif.gl.textures``  the field packed into 3D textures (split when too large).
``rif.gl.programs``  GLSL sources from ``shaders/``, ``#include`` and ``#define``
                     specialisation, programs cached per context.
``rif.gl.passes``    ``GLPass``: context ownership, scoped state, light batches, blending,
                     mask, readback and release, shared by every pass below.
``rif.gl.relighter`` ``GLRelighter``, the shader twin of ``rif.core.relight.NumpyRelighter``.
``rif.gl.baseline``  ``GLBaseline``: PTM/HSH fits evaluated in GLSL.
``rif.gl.capture``   ``GLCapture``: fields rendered on the GPU path.
``rif.gl.error_model`` the named terms of the GL path's error against NumPy (no GL import).

Importing ``rif.gl`` imports no GL library and creates no context: import the
submodules you need (``from rif.gl.relighter import GLRelighter``).
"""
