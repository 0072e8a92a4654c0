"""Per-pixel block DCT over (q, r), as the paper compresses the field (Sec. 6).

Each row (one pixel channel) is an image over the light grid; the grid is cut into
blocks of ``br x bq`` lights (the last block along an axis is padded with its edge
sample, padding is never measured or used) and each block of each row is coded
on its own:

1. orthonormal 2D DCT-II of the block (``scipy.fft.dctn``);
2. **adaptive quantisation per block**: a uniform step ``delta = base * 2**(e/8)``,
   with ``e`` the largest of an eighth-octave ladder (found by bisection) whose
   decoded block stays within the target error on every one of its samples. At
   ``e = 0`` (``base = target / sqrt(br*bq)``) the error is at most ``target / 2``
   whatever the data (``|err(x)| <= ||coefficient error||_2 <= delta sqrt(N) / 2``),
   so a passing step always exists. A block whose samples are all within the
   target of zero is not coded (``e = ZERO_BLOCK``). Then the error budget left
   over is spent: highest frequency first, each +-1 coefficient is dropped where the
   block still holds the target (4.5% fewer bytes on glossy-blob);
3. **coefficient ordering**: coefficients in zigzag order, each coded row's up to its
   last nonzero one, with the lengths in a stream of their own (on glossy-blob 12%
   smaller than storing coefficient ``k`` of every row together; 4% of it from
   cutting each row at its own last nonzero rather than at the block's longest);
4. entropy coding of the integers with zstd (:mod:`rif.store.entropy`).

A light decodes only its cell: the value at sample ``(v, u)`` of a block is
``sum_k D[k] phi_r[v, kr_k] phi_q[u, kq_k]`` over the block's nonzero coefficients,
so a bilinear blend of the cell's samples is one sparse dot product per row with the
blended basis vector (:class:`DctReader`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.fft import dctn, idctn
from scipy.sparse import csr_matrix

from rif.store.codec import Coded, active_rows, as_rows, cell_corners, pack_rows, unpack_rows
from rif.store.entropy import pack_array, pack_ints, unpack_array, unpack_ints

NAME = "dct"
DEFAULT_BLOCK = 16
ZERO_BLOCK = 255  # step exponent of a block that is not coded (all samples within target of 0)
STEP_LADDER = 128  # exponents 0..127: steps base .. base * 2**15.875
CHUNK_VALUES = 1 << 22  # rows x block samples coded at once (bounds the memory of a pass)


def block_sizes(nr: int, nq: int, block: int) -> tuple[int, int]:
    """Block sizes ``(br, bq)`` at most ``block`` that split each axis into equal blocks
    with the least padding (62 samples at ``block = 32``: two blocks of 31)."""
    if block < 2:
        raise ValueError(f"DCT block size must be >= 2, not {block}")

    def size(n: int) -> int:
        return math.ceil(n / math.ceil(n / block))

    return size(nr), size(nq)


def zigzag(br: int, bq: int) -> np.ndarray:
    """Zigzag order of a ``br x bq`` block: flat indices ``kr * bq + kq`` by rising
    ``kr + kq``, alternating direction along each anti-diagonal."""
    kr, kq = np.meshgrid(np.arange(br), np.arange(bq), indexing="ij")
    diagonal = kr + kq
    along = np.where(diagonal % 2 == 0, kq, kr)
    return np.lexsort((along.ravel(), diagonal.ravel()))


def dct_basis(n: int) -> np.ndarray:
    """Orthonormal DCT-II basis ``phi[x, k]`` (sample ``x``, frequency ``k``), float64."""
    x, k = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    phi = np.cos(np.pi * (2 * x + 1) * k / (2 * n)) * math.sqrt(2.0 / n)
    phi[:, 0] = math.sqrt(1.0 / n)
    return phi


def _blocks(nr: int, nq: int, br: int, bq: int):
    """Each block: ``(b, (j0, j1), (i0, i1))``, the light ranges it covers (unpadded)."""
    b = 0
    for j in range(0, nr, br):
        for i in range(0, nq, bq):
            yield b, (j, min(j + br, nr)), (i, min(i + bq, nq))
            b += 1


def _quantise(coeffs: np.ndarray, steps: np.ndarray) -> np.ndarray:
    return np.rint(coeffs / steps[:, None, None])


def _block_error(quantised, steps, values, valid_r: int, valid_q: int) -> np.ndarray:
    decoded = idctn(quantised * steps[:, None, None], axes=(1, 2), norm="ortho")
    return np.max(np.abs(decoded[:, :valid_r, :valid_q] - values[:, :valid_r, :valid_q]), axis=(1, 2))


def _code_block(values: np.ndarray, valid_r: int, valid_q: int, target: float, base: float):
    """Step exponents ``(n,)`` uint8 and quantised coefficients ``(n, br, bq)`` of one
    block of ``n`` rows (``values`` float64 ``(n, br, bq)``, padded)."""
    n = len(values)
    zero = np.max(np.abs(values[:, :valid_r, :valid_q]), axis=(1, 2)) <= target
    coeffs = dctn(values, axes=(1, 2), norm="ortho")
    lo = np.zeros(n, np.int64)  # passes (proved above, and checked below)
    hi = np.full(n, STEP_LADDER)  # fails, or past the ladder
    while np.any(hi - lo > 1):
        mid = (lo + hi) // 2
        steps = base * 2.0 ** (mid / 8)
        ok = _block_error(_quantise(coeffs, steps), steps, values, valid_r, valid_q) <= target
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    steps = base * 2.0 ** (lo / 8)
    quantised = _quantise(coeffs, steps)
    if np.any(_block_error(quantised, steps, values, valid_r, valid_q) > target):
        raise ArithmeticError("DCT step search lost its passing step; this is a bug")
    exponents = np.where(zero, ZERO_BLOCK, lo).astype(np.uint8)
    quantised[zero] = 0
    _prune(quantised, steps, values, valid_r, valid_q, target)
    return exponents, quantised


def _prune(quantised, steps, values, valid_r: int, valid_q: int, target: float) -> None:
    """Zero the +-1 coefficients the error budget can spare, in place.

    Highest zigzag frequency first, a +-1 coefficient is set to 0 in every row whose
    decoded block stays within ``target`` without it (greedy; vectorised over rows).
    """
    br, bq = quantised.shape[1:]
    phi_r, phi_q = dct_basis(br)[:valid_r], dct_basis(bq)[:valid_q]
    decoded = idctn(quantised * steps[:, None, None], axes=(1, 2), norm="ortho")[:, :valid_r, :valid_q]
    wanted = values[:, :valid_r, :valid_q]
    for k in zigzag(br, bq)[::-1]:
        kr, kq = divmod(int(k), bq)
        rows = np.flatnonzero(np.abs(quantised[:, kr, kq]) == 1)
        if not rows.size:
            continue
        change = (quantised[rows, kr, kq] * steps[rows])[:, None, None] * np.outer(phi_r[:, kr], phi_q[:, kq])
        trial = decoded[rows] - change
        ok = np.max(np.abs(trial - wanted[rows]), axis=(1, 2)) <= target
        decoded[rows[ok]] = trial[ok]
        quantised[rows[ok], kr, kq] = 0


def encode(samples: np.ndarray, target: float, *, block: int = DEFAULT_BLOCK) -> Coded:
    """Code ``samples`` ``(nr, nq, H, W, C)`` so that every decoded sample is within
    ``target`` (exposure units) of the original.

    Parameters
    ----------
    samples : float ``(nr, nq, H, W, C)``, the field's samples.
    target : the largest added error allowed on any sample, > 0.
    block : the largest block side in lights (each axis is split into equal blocks).
    """
    if not target > 0:
        raise ValueError(f"target error must be > 0, not {target}")
    nr, nq = samples.shape[:2]
    br, bq = block_sizes(nr, nq, block)
    if br * bq > np.iinfo(np.uint16).max:
        raise ValueError(f"DCT blocks of {br}x{bq} lights are too large (row lengths are uint16)")
    rows = active_rows(samples)
    flat = as_rows(samples)
    base = target / math.sqrt(br * bq)
    order = zigzag(br, bq)
    exponents, coefficients, lengths = [], [], []
    chunk = max(1, CHUNK_VALUES // (br * bq))
    for _, (j0, j1), (i0, i1) in _blocks(nr, nq, br, bq):
        for a in range(0, len(rows), chunk):
            part = flat[j0:j1, i0:i1, rows[a:a + chunk]].astype(np.float64).transpose(2, 0, 1)
            part = np.pad(part, ((0, 0), (0, br - (j1 - j0)), (0, bq - (i1 - i0))), mode="edge")
            e, q = _code_block(part, j1 - j0, i1 - i0, target, base)
            q = q.reshape(len(q), -1)[:, order][e != ZERO_BLOCK]
            last = np.where(q != 0, np.arange(1, br * bq + 1), 0).max(axis=1, initial=0)
            exponents.append(e)
            lengths.append(last.astype(np.uint16))
            coefficients.append(q[np.arange(br * bq) < last[:, None]])  # row by row
    params = {"block": [br, bq], "requested_block": int(block), "base_step": base,
              "steps": "base_step * 2**(e/8)",
              "order": "zigzag; per coded row its coefficients up to the last nonzero",
              "rows": len(rows), "shape": list(samples.shape)}
    streams = {"rows": pack_rows(rows, flat.shape[-1]),
               "exponents": pack_array(np.concatenate(exponents).astype(np.uint8) if exponents
                                       else np.zeros(0, np.uint8)),
               "lengths": pack_array(np.concatenate(lengths) if lengths else np.zeros(0, np.uint16))}
    for name, data in pack_ints(np.concatenate(coefficients) if coefficients else np.zeros(0)).items():
        streams[f"coefficients.{name}"] = data
    return Coded(NAME, params, streams)


class DctReader:
    """The DCT-coded samples in memory: per block its coded rows and their dequantised
    nonzero coefficients as a CSR matrix (rows x ``br*bq``, column ``kr*bq + kq``),
    float32; never the samples. A light's work is proportional to the nonzero
    coefficients of the rows it reads."""

    def __init__(self, coded: Coded) -> None:
        p = coded.params
        self.shape = tuple(p["shape"])
        nr, nq, h, w, c = self.shape
        self.br, self.bq = p["block"]
        order = zigzag(self.br, self.bq)
        rows = unpack_rows(coded.streams["rows"], h * w * c)
        nblocks = math.ceil(nr / self.br) * math.ceil(nq / self.bq)
        exponents = unpack_array(coded.streams["exponents"], np.uint8, (nblocks * len(rows),))
        ints = unpack_ints({k: coded.streams[f"coefficients.{k}"] for k in ("small", "escape")})
        coded_count = int(np.count_nonzero(exponents != ZERO_BLOCK))
        lengths = unpack_array(coded.streams["lengths"], np.uint16, (coded_count,)).astype(np.int64)
        if lengths.sum() != ints.size or np.any(lengths > self.br * self.bq):
            raise ValueError(f"corrupt DCT payload: {ints.size} coefficients, the rows use {lengths.sum()}")
        self.phi_r, self.phi_q = dct_basis(self.br), dct_basis(self.bq)
        self.blocks = []  # (j-range, i-range, rows, CSR coefficients)
        at_row, at = 0, 0
        for b, jr, ir in _blocks(nr, nq, self.br, self.bq):
            e = exponents[b * len(rows):(b + 1) * len(rows)]
            coded_rows = e != ZERO_BLOCK
            n = int(np.count_nonzero(coded_rows))
            length = lengths[at_row:at_row + n]
            values = ints[at:at + int(length.sum())]
            at_row, at = at_row + n, at + int(length.sum())
            row_of = np.repeat(np.arange(n), length)
            position = np.arange(values.size) - np.repeat(np.cumsum(length) - length, length)
            keep = values != 0
            steps = p["base_step"] * 2.0 ** (e[coded_rows].astype(np.float64) / 8)
            matrix = csr_matrix(((values[keep] * steps[row_of[keep]]).astype(np.float32),
                                 (row_of[keep], order[position[keep]])), shape=(n, self.br * self.bq))
            self.blocks.append((jr, ir, rows[coded_rows], matrix))
        self.nbytes = sum(r.nbytes + m.data.nbytes + m.indices.nbytes + m.indptr.nbytes
                          for _, _, r, m in self.blocks)

    def weighted_sum(self, weights: np.ndarray, out: np.ndarray) -> None:
        """``out += sum_{j,i} weights[j, i] * samples[j, i]``; ``weights`` ``(nr, nq, C)``."""
        c = self.shape[-1]
        flat_out = out.reshape(-1)
        touched_j, touched_i = np.nonzero(np.any(weights != 0, axis=-1))
        for (j0, j1), (i0, i1), rows, matrix in self.blocks:
            here = (touched_j >= j0) & (touched_j < j1) & (touched_i >= i0) & (touched_i < i1)
            if not np.any(here) or not len(rows):
                continue
            j, i = touched_j[here], touched_i[here]
            basis = (self.phi_r[j - j0][:, :, None] * self.phi_q[i - i0][:, None, :]).reshape(len(j), -1)
            blended = weights[j, i].T @ basis  # (C, br*bq)
            if np.all(blended == blended[0]):
                flat_out[rows] += matrix @ blended[0].astype(out.dtype)
            else:
                per_channel = matrix @ blended.T.astype(out.dtype)  # (n, C)
                flat_out[rows] += per_channel[np.arange(len(rows)), rows % c]

    def _rows_at(self, matrix, sel: np.ndarray, blend_r: np.ndarray, blend_q: np.ndarray) -> np.ndarray:
        """For rows ``sel`` of a block, ``sum_k D[k] blend_r[n, kr_k] blend_q[n, kq_k]`` with
        per-row blends ``(len(sel), br)`` and ``(len(sel), bq)``; float64."""
        part = matrix[sel]
        row = np.repeat(np.arange(len(sel)), np.diff(part.indptr))
        kr, kq = np.divmod(part.indices, self.bq)
        terms = part.data * blend_r[row, kr] * blend_q[row, kq]
        return np.bincount(row, weights=terms, minlength=len(sel))

    def gather(self, i0: np.ndarray, j0: np.ndarray, wq: np.ndarray, wr: np.ndarray,
               dtype: np.dtype) -> np.ndarray:
        """Per pixel ``(H, W)`` the bilinear blend of its cell's samples, ``(H, W, C)``.

        A cell inside one block reads each coefficient once with the separable blend
        ``((1-wr) phi_r[v] + wr phi_r[v+1]) x ((1-wq) phi_q[u] + wq phi_q[u+1])``; a cell
        across a block edge adds each block's corners on their own."""
        _, _, h, w, c = self.shape
        values = np.zeros(h * w * c, np.float64)
        flat = [a.reshape(-1) for a in (i0, j0, wq, wr)]
        for (bj0, bj1), (bi0, bi1), rows, matrix in self.blocks:
            if not len(rows):
                continue
            i, j, a, b = (x[rows // c] for x in flat)
            within = (j >= bj0) & (j + 1 < bj1) & (i >= bi0) & (i + 1 < bi1)
            inner = np.flatnonzero(within)
            if inner.size:
                v, u, fa, fb = j[inner] - bj0, i[inner] - bi0, a[inner, None], b[inner, None]
                blend_r = (1 - fb) * self.phi_r[v] + fb * self.phi_r[v + 1]
                blend_q = (1 - fa) * self.phi_q[u] + fa * self.phi_q[u + 1]
                values[rows[inner]] += self._rows_at(matrix, inner, blend_r, blend_q)
            edge = np.flatnonzero((j + 1 >= bj0) & (j < bj1) & (i + 1 >= bi0) & (i < bi1) & ~within)
            for cj, ci, weight in cell_corners(i[edge], j[edge], a[edge], b[edge]):
                sel = np.flatnonzero((cj >= bj0) & (cj < bj1) & (ci >= bi0) & (ci < bi1) & (weight != 0))
                if sel.size:
                    blend_r = weight[sel, None] * self.phi_r[cj[sel] - bj0]
                    values[rows[edge[sel]]] += self._rows_at(matrix, edge[sel], blend_r,
                                                             self.phi_q[ci[sel] - bi0])
        return values.reshape(h, w, c).astype(dtype, copy=False)

    def decode(self) -> np.ndarray:
        """The whole decoded field, float32 ``(nr, nq, H, W, C)`` (float64 inverse DCT)."""
        samples = np.zeros(self.shape, np.float32)
        flat = as_rows(samples)
        for (j0, j1), (i0, i1), rows, matrix in self.blocks:
            full = matrix.toarray().astype(np.float64).reshape(-1, self.br, self.bq)
            block = idctn(full, axes=(1, 2), norm="ortho")
            flat[j0:j1, i0:i1, rows] = block[:, :j1 - j0, :i1 - i0].transpose(1, 2, 0)
        return samples
