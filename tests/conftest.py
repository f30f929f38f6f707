"""Shared fixtures; shared helpers and constants are in helpers.py."""

import pytest
from helpers import DATA


@pytest.fixture
def write_maze(tmp_path):
    """write_maze(content, name="m.txt") -> path: a maze file (str as UTF-8, or bytes)."""

    def write(content, name="m.txt"):
        path = tmp_path / name
        path.write_bytes(content.encode("utf-8") if isinstance(content, str) else content)
        return path

    return write


@pytest.fixture
def maze7():
    """The paper's 7x7 maze, loaded."""
    from tmaze.core.maze import load

    return load(DATA / "maze7x7.txt")


@pytest.fixture(autouse=True)
def full_colour_terminal(monkeypatch):
    """The TUI draws as in a true-colour terminal unless a test sets NO_COLOR or TERM itself (the
    shell running pytest may have TERM=xterm, which means 16 colours and the glyph drawing)."""
    monkeypatch.setenv("COLORTERM", "truecolor")
    monkeypatch.delenv("NO_COLOR", raising=False)
