"""Certified maximisation of smooth objectives over boxes of angles (no SciPy).

Three pieces, all vectorised over many starting points at once:

- :func:`pattern_search`: +-step along a fresh random orthonormal basis, the step
  doubled on success and halved otherwise (gets into a basin, copes with ridges);
- :func:`newton_ascent`: damped saddle-free Newton steps from central differences of
  the objective (polishes to ~1e-12 even when the curvature spans five decades);
- :func:`certified_max`: rounds of fresh global samples (twice as many each round) plus
  seeds, the best few refined by both; certified when a round's best is within
  ``REL_TOL`` of the running best.

The difference quotients steer the steps only: every value returned is the objective's
own, evaluated exactly at the returned point.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["REL_TOL", "Counter", "SearchResult", "certified_max", "newton_ascent",
           "pattern_search", "pattern_search_rows", "stencil"]

REL_TOL = 1e-3  # certification: two successive rounds agree within 0.1%


def pattern_search(f: Callable, x: np.ndarray, step: float, rng: np.random.Generator,
            tol: float = 1e-8, max_iter: int = 600) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised pattern search from each row of ``x``: try +-step along a fresh random
    orthonormal basis, move to the best improvement and double the step, else halve it."""
    return _pattern_search(f, x, list(range(x.shape[1])), step, rng, tol, max_iter, 0.25)


def _pattern_search(f: Callable, x: np.ndarray, cols: list[int], step: float,
                    rng: np.random.Generator, tol: float, max_iter: int,
                    max_step: float) -> tuple[np.ndarray, np.ndarray]:
    """The pattern search over columns ``cols`` of every row (the others fixed); the step
    doubles up to ``max_step``. Returns the rows and their values."""
    x = x.copy()
    fx = f(x)
    dim = len(cols)
    st = np.full(x.shape[0], float(step))
    for _ in range(max_iter):
        act = np.flatnonzero(st >= tol)
        if act.size == 0:
            break
        q = np.linalg.qr(rng.normal(size=(dim, dim)))[0]
        dirs = np.concatenate([q, -q])
        trial = np.repeat(x[act, None, :], 2 * dim, axis=1)
        trial[:, :, cols] += st[act, None, None] * dirs[None]
        ft = f(trial.reshape(-1, x.shape[1])).reshape(act.size, 2 * dim)
        j = ft.argmax(axis=1)
        fb = ft[np.arange(act.size), j]
        up = fb > fx[act]
        x[act[up]] = trial[up, j[up]]
        fx[act[up]] = fb[up]
        st[act] = np.where(up, np.minimum(2 * st[act], max_step), 0.5 * st[act])
    return x, fx


