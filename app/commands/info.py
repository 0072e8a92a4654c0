"""``rif info FIELD [--verify]``: what a field file holds.

The header and the file's structure are checked (every chunk's offset and leader
against the file size: a truncated file says so). ``--verify`` also reads and
validates every sample (decompression, NaN/Inf, depth, mask): a full read.
"""

from __future__ import annotations

import os

from rif.io.fieldfile import read_field, read_header

from ._common import add_json, emit


def register(subparsers) -> None:
    p = subparsers.add_parser("info", help="describe a field file", description=__doc__)
    p.add_argument("field", help="a field file (.exr) written by `rif synth`")
    p.add_argument("--verify", action="store_true",
                   help="read and validate every sample too (as relight would), not only the header")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    info, _ = read_header(args.field)
    if args.verify:
        read_field(args.field)  # every problem is one line and exit 2
    g, cam = info["grid"], info["camera"]
    figures = {
        "path": str(args.field),
        "width": cam.width, "height": cam.height,
        "channels": list(info["channels"]), "precision": info["precision"],
        "grid": {"q0": g.q0, "dq": g.dq, "nq": g.nq, "r0": g.r0, "dr": g.dr, "nr": g.nr},
        "samples": g.count,
        "light_kind": info["light_kind"],
        "camera": {"K": cam.K, "R": cam.R, "C": cam.C},
        "i_max": info["i_max"],
        "has_depth": info["has_depth"], "has_mask": info["has_mask"],
        "half_scale_log2": info["scale_log2"],
        "file_bytes": os.path.getsize(args.field),
        "sample_bytes": g.count * cam.width * cam.height * len(info["channels"])
        * (2 if info["precision"] == "half" else 4),
        "meta": info["meta"],
        "verified": bool(args.verify),
    }
    (q0, q1), (r0, r1) = g.q_range, g.r_range
    directional = info["light_kind"] == "directional"
    q, r = ("u", "v") if directional else ("q", "r")
    kind = ("directional: lights at infinity, (u, v) = (w_x/-w_z, w_y/-w_z), unit irradiance"
            if directional else "point: unit point lights on the qr plane z = 0")
    text = "\n".join([
        f"field       {args.field}",
        f"image       {cam.width}x{cam.height}, channels {','.join(info['channels'])}, {info['precision']}",
        f"lights      {kind}",
        f"light grid  {g.nq}x{g.nr} = {g.count} samples; {q} {q0:g}..{q1:g} step {g.dq:g}; "
        f"{r} {r0:g}..{r1:g} step {g.dr:g}",
        f"camera      C = {cam.C.tolist()}, fx = {cam.K[0, 0]:.4g}, fy = {cam.K[1, 1]:.4g}, "
        f"cx = {cam.K[0, 2]:.4g}, cy = {cam.K[1, 2]:.4g}",
        f"I_max       {info['i_max']:g}",
        f"depth       {'yes' if info['has_depth'] else 'no'}; mask {'yes' if info['has_mask'] else 'no'}",
        f"size        {figures['file_bytes']:,} bytes on disk, {figures['sample_bytes']:,} bytes of samples",
        "checked     " + ("every sample (--verify)" if args.verify
                             else "header and chunk table (--verify reads every sample)"),
    ])
    emit(args, figures, text)
    return 0
