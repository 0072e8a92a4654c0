"""``rif truth SCENE --light ... -o OUT``: the exact (float64) image of a scene.

SCENE is a preset name (see the README's presets table) or a TOML path.
"""

from __future__ import annotations

from rif.io.images import DISPLAYS, write_image

from ._common import add_json, add_lights, emit, lights_from
from .synth import add_resolution, load_with_resolution


def register(subparsers) -> None:
    p = subparsers.add_parser("truth", help="render a scene exactly under lights",
                              description=__doc__)
    p.add_argument("scene", help="preset name or scene .toml")
    add_lights(p)
    p.add_argument("-o", "--out", required=True, help="output image (.exr or .png)")
    add_resolution(p)
    p.add_argument("--display", choices=DISPLAYS, default="srgb",
                   help="PNG encoding: srgb (default, for viewing) or linear (greylevels)")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from rif.scenes.scene import gbuffer
    from rif.scenes.truth import exposure

    lights = lights_from(args)
    scene = load_with_resolution(args.scene, args.resolution)
    image = exposure(scene, gbuffer(scene), lights)
    write_image(args.out, image, scene.i_max, display=args.display)
    figures = {"out": str(args.out), "scene": scene.name, "lights": len(lights),
               "width": scene.camera.width, "height": scene.camera.height,
               "max_exposure": float(image.max()), "i_max": scene.i_max}
    emit(args, figures, f"wrote {args.out} ({scene.name}, {len(lights)} light(s))")
    return 0
