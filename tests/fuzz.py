"""The fuzz harness: run one CLI case in a forked child and judge it by the exit-code contract.

Every case runs ``app.cli.main(argv)`` in a child forked from the test process (no
interpreter start-up: a case costs milliseconds), with its stdout and stderr captured
at the descriptor level, a wall-clock timeout, and the child's peak resident memory
(``ru_maxrss`` of ``wait4``). A case passes when

- it exits 0 (and the caller's ``check`` of the result passes), or it exits 2 with
  exactly one line on stderr that starts with ``rif``; never 1, never a traceback;
- stderr carries no numeric warning (``RuntimeWarning`` reaching the user);
- it ends within the timeout and peaks at most ``MEMORY_MARGIN`` above the reference
  (the valid case's peak, measured the same way);
- an output that existed before a failed run is byte for byte the same, and no
  temporary file is left beside it.

``RIF_FUZZ_SCALE`` multiplies every test's case count (``make fuzz`` sets it);
``RIF_FUZZ_LOG`` names a file that gets one line per case (label, exit code, ok/FAIL,
seconds, MiB above the reference peak, case).
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

MEMORY_MARGIN = 256 * 2**20  # bytes a bad input may cost above the valid case's peak
CASE_TIMEOUT = float(os.environ.get("RIF_FUZZ_TIMEOUT", "60"))  # seconds; cases take well under 1
KEEP = b"pre-existing output: a failed run must leave these bytes alone\n"
LOG = os.environ.get("RIF_FUZZ_LOG")  # a file to append one line per case to
TOTALS = {"cases": 0, "failures": 0, "worst_extra_bytes": 0, "slowest_s": 0.0}


def scale() -> float:
    """``RIF_FUZZ_SCALE`` (default 1): how many times the default case counts to run."""
    return float(os.environ.get("RIF_FUZZ_SCALE", "1"))


def cases(default: int) -> int:
    """The number of cases a test runs: ``default`` times :func:`scale`."""
    return max(1, round(default * scale()))


@dataclass
class Outcome:
    """What one child run did."""

    code: int
    stdout: str
    stderr: str
    peak_bytes: int
    seconds: float
    timed_out: bool


def run_cli(argv: list[str], timeout: float = CASE_TIMEOUT) -> Outcome:
    """Run ``app.cli.main(argv)`` in a forked child; its exit code, output and peak memory."""
    from app.cli import main

    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        start = time.perf_counter()
        pid = os.fork()
        if pid == 0:  # the child: never returns into pytest
            code = 70
            try:
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)
                sys.stdout = open(1, "w", closefd=False)
                sys.stderr = open(2, "w", closefd=False)
                code = main(list(argv))
                sys.stdout.flush()
                sys.stderr.flush()
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
            except BaseException:  # anything escaping main is a failure (exit 1)
                import traceback

                traceback.print_exc()
                sys.stderr.flush()
                code = 1
            finally:
                os._exit(code)
        timed_out = False
        while True:
            done, status, usage = os.wait4(pid, os.WNOHANG)
            if done:
                break
            if time.perf_counter() - start > timeout:
                os.kill(pid, signal.SIGKILL)
                _, status, usage = os.wait4(pid, 0)
                timed_out = True
                break
            time.sleep(0.002)
        seconds = time.perf_counter() - start
        out.seek(0)
        err.seek(0)
        code = os.waitstatus_to_exitcode(status)
        return Outcome(code, out.read().decode(errors="replace"), err.read().decode(errors="replace"),
                       usage.ru_maxrss * 1024, seconds, timed_out)


@dataclass
class Fuzzer:
    """Runs cases against one reference peak and collects every broken promise."""

    label: str
    reference_peak: int = 0
    failures: list[str] = field(default_factory=list)
    count: int = 0
    exits: dict = field(default_factory=dict)

    def calibrate(self, argv: list[str]) -> Outcome:
        """Run the valid case: it must exit 0; its peak is the reference."""
        res = run_cli(argv)
        assert res.code == 0, f"{self.label}: the valid case failed: {res.stderr}"
        self.reference_peak = max(self.reference_peak, res.peak_bytes)
        return res

    def run(self, name: str, argv: list[str], outputs: tuple[Path, ...] = (),
            check: Callable[[Outcome], str | None] | None = None, must_fail: bool = False) -> Outcome:
        """Run one case; ``check`` judges an exit-0 result (None: fine, else why not)."""
        for path in outputs:
            path.write_bytes(KEEP)
        folders = {p.parent for p in outputs}
        before = {f: set(os.listdir(f)) for f in folders}
        res = run_cli(argv)
        problems = self._judge(res, check, must_fail)
        if res.code != 0:
            changed = [str(p) for p in outputs if not p.exists() or p.read_bytes() != KEEP]
            if changed:
                problems.append(f"changed the pre-existing {changed[0]}")
        for f in folders:
            extra = set(os.listdir(f)) - before[f]
            if extra:
                problems.append(f"left {sorted(extra)[0]} in {f}")
        self.count += 1
        self.exits[res.code] = self.exits.get(res.code, 0) + 1
        TOTALS["cases"] += 1
        TOTALS["worst_extra_bytes"] = max(TOTALS["worst_extra_bytes"], res.peak_bytes - self.reference_peak)
        TOTALS["slowest_s"] = max(TOTALS["slowest_s"], res.seconds)
        if problems:
            TOTALS["failures"] += 1
            self.failures.append(f"{name}: {'; '.join(problems)} [argv {argv}] stderr: {res.stderr[-300:]!r}")
        if LOG:  # one line a case, so that a long run can be followed (and counted if stopped)
            with open(LOG, "a", encoding="utf-8") as f:
                f.write(f"{self.label}\t{res.code}\t{'FAIL' if problems else 'ok'}\t{res.seconds:.3f}\t"
                        f"{(res.peak_bytes - self.reference_peak) >> 20}\t{name[:100]!r}\n")
        return res

    def _judge(self, res: Outcome, check, must_fail: bool) -> list[str]:
        problems = []
        if res.timed_out:
            problems.append(f"hung (killed after {CASE_TIMEOUT:g} s)")
        err = res.stderr.strip()
        if res.code == 2:
            if err.count("\n") != 0 or not err.startswith("rif"):
                problems.append(f"exit 2 with {err.count(chr(10)) + 1 if err else 0} stderr lines")
        elif res.code == 0:
            if must_fail:
                problems.append("exit 0 on an input that must be refused")
            elif check is not None:
                why = check(res)
                if why:
                    problems.append(f"exit 0 with a wrong result: {why}")
        else:
            problems.append(f"exit {res.code}")
        if "Traceback" in res.stderr or "numeric problem" in res.stderr or "Warning" in res.stderr:
            problems.append("a traceback or warning reached stderr")
        extra = res.peak_bytes - self.reference_peak
        if self.reference_peak and extra > MEMORY_MARGIN:
            problems.append(f"peaked {extra / 2**20:.0f} MiB above the valid case")
        return problems

    def assert_clean(self) -> None:
        """Print the summary line; fail listing the first broken cases."""
        exits = ", ".join(f"exit {k}: {v}" for k, v in sorted(self.exits.items()))
        print(f"[fuzz {self.label}] {self.count} cases ({exits}), {len(self.failures)} failures, "
              f"reference peak {self.reference_peak / 2**20:.0f} MiB")
        assert not self.failures, "\n".join(self.failures[:8])
