"""Atomic writes: a temporary file in the target's folder, then a rename.

A failed or interrupted write never leaves a partial file and never clobbers an
existing one.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

from rif.errors import InputError


def check_target(path: str | os.PathLike) -> Path:
    """``path`` as a Path if a file can be written there: its folder exists and it is
    not a folder itself; otherwise an InputError naming it."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"cannot write {path}: folder {folder} does not exist")
    if path.is_dir():
        raise InputError(f"cannot write {path}: it is a folder")
    return path


def _stage(path: Path) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    # mkstemp makes the file 0600; give it the mode a plain open() would (or the old file's).
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, stat.S_IMODE(os.stat(path).st_mode) if path.exists() else 0o666 & ~umask)
    os.close(fd)
    return Path(tmp)


@contextlib.contextmanager
def atomic_paths(paths: list[str | os.PathLike]) -> Iterator[list[Path]]:
    """Temporary paths beside every output; only when the block succeeds do they
    replace the outputs, all of them.

    Every target is checked (folder exists, not a folder, no two the same) before any
    is staged, and all are written before any is replaced, so a command with several
    outputs either updates them all or leaves every existing one as it was.
    """
    targets = [check_target(p) for p in paths]
    if len({t.resolve() for t in targets}) != len(targets):
        raise InputError(f"the outputs {', '.join(map(str, targets))} must be different files")
    temps: list[Path] = []
    try:
        for target in targets:
            temps.append(_stage(target))
        yield temps
        for tmp in temps:
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
        for tmp, target in zip(temps, targets, strict=True):
            try:
                os.replace(tmp, target)
            except OSError as exc:
                raise InputError(f"cannot write {target}: {exc.strerror or exc}") from None
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``.

    The temporary name keeps the suffix so writers that dispatch on it still work.
    """
    with atomic_paths([path]) as (tmp,):
        yield tmp