def stencil(dim: int, h: float) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Offsets ``(1 + 2 dim + 4 pairs, dim)``: centre, +-h e_i, and the four corners of
    every (i, j) pair, for a central-difference gradient and Hessian."""
    e = np.eye(dim) * h
    rows = [np.zeros(dim)] + [s * e[i] for i in range(dim) for s in (1, -1)]
    pairs = [(i, j) for i in range(dim) for j in range(i + 1, dim)]
    for i, j in pairs:
        rows += [e[i] + e[j], e[i] - e[j], -e[i] + e[j], -e[i] - e[j]]
    return np.array(rows), pairs


def newton_ascent(f: Callable, x: np.ndarray, fx: np.ndarray, h: float = 1e-5, iters: int = 60
            ) -> tuple[np.ndarray, np.ndarray]:
    """Damped saddle-free Newton ascent from each row of ``x`` (Levenberg-Marquardt damping
    relative to the largest curvature). Difference quotients of the exact objective steer
    the steps only; every value reported is the objective itself."""
    x, fx = x.copy(), fx.copy()
    k, dim = x.shape
    offs, pairs = stencil(dim, h)
    mu = np.full(k, 1e-3)
    live = np.ones(k, bool)
    idx = np.arange(dim)
    for _ in range(iters):
        a = np.flatnonzero(live)
        if a.size == 0:
            break
        F = f((x[a, None, :] + offs[None]).reshape(-1, dim)).reshape(a.size, -1)
        fp, fm = F[:, 1:2 * dim + 1:2], F[:, 2:2 * dim + 1:2]
        g = (fp - fm) / (2 * h)
        H = np.zeros((a.size, dim, dim))
        H[:, idx, idx] = (fp - 2 * F[:, :1] + fm) / (h * h)
        for n, (i, j) in enumerate(pairs):
            c = F[:, 1 + 2 * dim + 4 * n: 5 + 2 * dim + 4 * n]
            H[:, i, j] = H[:, j, i] = (c[:, 0] - c[:, 1] - c[:, 2] + c[:, 3]) / (4 * h * h)
        lam, U = np.linalg.eigh(H)
        big = np.maximum(np.abs(lam).max(axis=1), 1e-300)[:, None]
        curv = np.maximum(np.abs(lam), 1e-9 * big)
        gu = np.einsum("kij,ki->kj", U, g)
        done = np.zeros(a.size, bool)
        f_old = fx[a].copy()
        for _ in range(6):
            step = np.einsum("kij,kj->ki", U, gu / (curv + mu[a, None] * big))
            ft = f(x[a] + step)
            up = (ft > fx[a]) & ~done
            x[a[up]] += step[up]
            fx[a[up]] = ft[up]
            done |= up
            mu[a[up]] = np.maximum(mu[a[up]] / 4, 1e-12)
            mu[a[~done]] *= 8
            if done.all():
                break
        small = np.linalg.norm(step, axis=1) < 1e-11
        flat = fx[a] - f_old <= 1e-14 * np.abs(fx[a])
        live[a[(~done & (mu[a] > 1e6)) | (done & (small | flat))]] = False
    return x, fx


@dataclass(frozen=True)
class SearchResult:
    """A certified maximum: ``value`` at ``x``; ``history`` the best of each round."""

    value: float
    x: np.ndarray
    iterations: int
    converged: bool
    history: tuple[float, ...]
    evaluations: int


def certified_max(f: Callable, sample: Callable, seeds: Callable | None,
                   rng: np.random.Generator, n0: int = 6000, top_k: int = 16,
                   max_rounds: int = 6, step: float = 0.05) -> SearchResult:
    """Rounds of fresh global samples (``n0 * 2**round``) plus seeds, refined from the
    top ``top_k``; stop when a round's best is within REL_TOL of the running best."""
    best_v, best_x, hist = -np.inf, None, []
    counter = Counter(f)
    for rnd in range(max_rounds):
        x = sample(n0 << rnd, rng)
        fx = counter(x)
        cand = x[np.argsort(fx)[-top_k:]]
        if seeds is not None:
            cand = np.concatenate([cand, seeds(rng, top_k // 2, counter)])
        xr, fr = newton_ascent(counter, *pattern_search(counter, cand, step, rng, tol=1e-3))
        i = int(np.argmax(fr))
        v = float(fr[i])
        hist.append(v)
        done = rnd > 0 and abs(v - best_v) <= REL_TOL * max(best_v, 1e-300)
        if v > best_v:
            best_v, best_x = v, xr[i]
        if done:
            return SearchResult(best_v, best_x, rnd + 1, True, tuple(hist), counter.n)
    return SearchResult(best_v, best_x, max_rounds, False, tuple(hist), counter.n)


class Counter:
    def __init__(self, f: Callable) -> None:
        self.f, self.n = f, 0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        self.n += x.shape[0]
        return self.f(x)


def pattern_search_rows(g: Callable, x: np.ndarray, cols: list[int], rng: np.random.Generator,
                 step: float = 0.3, tol: float = 1e-5, iters: int = 200) -> np.ndarray:
    """Pattern search of ``g`` over columns ``cols`` of every row of ``x`` (others fixed)."""
    return _pattern_search(g, x, list(cols), step, rng, tol, iters, 0.5)[0][:, cols]
