"""Per-tile low rank: the rows of a pixel tile as ``A @ V`` over the lights.

The active rows of a ``tile x tile`` pixel tile form a matrix ``X`` (rows x lights).
Its SVD gives ``X ~ A V`` with ``A = U_k S_k`` (rows x k) and ``V = V_k^T``
(k x lights), the same family as a bilinear basis over the lights: a light's value
at a pixel is a rank-``k`` dot product of the pixel's row of ``A`` with the light's
column of ``V``.

Certification per tile: the smallest ``k`` whose truncation stays within half the
target on every sample (bisection, checked), then both factors are quantised with
steps ``delta_A = s * target / max_l sum_k |V_kl|`` and ``delta_V = s * target /
max_p sum_k |A_pk|`` (at ``s = 1/2`` each factor adds at most a quarter of the
target, to first order), ``s`` the largest of a quarter-octave ladder whose decoded
tile stays within the target on every sample; if none does, ``k`` grows. The
integers are entropy-coded with zstd (:mod:`rif.store.entropy`).
"""

from __future__ import annotations

import math

import numpy as np

from rif.store.codec import Coded, active_rows, as_rows, cell_corners, pack_rows, unpack_rows
from rif.store.entropy import pack_ints, unpack_ints

NAME = "lowrank"
DEFAULT_TILE = 8
SCALES = 2.0 ** (np.arange(-8, 13) / 4)  # s ladder: 1/4 .. 8
SAFE_SCALE = 4  # SCALES[4] = 1/2


