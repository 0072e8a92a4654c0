"""Progress on stderr: a tqdm bar on a terminal, periodic plain lines elsewhere.

A long command should never be silent. On a terminal a bar redraws in place; when
stderr is a file or a pipe (a log, CI) a bar's carriage returns would garble it, so
:class:`LineProgress` prints one line every ``period`` seconds instead (and one when
the work starts and ends). :func:`progress_bar` picks one; :func:`ticking` keeps a
bar or the lines moving through a step that reports no progress of its own (a
bound's search, a file write).
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Iterator

PERIOD_S = 5.0  # seconds between two progress lines when stderr is not a terminal
TICK_S = 0.5  # seconds between two redraws of a bar that has no updates of its own


class LineProgress:
    """``tqdm``'s ``update``/``close`` as periodic lines: ``desc: 120/1681 light (7%), 3.1 s``.

    ``total`` None: a step of unknown length (``desc: 3.1 s``).
    """

    def __init__(self, total: int | None, desc: str, unit: str = "", period: float = PERIOD_S,
                 stream=None) -> None:
        self.total, self.desc, self.unit, self.period = total, desc, unit, period
        self.stream = stream if stream is not None else sys.stderr
        self.n = 0
        self.start = self._last = time.perf_counter()
        self._closed = False
        self._print("started")

    def _print(self, tail: str = "") -> None:
        elapsed = time.perf_counter() - self.start
        if self.total:
            done = f"{self.n}/{self.total} {self.unit} ({100 * self.n / self.total:.0f}%), "
        else:
            done = ""
        print(f"{self.desc}: {done}{elapsed:.1f} s{' ' + tail if tail else ''}",
              file=self.stream, flush=True)

    def update(self, n: int = 1) -> None:
        self.n += n
        self.refresh(force=False)

    def refresh(self, force: bool = True) -> None:
        now = time.perf_counter()
        if force or now - self._last >= self.period:
            self._last = now
            self._print()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._print("done")


def progress_bar(total: int | None, desc: str, enabled: bool = True, unit: str = "light"):
    """A progress object with ``update(n)``/``refresh()``/``close()``, or None when disabled:
    a tqdm bar when stderr is a terminal, else :class:`LineProgress`."""
    if not enabled:
        return None
    if sys.stderr.isatty():
        from tqdm import tqdm

        return tqdm(total=total, unit=unit, desc=desc, leave=False)
    return LineProgress(total, desc, unit)


@contextlib.contextmanager
def ticking(desc: str, enabled: bool = True, total: int | None = None,
            unit: str = "") -> Iterator[object | None]:
    """A progress object for a step, redrawn by a background thread while the step runs
    (elapsed time on a terminal, a line every ``PERIOD_S`` elsewhere); closed at the end."""
    bar = progress_bar(total, desc, enabled, unit)
    if bar is None:
        yield None
        return
    stop = threading.Event()
    period = TICK_S if not isinstance(bar, LineProgress) else bar.period

    def tick() -> None:
        while not stop.wait(period):
            bar.refresh()

    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    try:
        yield bar
    finally:
        stop.set()
        thread.join()
        bar.close()
