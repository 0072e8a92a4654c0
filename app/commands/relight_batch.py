"""``rif relight`` in batch, and from fitted-basis files.

``--lights FILE`` (``.lp``/``.csv``/``.json``, see ``rif.io.lightfiles``) or ``--path SPEC``
gives a list of lights; ``--out-dir DIR`` receives one image per light
(``0000.png``, ``0001.png``, ...), all rendered in one process through one relighter
(GL when available). Every light is checked before any image is written, and the images
are rendered into a temporary folder that is moved into ``DIR`` only when all are done:
``DIR`` then holds exactly N new images, or nothing new.

``--path`` light paths (a turntable-like sequence):
``orbit:N[,ELEV]`` N directional lights around the camera axis at ``ELEV`` degrees above
the horizon (default 45); ``circle:N,RADIUS[,Z]`` N point lights on a circle of
``RADIUS`` around the light grid's centre at height ``Z`` (default 0, on the qr plane).
``--animation OUT.gif|OUT.mp4`` also writes the frames as an animation (imageio:
``pip install 'rif[video]'``).

A FIELD that is a ``.ptm``, ``.rti`` or relight folder is relit from its fitted basis
(NumPy): directional lights always; point lights only when the file records its object
centre (relight folders that rif wrote).
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rif.errors import InputError

FRAME_DIGITS = 4


def add_batch_options(p) -> None:
    p.add_argument("--lights", default=None, metavar="FILE",
                   help="batch: a light file (.lp, .csv, .json), one image per light")
    p.add_argument("--path", default=None, metavar="SPEC",
                   help="batch: a light path, orbit:N[,ELEV] or circle:N,RADIUS[,Z]")
    p.add_argument("--out-dir", default=None, metavar="DIR",
                   help="batch: folder for the images (written all or nothing)")
    p.add_argument("--ext", choices=("png", "exr"), default="png", help="batch image format")
    p.add_argument("--animation", default=None, metavar="OUT.gif|OUT.mp4",
                   help="batch: also write the frames as a GIF or MP4 (imageio)")
    p.add_argument("--fps", type=float, default=12.0, help="animation frame rate (default 12)")


def wants_batch_or_fitted(args) -> bool:
    from rif.io.rtiformats import fitted_format

    return bool(args.lights or args.path or args.out_dir) or fitted_format(args.field) is not None


def light_path(spec: str, grid) -> list:
    """The lights of a ``--path`` SPEC (see the module notes); ``grid`` the field's."""
    from rif.core.lights import DirectionalLight, PointLight

    kind, _, rest = spec.partition(":")
    try:
        values = [float(x) for x in rest.split(",")] if rest else []
    except ValueError:
        raise InputError(f"--path {spec!r}: expected numbers after '{kind}:'") from None
    if kind not in ("orbit", "circle") or not values or values[0] != int(values[0]) \
            or values[0] < 1:
        raise InputError(f"--path must be orbit:N[,ELEV] or circle:N,RADIUS[,Z], not {spec!r}")
    n = int(values[0])
    angles = 2 * np.pi * np.arange(n) / n
    if kind == "orbit":
        elev = math.radians(values[1] if len(values) > 1 else 45.0)
        if not 0 < elev <= math.pi / 2:
            raise InputError(f"--path orbit elevation must be in (0, 90] degrees, not {spec!r}")
        c, s = math.cos(elev), math.sin(elev)
        return [DirectionalLight((c * math.cos(a), c * math.sin(a), -s)) for a in angles]
    if len(values) < 2:
        raise InputError(f"--path circle needs N,RADIUS, not {spec!r}")
    q0, r0 = np.mean(grid.q_range), np.mean(grid.r_range)
    z = values[2] if len(values) > 2 else 0.0
    return [PointLight((q0 + values[1] * math.cos(a), r0 + values[1] * math.sin(a), z))
            for a in angles]


class _FieldSource:
    """One relighter for every light: a field through GL (or NumPy)."""

    def __init__(self, args, lights, field, depth_for, make_relighter):
        self.field = field
        self.i_max = field.i_max
        self.depth, self.depth_figures = depth_for(args, field, lights)
        self.relighter, self.backend = make_relighter(field, args.backend, args.variant,
                                                      args.precision, args.dtype)
        self.policy = args.policy

    def __call__(self, light) -> np.ndarray:
        return self.relighter.relight([light], policy=self.policy, depth=self.depth).image


class _FittedSource:
    """A fitted basis read from a .ptm, .rti or relight folder."""

    def __init__(self, args, lights):
        from rif.core.lights import PointLight
        from rif.io.rtiformats import read_fitted

        self.file = read_fitted(args.field)
        self.i_max, self.backend = self.file.i_max, "numpy"
        self.depth_figures = {"depth": None, "layers": None, "notes": []}
        if any(isinstance(x, PointLight) for x in lights) and \
                not np.all(np.isfinite(self.file.fit.centre)):
            raise InputError(f"{args.field} records no object centre: relight it with "
                             "--directional lights (or an .lp file of directions)")

    def __call__(self, light) -> np.ndarray:
        return self.file.fit.evaluate([light])


def _lights(args, field, file_lights: list) -> list:
    """Every light the options give: ``--light``/``--directional``, then the light file's
    (read already), then ``--path``'s; ``field`` None for a fitted-basis input."""
    from ._common import lights_from

    args._lights_required = False  # the file or path may give them all
    lights = lights_from(args) + file_lights
    if args.path:
        if field is None and args.path.startswith("circle"):
            raise InputError("--path circle needs a field's light grid; use --path orbit:N "
                             "with a .ptm/.rti/relight input")
        lights += light_path(args.path, None if field is None else field.grid)
    if not lights:
        raise InputError("give --light/--directional, --lights FILE or --path SPEC")
    return lights


