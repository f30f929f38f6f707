"""The BFS walked in a child process beside the engine's build (tmaze.engine.bfs_child): its
numbers are the in-process walk's, a child that cannot answer leaves the walk to the parent, a
child no longer wanted is stopped, and a run that uses one gives the record it gives without."""

import numpy as np
import pytest

from tmaze.core import metrics
from tmaze.core.generate import generate
from tmaze.core.maze import from_grid
from tmaze.engine import bfs, bfs_child, runtime
from tmaze.engine.bfs_child import ReachInChild
from tmaze.learning import learner as learning
from tmaze.learning.learner import Learner, make_config


def no_walk_here(monkeypatch):
    """The parent's own walk fails: a right answer came from the child."""

    def refused(*args):
        raise AssertionError("walked in the parent")

    monkeypatch.setattr(bfs, "reach", refused)


def test_the_childs_numbers_are_the_walks_here(monkeypatch):
    rng = np.random.default_rng(7)
    cases = []
    for h, w in [(1, 2), (9, 130), (61, 77), (200, 150)]:
        grid = (rng.random((h, w)) < 0.6).astype(np.uint8)
        grid[0, 0] = grid[-1, -1] = 1
        free = [tuple(int(x) for x in rc) for rc in np.argwhere(grid)]
        goal, start = (free[i] for i in rng.integers(len(free), size=2))
        cases.append((grid, goal, start, bfs.reach(grid, goal, start)))
    maze = generate(301, 301, seed=3)
    cases.append((maze.grid, maze.goal, maze.start, bfs.reach(maze.grid, maze.goal, maze.start)))
    assert any(found[0] == -1 for *_, found in cases)  # a start cut off from the goal among them
    no_walk_here(monkeypatch)
    for grid, goal, start, found in cases:
        with ReachInChild(grid, goal, start) as child:
            assert child.result() == found, (grid.shape, goal, start)


@pytest.mark.parametrize(
    "script",
    [
        "import sys; sys.stdin.buffer.read(); print('many moves')",  # not two numbers
        "import sys; sys.stdin.buffer.read(); print('-5 3')",  # numbers that cannot be
        "import os; os._exit(3)",  # dies before reading its maze
    ],
)
def test_a_child_that_cannot_answer_leaves_the_walk_to_the_parent(monkeypatch, script):
    maze = generate(41, 41, seed=1)
    expected = bfs.reach(maze.grid, maze.goal, maze.start)
    monkeypatch.setattr(bfs_child, "CHILD", script + "  # {root}")
    with ReachInChild(maze.grid, maze.goal, maze.start) as child:
        assert child.result() == expected


def test_no_child_is_started_without_an_interpreter_or_a_free_goal(monkeypatch):
    maze = generate(21, 21, seed=2)
    walled = maze.grid.copy()
    walled[maze.goal] = 0
    with ReachInChild(walled, maze.goal, maze.start) as child:
        assert child._proc is None and child.result() == (-1, 0)
    monkeypatch.setattr(bfs_child.sys, "executable", "")
    with ReachInChild(maze.grid, maze.goal, maze.start) as child:
        assert child._proc is None
        assert child.result() == bfs.reach(maze.grid, maze.goal, maze.start)


def test_closing_stops_a_child_still_at_work(monkeypatch):
    monkeypatch.setattr(bfs_child, "CHILD", "import time; time.sleep(60)  # {root}")
    maze = generate(21, 21, seed=2)
    child = ReachInChild(maze.grid, maze.goal, maze.start)
    proc = child._proc
    child.close()
    assert proc.returncode is not None  # stopped and reaped, not left for 60 s
    child.close()  # twice is harmless


def test_a_run_whose_bfs_walks_in_a_child_stops_and_reports_as_without():
    """A maze with cells cut off from the goal: `until covered` waits for the reachable share
    the walk tells, not for 100 %, and the shortest path and coverage reported are the walk's,
    wherever it ran."""
    maze = generate(61, 61, seed=4)
    grid = np.zeros((61, 64), np.uint8)
    grid[:, :61] = maze.grid
    grid[:5, 63] = 1  # a strip behind two walls: it cannot reach the goal
    maze = from_grid(grid, start=maze.start, goal=maze.goal)
    config = make_config(
        heuristic="deadend",
        start="frontier",
        replay="respawn",
        episodes=10**5,
        max_moves=500,
        threads=1,
        agents=4,
        seed=5,
        until="covered",
    )

    def result():
        run = Learner(maze, config)
        for _ in run.run():
            pass
        r = run.result()
        return r.stop_reason, r.shortest_path_length, r.coverage_pct, r.path_length, r.optimal

    here = result()
    assert here[0] == "covered" and here[2] < 100.0 and here[4]
    monkeypatch = pytest.MonkeyPatch()
    with monkeypatch.context() as patch:
        patch.setattr(learning, "CHILD_BFS_CELLS", 0)
        patch.setattr(runtime, "started", lambda: False)
        patch.setattr(metrics, "reach", lambda m: pytest.fail("walked in the parent"))
        no_walk_here(patch)
        assert result() == here