def _tiles(h: int, w: int, c: int, tile: int, rows: np.ndarray):
    """Each tile's active rows, in raster order of tiles."""
    pixel = rows // c
    y, x = pixel // w, pixel % w
    key = (y // tile) * math.ceil(w / tile) + x // tile
    order = np.argsort(key, kind="stable")
    keys, starts = np.unique(key[order], return_index=True)
    for n, start in enumerate(starts):
        end = starts[n + 1] if n + 1 < len(starts) else len(order)
        yield int(keys[n]), rows[order[start:end]]


def _max_error(a: np.ndarray, v: np.ndarray, x: np.ndarray) -> float:
    return float(np.max(np.abs(a @ v - x))) if x.size else 0.0


def _quantised(a, v, scale, target):
    da = scale * target / max(float(np.max(np.sum(np.abs(v), axis=0))), 1e-300)
    dv = scale * target / max(float(np.max(np.sum(np.abs(a), axis=1))), 1e-300)
    return np.rint(a / da), np.rint(v / dv), da, dv


def _code_tile(x: np.ndarray, target: float):
    """``(k, qa, qv, da, dv)`` for one tile ``x`` float64 (rows x lights)."""
    u, s, vt = np.linalg.svd(x, full_matrices=False)
    a_full = u * s

    def truncation(k: int) -> float:
        return _max_error(a_full[:, :k], vt[:k], x)

    lo, hi = 0, len(s)  # rank hi is exact up to rounding; lo may fail
    if truncation(lo) > target / 2:
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (lo, mid) if truncation(mid) <= target / 2 else (mid, hi)
        k = hi
    else:
        k = 0
    while True:
        a, v = a_full[:, :k], vt[:k]

        def passes(n: int, a=a, v=v) -> bool:
            qa, qv, da, dv = _quantised(a, v, SCALES[n], target)
            return _max_error(qa * da, qv * dv, x) <= target

        lo = SAFE_SCALE  # passes to first order (see the module docstring); checked
        while lo >= 0 and not passes(lo):
            lo -= 1
        if lo >= 0:
            hi = len(SCALES)  # bisection for the largest passing scale
            while hi - lo > 1:
                mid = (lo + hi) // 2
                lo, hi = (mid, hi) if passes(mid) else (lo, mid)
            return (k, *_quantised(a, v, SCALES[lo], target))
        if k == len(s):
            raise ArithmeticError("low-rank coding cannot meet the target at full rank; this is a bug")
        k += 1


def encode(samples: np.ndarray, target: float, *, tile: int = DEFAULT_TILE) -> Coded:
    """Code ``samples`` ``(nr, nq, H, W, C)`` tile by tile so that every decoded sample
    is within ``target`` (exposure units) of the original.

    Parameters
    ----------
    samples : float ``(nr, nq, H, W, C)``.
    target : the largest added error allowed on any sample, > 0.
    tile : the side of a pixel tile.
    """
    if not target > 0:
        raise ValueError(f"target error must be > 0, not {target}")
    if tile < 1:
        raise ValueError(f"low-rank tile must be >= 1 pixel, not {tile}")
    nr, nq, h, w, c = samples.shape
    rows = active_rows(samples)
    flat = as_rows(samples)
    tiles, ints = [], []
    for key, tile_rows in _tiles(h, w, c, tile, rows):
        x = flat[:, :, tile_rows].reshape(nr * nq, -1).T.astype(np.float64)
        k, qa, qv, da, dv = _code_tile(x, target)
        tiles.append([key, k, da, dv])
        ints += [qa.reshape(-1), qv.reshape(-1)]
    params = {"tile": int(tile), "tiles": tiles, "rows": len(rows), "shape": list(samples.shape),
              "tile_fields": ["tile index (raster)", "rank k", "step of A", "step of V"]}
    streams = {"rows": pack_rows(rows, flat.shape[-1])}
    for name, data in pack_ints(np.concatenate(ints) if ints else np.zeros(0)).items():
        streams[f"factors.{name}"] = data
    return Coded(NAME, params, streams)


class LowRankReader:
    """Per tile its rows and float32 factors ``A`` (rows x k) and ``V`` (k, nr, nq)."""

    def __init__(self, coded: Coded) -> None:
        p = coded.params
        self.shape = tuple(p["shape"])
        nr, nq, h, w, c = self.shape
        rows = unpack_rows(coded.streams["rows"], h * w * c)
        ints = unpack_ints({k: coded.streams[f"factors.{k}"] for k in ("small", "escape")})
        by_key = dict(_tiles(h, w, c, int(p["tile"]), rows))
        self.tiles, at = [], 0
        for key, k, da, dv in p["tiles"]:
            tile_rows = by_key[key]
            n = len(tile_rows)
            a = ints[at:at + n * k].reshape(n, k) * da
            v = ints[at + n * k:at + n * k + k * nr * nq].reshape(k, nr, nq) * dv
            at += n * k + k * nr * nq
            self.tiles.append((tile_rows, a.astype(np.float32), v.astype(np.float32)))
        if at != ints.size or len(by_key) != len(self.tiles):
            raise ValueError("corrupt low-rank payload: the factors do not match the tiles")
        self.nbytes = sum(r.nbytes + a.nbytes + v.nbytes for r, a, v in self.tiles)

    def weighted_sum(self, weights: np.ndarray, out: np.ndarray) -> None:
        """``out += sum_{j,i} weights[j, i] * samples[j, i]``; ``weights`` ``(nr, nq, C)``."""
        c = self.shape[-1]
        flat_out = out.reshape(-1)
        j, i = np.nonzero(np.any(weights != 0, axis=-1))
        if not j.size:
            return
        wt = weights[j, i]  # (touched, C)
        same = bool(np.all(wt == wt[:, :1]))
        for rows, a, v in self.tiles:
            blended = v[:, j, i] @ wt.astype(out.dtype)  # (k, C)
            if same:
                flat_out[rows] += a @ blended[:, 0]
            else:
                flat_out[rows] += (a @ blended)[np.arange(len(rows)), rows % c]

    def gather(self, i0: np.ndarray, j0: np.ndarray, wq: np.ndarray, wr: np.ndarray,
               dtype: np.dtype) -> np.ndarray:
        """Per pixel ``(H, W)`` the bilinear blend of its cell's samples, ``(H, W, C)``."""
        _, _, h, w, c = self.shape
        values = np.zeros(h * w * c, dtype)
        corners = list(cell_corners(i0, j0, wq, wr))
        for rows, a, v in self.tiles:
            pixels = rows // c
            blended = np.zeros(a.shape, dtype)
            for j, i, weight in corners:
                blended += weight[pixels, None].astype(dtype) * v[:, j[pixels], i[pixels]].T
            values[rows] += np.einsum("nk,nk->n", a.astype(dtype), blended)
        return values.reshape(h, w, c)

    def decode(self) -> np.ndarray:
        """The whole decoded field, float32 ``(nr, nq, H, W, C)``."""
        nr, nq = self.shape[:2]
        samples = np.zeros(self.shape, np.float32)
        flat = as_rows(samples)
        for rows, a, v in self.tiles:
            flat[:, :, rows] = (a.astype(np.float64) @ v.reshape(len(v), nr * nq)).T.reshape(nr, nq, -1)
        return samples