def _output_names(args, count: int) -> list[str]:
    if args.out_dir is None:
        if count != 1 or not args.out:
            raise InputError(f"{count} lights: give --out-dir DIR (or -o OUT for one image)")
        return []
    return [f"{i:0{FRAME_DIGITS}d}.{args.ext}" for i in range(count)]


def _move_into(tmp: Path, out_dir: Path, names: list[str]) -> None:
    if not out_dir.exists():
        os.replace(tmp, out_dir)
        return
    for name in names:
        os.replace(tmp / name, out_dir / name)


def _render_all(source, lights, names, tmp: Path, args, frames: list | None) -> list[float]:
    """Relight and write every image into ``tmp``; per-image relight seconds."""
    from rif.io.images import to_display, write_image

    from ._common import progress_enabled

    it = lights
    if progress_enabled(args):
        from tqdm import tqdm

        it = tqdm(lights, desc="relighting", unit="image", leave=False)
    times = []
    for light, name in zip(it, names, strict=True):
        t0 = time.perf_counter()
        image = source(light)
        times.append(time.perf_counter() - t0)
        write_image(tmp / name, image, source.i_max, display=args.display)
        if frames is not None:
            frames.append(to_display(image, source.i_max, args.display))
    return times


def write_animation(path: str | os.PathLike, frames: list[np.ndarray], fps: float) -> None:
    """Frames uint8 ``(H, W, C)`` as a GIF or MP4 (imageio), atomically."""
    from rif.io.atomic import atomic_path

    path = Path(path)
    if path.suffix.lower() not in (".gif", ".mp4"):
        raise InputError(f"--animation must end in .gif or .mp4, not {path.suffix!r}")
    import imageio.v3 as iio
    stack = np.stack([f if f.shape[-1] == 3 else np.repeat(f, 3, axis=-1) for f in frames])
    if path.suffix.lower() == ".mp4":  # codecs want sizes in 16-pixel blocks: pad, don't resample
        _, h, w, _ = stack.shape
        stack = np.pad(stack, ((0, 0), (0, -h % 16), (0, -w % 16), (0, 0)))
    with atomic_path(path) as tmp:
        if path.suffix.lower() == ".gif":
            iio.imwrite(tmp, stack, extension=".gif", duration=1000.0 / fps, loop=0)
        else:
            iio.imwrite(tmp, stack, extension=".mp4", fps=fps, macro_block_size=1)


def run_batch(args, depth_for, make_relighter) -> int:
    """``rif relight`` with a light file or path, or from a fitted-basis file.

    ``depth_for(args, field, lights)`` and ``make_relighter(field, backend, variant,
    precision, dtype)`` are ``rif relight``'s own (passed in: no import cycle).
    """
    from rif.io.rtiformats import fitted_format

    from ._common import emit

    fitted = fitted_format(args.field) is not None
    file_lights = []
    if args.lights:  # a bad light file fails before a large field is read
        from rif.io.lightfiles import read_lights

        file_lights = read_lights(args.lights)
    field = None
    if not fitted:
        from rif.io.fieldfile import read_field

        field = read_field(args.field)
    lights = _lights(args, field, file_lights)  # all checked before anything is written
    names = _output_names(args, len(lights))
    if args.animation:
        from app.extras import require

        if not args.animation.lower().endswith((".gif", ".mp4")):
            raise InputError(f"--animation must end in .gif or .mp4, not {args.animation!r}")
        require("video", "rif relight --animation")  # before any image is rendered
    if fitted:
        source = _FittedSource(args, lights)
    else:
        source = _FieldSource(args, lights, field, depth_for, make_relighter)
    start = time.perf_counter()
    if not names:  # one image to -o
        from rif.io.images import write_image

        t0 = time.perf_counter()
        image = source(lights[0])
        times = [time.perf_counter() - t0]
        write_image(args.out, image, source.i_max, display=args.display)
    else:
        out_dir = Path(args.out_dir)
        parent = out_dir.parent if str(out_dir.parent) else Path(".")
        if not parent.is_dir():
            raise InputError(f"--out-dir {out_dir}: folder {parent} does not exist")
        if out_dir.exists() and not out_dir.is_dir():
            raise InputError(f"--out-dir {out_dir} exists and is not a folder")
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=parent))
        frames = [] if args.animation else None
        try:
            times = _render_all(source, lights, names, tmp, args, frames)
            if frames is not None:
                write_animation(args.animation, frames, args.fps)
            _move_into(tmp, out_dir, names)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    total = time.perf_counter() - start
    relit = float(sum(times))
    figures = {"out": args.out if not names else None, "out_dir": args.out_dir,
               "files": names, "images": len(lights), "source": fitted_format(args.field)
               or "field", "backend": source.backend, "i_max": source.i_max,
               "per_image_ms": [1e3 * t for t in times], "mean_ms": 1e3 * relit / len(times),
               # the first image pays for shader compilation and texture upload
               "mean_ms_after_first": 1e3 * float(np.mean(times[1:])) if len(times) > 1 else None,
               "images_per_second": len(times) / relit if relit > 0 else None,
               "images_per_second_with_writes": len(times) / total,
               "total_seconds": total, "animation": args.animation,
               **source.depth_figures}
    if not args.json:
        for text in source.depth_figures.get("notes", []):
            print(f"rif relight: note: {text}", file=sys.stderr)
    where = args.out_dir or args.out
    emit(args, figures, f"wrote {len(lights)} image(s) to {where} ({source.backend}, "
                        f"{figures['mean_ms']:.3g} ms per image relit, "
                        f"{figures['images_per_second_with_writes']:.3g} images/s with writes)")
    return 0
