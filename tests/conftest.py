"""Shared fixtures: keep this small; tests that need more build it themselves."""

from collections import deque
from pathlib import Path

import numpy as np
import pytest

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
DATA = TESTS / "data"
"""The maze files that ship with the paper's own code (tab-separated 0/1, no final newline)."""
PAPER_FILES = sorted(DATA.glob("maze*.txt"))
DESIGN_RECORD_KEYS = frozenset(
    {
        "episodes",
        "moves",
        "learning_time_s",
        "compile_time_s",
        "moves_per_s",
        "solved",
        "path_length",
        "shortest_path_length",
        "optimal",
        "coverage_pct",
        "pruned_actions",
        "config",
        "seed",
        "maze",
        "tmaze_version",
        "schema",
    }
)
"""The result names of ../shared/DESIGN.md that every record carries."""
RECORD_CONTEXT_KEYS = frozenset({"maze", "tmaze_version", "schema"})
"""Of those, the ones a record adds to a Result's own fields."""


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


def mask_reaches_goal(maze, mask):
    """(cells,) bool: the goal can be reached from the cell through the actions left in `mask` (a
    reverse BFS from the goal over the mask's edges; off-grid moves are never in a mask)."""
    h, w = maze.grid.shape
    mask = np.asarray(mask).ravel()
    goal = maze.goal[0] * w + maze.goal[1]
    step = (-w, w, -1, 1)
    seen = np.zeros(h * w, bool)
    seen[goal] = True
    queue = deque([goal])
    while queue:
        t = queue.popleft()
        for a in range(4):
            s = t - step[a]  # s --a--> t
            if 0 <= s < h * w and not seen[s] and mask[s] >> a & 1:
                seen[s] = True
                queue.append(s)
    return seen


@pytest.fixture(autouse=True)
def full_colour_terminal(monkeypatch):
    """The TUI draws as in a true-colour terminal unless a test sets NO_COLOR or TERM itself (the
    shell running pytest may have TERM=xterm, which means 16 colours and the glyph drawing)."""
    monkeypatch.setenv("COLORTERM", "truecolor")
    monkeypatch.delenv("NO_COLOR", raising=False)
