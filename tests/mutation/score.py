"""Print the mutation score per module from mutmut's results (``make mutate`` runs this).

Usage: ``python -m tests.mutation.score [--json] [--baseline DIR]``, in the repository
root after ``mutmut run``. ``--baseline DIR`` starts from the verdicts of an earlier run in
``DIR`` (another checkout's root) and updates them by this run's (``merge``): re-running
only the earlier survivors after adding tests updates the score (a test added cannot
revive a killed mutant). A mutant counts as killed when mutmut says "killed" or "timeout"
(an infinite loop is caught); "survived" and "no tests" count against the score.
Survivors named in ``tests/mutation/equivalent.md`` (one line each, the mutant's
name in backquotes, then the reason) are equivalent: they leave the denominator.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections import Counter, defaultdict
from pathlib import Path

EQUIVALENT = Path(__file__).with_name("equivalent.md")
KILLED = {"killed", "timeout"}
_NAME = re.compile(r"^(?P<module>[\w.]+?)\.x(?:_|\u01c1)")


def module_of(mutant: str) -> str:
    """``rif.core.lights.x_parse_light__mutmut_3`` -> ``rif.core.lights``."""
    m = _NAME.match(mutant)
    return m.group("module") if m else mutant.rsplit(".", 1)[0]


def read_results(mutmut: str, cwd: str | None = None) -> dict[str, str]:
    """Mutant name -> status, from ``mutmut results --all true`` (run in ``cwd``)."""
    out = subprocess.run([mutmut, "results", "--all", "true"], capture_output=True, text=True, check=True,
                         cwd=cwd)
    results = {}
    for line in out.stdout.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep and name and not name.startswith("#"):
            results[name] = status.strip()
    return results


def function_of(mutant: str) -> str:
    """``rif.core.lights.x_parse_light__mutmut_3`` -> ``rif.core.lights.x_parse_light``."""
    return mutant.rsplit("__mutmut_", 1)[0]


def merge(baseline: dict[str, str], current: dict[str, str]) -> dict[str, str]:
    """The baseline's verdicts updated by the current run's: a function whose every mutant
    the current run checked is taken from it whole (its mutants may be renumbered); one it
    checked in part (the baseline's survivors) is updated mutant by mutant."""
    checked = {n for n, s in current.items() if s != "not checked"}
    partial = {function_of(n) for n in current if n not in checked}
    whole = {function_of(n) for n in checked} - partial
    merged = {n: s for n, s in baseline.items() if function_of(n) not in whole}
    merged.update({n: current[n] for n in checked})
    return merged


def equivalent_names(path: Path = EQUIVALENT) -> set[str]:
    """Mutant names listed (in backquotes, first on their line) as equivalent."""
    if not path.exists():
        return set()
    return set(re.findall(r"^\s*[-*]\s*`([^`]+__mutmut_\d+)`", path.read_text(), flags=re.M))


def score(results: dict[str, str], equivalent: set[str]) -> dict[str, dict]:
    """Per module: counts by status, killed, equivalent, the score in percent."""
    by_module: dict[str, Counter] = defaultdict(Counter)
    for name, status in results.items():
        if status == "not checked":
            continue
        status = "equivalent" if name in equivalent and status not in KILLED else status
        by_module[module_of(name)][status] += 1
    table = {}
    for module, counts in sorted(by_module.items()):
        killed = sum(counts[s] for s in KILLED)
        total = sum(counts.values()) - counts["equivalent"]
        table[module] = {"counts": dict(counts), "killed": killed, "scored": total,
                         "score_percent": round(100.0 * killed / total, 1) if total else None}
    return table


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    mutmut = str(Path(sys.executable).with_name("mutmut"))
    results = read_results(mutmut)
    if "--baseline" in argv:
        results = merge(read_results(mutmut, argv[argv.index("--baseline") + 1]), results)
    table = score(results, equivalent_names())
    if "--json" in argv:
        print(json.dumps(table, indent=2))
        return 0
    print(f"{'module':28s} {'killed':>7s} {'scored':>7s} {'score':>7s}  survived / no tests / equivalent")
    for module, row in table.items():
        c = row["counts"]
        print(f"{module:28s} {row['killed']:7d} {row['scored']:7d} {row['score_percent']!s:>6s}%  "
              f"{c.get('survived', 0)} / {c.get('no tests', 0)} / {c.get('equivalent', 0)}")
    killed = sum(r["killed"] for r in table.values())
    scored = sum(r["scored"] for r in table.values())
    if scored:
        print(f"{'all checked':28s} {killed:7d} {scored:7d} {100.0 * killed / scored:6.1f}%")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
