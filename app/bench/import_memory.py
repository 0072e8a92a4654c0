"""Peak memory and throughput of ``rif import`` on a large planar-grid capture.

``python -m app.bench.import_memory --width 1024 --height 768 --images 400 --folder DIR``
writes a capture of 8-bit grey or RGB PNGs (smooth random images, a regular grid of
positions in a ``.lp``) unless DIR already holds one, then runs ``rif import`` in a child
process and reports its peak resident memory (``ru_maxrss``) against the field's bytes
and against the memory of Python + rif alone (the same child importing nothing).
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def make_capture(folder: Path, width: int, height: int, images: int, channels: int) -> None:
    from PIL import Image

    folder.mkdir(parents=True, exist_ok=True)
    n = math.isqrt(images)
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:height, 0:width] / max(width, height)
    lines = [str(n * n)]
    for k in range(n * n):
        j, i = divmod(k, n)
        a, b, c = rng.uniform(2, 9, 3)
        img = 0.5 + 0.4 * np.sin(a * xx + b * yy + c)
        img = np.repeat(img[..., None], channels, axis=-1) if channels == 3 else img
        Image.fromarray(np.rint(img * 255).astype(np.uint8)).save(folder / f"img_{k:04d}.png", compress_level=1)
        lines.append(f"img_{k:04d}.png {i * 0.1:.6g} {-j * 0.1:.6g} 0")
    (folder / "lights.lp").write_text("\n".join(lines) + "\n")


def child_peak(argv: list[str]) -> tuple[float, float]:
    """Peak RSS in bytes and wall seconds of a fresh ``python -c`` child running ``argv``."""
    code = ("import sys, resource; from app.cli import main; rc = main(sys.argv[1:]); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr); sys.exit(rc)")
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"child failed: {proc.stderr.strip().splitlines()[-1]}")
    return int(proc.stderr.strip().splitlines()[-1]) * 1024.0, seconds


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--width", type=int, default=1024)
    p.add_argument("--height", type=int, default=768)
    p.add_argument("--images", type=int, default=400)
    p.add_argument("--channels", type=int, choices=(1, 3), default=1)
    p.add_argument("--folder", required=True, help="capture folder (made if it has no lights.lp)")
    args = p.parse_args(argv)
    folder = Path(args.folder)
    if not (folder / "lights.lp").is_file():
        make_capture(folder, args.width, args.height, args.images, args.channels)
    out = folder.parent / (folder.name + "-field.exr")
    base, _ = child_peak(["info", "--help"])
    peak, seconds = child_peak(["import", str(folder), "-o", str(out), "--lights", "positions",
                                "--fov", "50", "--response", "linear"])
    n = math.isqrt(args.images) ** 2
    field_bytes = n * args.width * args.height * args.channels * 4
    fig = {"images": n, "width": args.width, "height": args.height, "channels": args.channels,
           "field_bytes": field_bytes, "peak_rss": peak, "baseline_rss": base,
           "peak_over_field": peak / field_bytes, "peak_minus_baseline_over_field": (peak - base) / field_bytes,
           "seconds": seconds, "images_per_second": n / seconds, "rusage_children": resource.RUSAGE_CHILDREN}
    print(json.dumps(fig))
    out.unlink(missing_ok=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
