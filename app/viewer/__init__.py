"""The interactive viewer (``rif view``): glfw window, moderngl, Dear ImGui panel.

One concept per module:

``state``          what is shown: lights and display settings, changed only by named actions
``mapping``        window layout; the cursor -> qr-plane mapping of a drag
``script``         JSON input scripts (``--script``), replayed frame by frame
``input``          events -> ImGui and the viewer (drags, wheel, keys)
``window``         the glfw window, its OpenGL 3.3 core context, the ImGui context
``imgui_renderer`` ImGui draw data drawn with moderngl
``source``         the relit image as a texture (``GLRelighter``, NumPy fallback)
``display``        the image pass: relit, truth, error, coverage, depth
``reference``      ground truth, errors and the sampling bound for ``--scene``
``panel``          the ImGui control panel and qr map
``loop``           the frame loop, screenshots, ``--json`` summary (``run_viewer``)
``bench``          ``rif bench viewer`` (``run_bench``)
``xvfb``           a private X server for tests, benchmarks and screenshots
``screenshots``    ``python -m app.viewer.screenshots``: the README's pictures

Importing this package imports nothing heavy; headless commands never import it.
"""
