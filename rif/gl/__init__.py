"""The GPU path (docs/design.md §5): OpenGL 3.3 core through moderngl.

``rif.gl.context``   the only place contexts are made (headless EGL, or a window's).
``rif.gl.textures``  the field packed into 3D textures (split when too large).
``rif.gl.programs``  GLSL sources from ``shaders/``, ``#include`` and ``#define``
                     specialisation, programs cached per context.
``rif.gl.relighter`` ``GLRelighter``, the shader twin of ``rif.core.relight.NumpyRelighter``.

Importing ``rif.gl`` imports no GL library and creates no context: import the
submodules you need (``from rif.gl.relighter import GLRelighter``).
"""
