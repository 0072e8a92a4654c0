"""Every command block of README.md runs, in order, in one temporary folder.

A *command block* is a fenced block labelled ``sh``, ``bash``, ``shell`` or ``python``,
or an unlabelled one whose first line starts with ``rif ``, ``make `` or ``python`` (an
unlabelled block of anything else, such as the layout tree, is not a command). Shell
blocks run under ``bash -e`` with the test's Python environment first on ``PATH``;
python blocks run with this interpreter. A block may be marked by an HTML comment on
the line just above its fence:

- ``<!-- readme-test: skip (REASON) -->``: never run here (a window that waits for a
  person, the test suite itself); the reason is printed and the case is skipped;
- ``<!-- readme-test: slow N s (REASON) -->``: run only when the time budget
  ``RIF_README_BUDGET_S`` (seconds, default 0) still holds its ``N`` seconds; otherwise
  skipped with the reason printed. ``RIF_README_BUDGET_S=100000`` runs them all.

Blocks share the folder, so a block may use the files an earlier one wrote; a block
that fails makes its case fail with the command's output.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
SHELL_LABELS = ("sh", "bash", "shell")
COMMAND_STARTS = ("rif ", "make ", "python")
MARKER = re.compile(r"<!--\s*readme-test:\s*(skip|slow\s+(\d+)\s*s)\s*\((.*?)\)\s*-->")
BLOCK_TIMEOUT_S = 1800  # one block; slow ones carry their own estimate


@dataclass(frozen=True)
class Block:
    line: int  # 1-based line of the opening fence
    kind: str  # "shell" or "python"
    text: str
    skip: str = ""  # reason, when marked skip
    slow_s: int = 0  # estimate, when marked slow
    slow_reason: str = ""


def command_blocks(text: str) -> list[Block]:
    """The README's command blocks with their markers, in order."""
    lines = text.splitlines()
    blocks, k = [], 0
    while k < len(lines):
        m = re.match(r"^```\s*([\w-]*)\s*$", lines[k])
        if not m:
            k += 1
            continue
        label, start = m.group(1).lower(), k
        end = next((j for j in range(k + 1, len(lines)) if lines[j].startswith("```")), len(lines))
        body = "\n".join(lines[k + 1:end])
        k = end + 1
        first = body.lstrip().splitlines()[0] if body.strip() else ""
        if label == "python":
            kind = "python"
        elif label in SHELL_LABELS or (not label and first.startswith(COMMAND_STARTS)):
            kind = "shell"
        else:
            continue
        marker = MARKER.search(lines[start - 1]) if start > 0 else None
        skip = slow_reason = ""
        slow_s = 0
        if marker and marker.group(1) == "skip":
            skip = marker.group(3)
        elif marker:
            slow_s, slow_reason = int(marker.group(2)), marker.group(3)
        blocks.append(Block(start + 1, kind, body, skip, slow_s, slow_reason))
    return blocks


BLOCKS = command_blocks(README.read_text(encoding="utf-8"))


def test_the_readme_has_command_blocks_and_the_markers_parse():
    assert len(BLOCKS) >= 10, "the README's command blocks were not found"
    text = README.read_text(encoding="utf-8")
    assert text.count("readme-test:") - text.count("`<!-- readme-test:") == sum(
        bool(b.skip or b.slow_s) for b in BLOCKS), "a readme-test marker is not above a block"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("readme")


@pytest.fixture(scope="module")
def budget():
    return {"left": float(os.environ.get("RIF_README_BUDGET_S", "0"))}


def _say(capsys, text: str) -> None:
    with capsys.disabled():
        print(f"\n[readme] {text}")


@pytest.mark.parametrize("block", BLOCKS, ids=[f"README.md:{b.line}" for b in BLOCKS])
def test_readme_block_runs(block: Block, folder, budget, capsys):
    if block.skip:
        _say(capsys, f"skipped block at README.md:{block.line}: {block.skip}")
        pytest.skip(f"README.md:{block.line}: {block.skip}")
    if block.slow_s:
        if block.slow_s > budget["left"]:
            reason = (f"README.md:{block.line} is slow (~{block.slow_s} s: {block.slow_reason}); "
                      f"RIF_README_BUDGET_S has {budget['left']:.0f} s left")
            _say(capsys, f"skipped {reason}")
            pytest.skip(reason)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    env.pop("DISPLAY", None)
    cmd = ([sys.executable, "-c", block.text] if block.kind == "python"
           else ["bash", "-e", "-o", "pipefail", "-c", block.text])
    start = time.perf_counter()
    out = subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True,
                         timeout=BLOCK_TIMEOUT_S)
    seconds = time.perf_counter() - start
    if block.slow_s:
        budget["left"] -= seconds
    _say(capsys, f"README.md:{block.line} ran in {seconds:.1f} s")
    assert out.returncode == 0, (f"README.md:{block.line} failed (exit {out.returncode}):\n"
                                 f"{block.text}\n--- stdout\n{out.stdout[-3000:]}\n"
                                 f"--- stderr\n{out.stderr[-3000:]}")
