"""The optional extras: what each needs, and one clear error when it is missing.

``pip install rif`` gives the library and every headless command; the interactive
viewer needs ``rif[viewer]`` (glfw, imgui-bundle), the PNG plots of ``rif demo``,
``rif experiment`` and ``rif bench report`` need ``rif[bench]`` (matplotlib), and
``rif relight --animation`` needs ``rif[video]`` (imageio, imageio-ffmpeg).
"""

from __future__ import annotations

import importlib.util

EXTRAS = {"viewer": ("glfw", "imgui_bundle"), "bench": ("matplotlib",),
          "video": ("imageio", "imageio_ffmpeg")}


class ExtraMissing(RuntimeError):  # noqa: N818 (reads as the condition it reports)
    """An optional extra that is not installed; the message says how to install it."""


def require(extra: str, what: str) -> None:
    """Raise :class:`ExtraMissing` unless every module of ``extra`` can be imported."""
    missing = [name for name in EXTRAS[extra] if importlib.util.find_spec(name) is None]
    if missing:
        verb = "is" if len(missing) == 1 else "are"
        raise ExtraMissing(f"{what} needs {' and '.join(missing)}, which {verb} not installed: "
                           f"pip install 'rif[{extra}]'")
