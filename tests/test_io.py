"""Atomic writes: the target is either the old file or the complete new one, never a torn one."""

import os

import pytest

from tmaze.errors import TmazeError
from tmaze.io import atomic_open, atomic_write


def test_atomic_write_text_and_bytes(tmp_path):
    path = tmp_path / "f.txt"
    atomic_write(path, "héllo\n")
    assert path.read_bytes() == "héllo\n".encode()
    atomic_write(path, b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"
    assert os.listdir(tmp_path) == ["f.txt"]
    # Permissions as a plain open() would give, not mkstemp's 0600.
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_exception_inside_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "f.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError), atomic_open(path) as f:
        f.write("new, half")
        raise RuntimeError("boom")
    assert path.read_text() == "old"
    assert os.listdir(tmp_path) == ["f.txt"]


def test_unwritable_places_are_user_errors(tmp_path):
    with pytest.raises(TmazeError, match="cannot write"):
        atomic_write(tmp_path / "missing" / "f.txt", "x")
    with pytest.raises(TmazeError, match="cannot write"):
        atomic_write(tmp_path, "x")  # a directory
    assert os.listdir(tmp_path) == []
    with pytest.raises(ValueError):
        with atomic_open(tmp_path / "f", "a"):
            pass
