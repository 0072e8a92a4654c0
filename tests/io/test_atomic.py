"""Atomic writes of one and of several outputs (rif.io.atomic)."""

import pytest

from rif.errors import InputError
from rif.io.atomic import atomic_path, atomic_paths


def test_several_outputs_are_replaced_together_or_not_at_all(tmp_path):
    a, b = tmp_path / "a.exr", tmp_path / "b.png"
    a.write_bytes(b"old a")
    b.write_bytes(b"old b")
    with pytest.raises(RuntimeError), atomic_paths([a, b]) as (ta, tb):
        ta.write_bytes(b"new a")
        tb.write_bytes(b"new b")
        raise RuntimeError("the second writer failed")
    assert (a.read_bytes(), b.read_bytes()) == (b"old a", b"old b")
    with atomic_paths([a, b]) as (ta, tb):
        assert ta.suffix == ".exr" and tb.suffix == ".png"
        ta.write_bytes(b"new a")
        tb.write_bytes(b"new b")
    assert (a.read_bytes(), b.read_bytes()) == (b"new a", b"new b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.exr", "b.png"]


def test_every_target_is_checked_before_any_is_staged(tmp_path):
    a = tmp_path / "a.exr"
    a.write_bytes(b"old a")
    (tmp_path / "conf.png").mkdir()
    for targets, message in (([a, tmp_path / "conf.png"], "conf.png: it is a folder"),
                             ([a, tmp_path / "missing" / "x.png"], "does not exist"),
                             ([a, a], "must be different files")):
        with pytest.raises(InputError, match=message), atomic_paths(targets):
            pytest.fail("the block must not run")
        assert a.read_bytes() == b"old a"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.exr", "conf.png"]


def test_single_path_keeps_the_old_mode(tmp_path):
    p = tmp_path / "f.txt"
    p.write_text("old")
    p.chmod(0o640)
    with atomic_path(p) as tmp:
        tmp.write_text("new")
    assert p.read_text() == "new" and (p.stat().st_mode & 0o777) == 0o640
