"""``rif view FIELD [--scene S]``: relight a field interactively by dragging lights.

A glfw window with the relit image (the GL path, the same shaders as ``rif relight``)
and an ImGui panel: lights (add, remove, position, kind, colour, intensity), a qr
map, display modes (relit, truth, error, coverage, depth), exposure, I_max, sRGB,
the error histogram against the scene's ground truth (``--scene``), fps, and the
field's spacing beside the sampling bound. Drag on the image to move the selected
light (to the point of its plane seen under the cursor), wheel or shift-drag to
move it off the plane. ``--script`` replays input, ``--screenshot-dir`` saves
frames, ``--frames`` stops after N frames: see docs/viewer.md.
"""

from __future__ import annotations

from pathlib import Path

from ._common import add_json, add_lights, emit, integer_type, lights_from


def register(subparsers) -> None:
    p = subparsers.add_parser("view", help="interactive viewer: drag lights over the relit image",
                              description=__doc__)
    p.add_argument("field", help="field file (.exr)")
    p.add_argument("--scene", help="the scene the field was synthesised from (preset or TOML): "
                                   "enables ground truth, the error map and the sampling bound")
    add_lights(p, required=False)
    p.add_argument("--script", help="JSON file of input steps to replay (docs/viewer.md)")
    p.add_argument("--screenshot-dir", help="folder for the script's screenshots and final.png")
    p.add_argument("--frames", type=integer_type(1, None), help="quit after N frames")
    p.add_argument("--width", type=integer_type(1, 16384), help="window width (window units)")
    p.add_argument("--height", type=integer_type(1, 16384), help="window height (window units)")
    p.add_argument("--backend", choices=("gl", "numpy"), default="gl",
                   help="relight with the GL shaders (default) or the NumPy reference")
    p.add_argument("--precision", choices=("half", "float"), default="half",
                   help="gl: texture storage precision (default half: 0.12 greylevel at 255, "
                        "below the 8-bit display's rounding)")
    p.add_argument("--variant", choices=("auto", "hardware", "exact"), default="auto",
                   help="gl: hardware-filtered q or texelFetch+mix; auto: exact on a software "
                        "rasteriser (llvmpipe, where it is faster), hardware on a GPU")
    p.add_argument("--no-vsync", action="store_true",
                   help="do not wait for the display's refresh (benchmarks, soak tests)")
    add_json(p)
    p.set_defaults(func=run)


def _check(args) -> None:
    from rif.errors import InputError

    if args.frames is not None and args.frames < 1:
        raise InputError(f"--frames must be >= 1, not {args.frames}")
    for name in ("width", "height"):
        value = getattr(args, name)
        if value is not None and value < 64:
            raise InputError(f"--{name} must be >= 64 window units, not {value}")
    if (args.width is None) != (args.height is None):
        raise InputError("give both --width and --height, or neither")


def _layers(field):
    """The depth layers the depth mode shows: exactly those of ``rif relight --layers auto``
    (``rif.core.layers.layer_depth``, B0/B1 of the field's scene or Lambertian, 16
    greylevels); None for a field without depth or when no table can be made (the mode
    then shows plain depth)."""
    from rif.core.layers import layer_depth
    from rif.errors import InputError

    if field.depth is None:
        return None
    try:
        return layer_depth(field, "auto")
    except (InputError, ValueError):
        return None


def run(args) -> int:
    # The viewer (glfw, imgui) is imported here only: other commands never load it.
    from app.extras import require

    require("viewer", "rif view")
    from app.viewer.loop import ViewerOptions, run_viewer
    from app.viewer.script import load_script
    from rif.io.fieldfile import read_field

    _check(args)
    steps = load_script(args.script) if args.script else None
    field = read_field(args.field)
    options = ViewerOptions(
        scene=args.scene, lights=lights_from(args), steps=steps,
        screenshot_dir=Path(args.screenshot_dir) if args.screenshot_dir else None,
        frames=args.frames, width=args.width, height=args.height, backend=args.backend,
        precision=args.precision, variant=args.variant, vsync=not args.no_vsync,
        layers=_layers(field),
    )
    summary = run_viewer(field, options)
    emit(args, summary, f"rif view: {summary['frames']} frames, {summary['fps'] or 0:.1f} fps, "
                        f"{summary['gl_errors']} GL errors")
    return 0 if summary["gl_errors"] == 0 else 1
