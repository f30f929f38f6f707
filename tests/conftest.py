"""Shared fixtures: keep this small; tests that need more build it themselves."""

from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
DATA = TESTS / "data"
"""The maze files that ship with the paper's own code (tab-separated 0/1, no final newline)."""
PAPER_FILES = sorted(DATA.glob("maze*.txt"))


@pytest.fixture
def write_maze(tmp_path):
    """write_maze(content, name="m.txt") -> path: a maze file (str as UTF-8, or raw bytes) in tmp_path."""
    def write(content, name="m.txt"):
        path = tmp_path / name
        path.write_bytes(content.encode("utf-8") if isinstance(content, str) else content)
        return path
    return write


@pytest.fixture
def maze7():
    """The paper's 7x7 maze, loaded."""
    from tmaze.maze import load

    return load(DATA / "maze7x7.txt")
