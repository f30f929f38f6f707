"""A big maze's BFS walked in a child process while a run's engine is first built
(tmaze.core.background, tmaze.learning.reach.CHILD_BFS_CELLS): the child's numbers are the walk's
here, a run that uses one stops and reports as a run without, and a child that cannot start
Taichi leaves the walk to the run."""

import json

import numpy as np
import pytest
from helpers import run

from tmaze.core import background, metrics
from tmaze.core.errors import EnvironmentFailure
from tmaze.core.generate import generate
from tmaze.core.maze import from_grid, save
from tmaze.engine import bfs, runtime
from tmaze.engine.grid_bits import open_bits
from tmaze.learning import reach
from tmaze.learning.learner import Learner, make_config


def test_the_walk_of_a_mazes_bits_in_a_child_is_the_walk_here():
    rng = np.random.default_rng(7)
    cases = []
    for h, w in [(1, 2), (9, 130), (61, 77), (200, 150)]:
        grid = (rng.random((h, w)) < 0.6).astype(np.uint8)
        grid[0, 0] = grid[-1, -1] = 1
        free = [tuple(int(x) for x in rc) for rc in np.argwhere(grid)]
        goal, start = (free[i] for i in rng.integers(len(free), size=2))
        cases.append((grid, goal, start))
    maze = generate(301, 301, seed=3)
    cases.append((maze.grid, maze.goal, maze.start))
    found = [bfs.reach(*case) for case in cases]
    assert any(steps == -1 for steps, _ in found)  # a start cut off from the goal among them
    walks = [
        background.start(bfs.reach_of_bits, open_bits(g), g.shape[1], goal, start)
        for g, goal, start in cases
    ]
    assert [walked() for walked in walks] == found


def _cut_off_maze():
    """A perfect maze and a strip behind two walls, which cannot reach the goal."""
    maze = generate(201, 201, seed=4)  # learned in several chunks
    grid = np.zeros((201, 204), np.uint8)
    grid[:, :201] = maze.grid
    grid[:, 203] = 1
    return from_grid(grid, start=maze.start, goal=maze.goal)


def _outcome(maze, until: str, events: list | None = None):
    """A one-thread frontier run's stop reason, shortest path, coverage, path and optimality;
    `events` gets a None per progress event."""
    config = make_config(
        heuristic="deadend",
        start="frontier",
        replay="respawn",
        episodes=10**7,
        max_moves=500,
        threads=1,
        agents=4,
        seed=5,
        until=until,
    )
    run = Learner(maze, config)
    for _ in run.run():
        if events is not None:
            events.append(None)
    r = run.result()
    return r.stop_reason, r.shortest_path_length, r.coverage_pct, r.path_length, r.optimal


def _bfs_in_child(monkeypatch, start):
    """Runs of this test take their BFS numbers from `start`(fn, *args), as a big maze's do."""
    monkeypatch.setattr(reach, "CHILD_BFS_CELLS", 0)
    monkeypatch.setattr(runtime, "started", lambda: False)
    monkeypatch.setattr(background, "start", start)
    monkeypatch.setattr(metrics, "reach", lambda m: pytest.fail("walked after the build"))


def test_a_run_whose_bfs_walks_in_a_child_stops_and_reports_as_without(monkeypatch):
    """A maze with cells cut off from the goal: `until covered` waits for the reachable share
    the walk tells, not for 100 %, and the shortest path and coverage reported are the walk's,
    wherever it ran."""
    maze = _cut_off_maze()
    here = _outcome(maze, "covered")
    assert here[0] == "covered" and here[2] < 100.0 and here[4]
    started = []
    start = background.start
    _bfs_in_child(monkeypatch, lambda fn, *a: started.append(fn) or start(fn, *a))
    assert _outcome(maze, "covered") == here
    assert started == [bfs.reach_of_bits]


class _SlowChild:
    """A background.Later whose child answers only after `polls` calls of ready() (never:
    None); each wait records how many progress events the run had given by then."""

    def __init__(self, fn, args, polls, events, waits):
        self._later = background.Later(fn, args, None)
        self._polls, self._events, self._waits = polls, events, waits

    def ready(self):
        if self._polls is None:
            return False
        self._polls -= 1
        return self._polls < 0

    def __call__(self):
        self._waits.append(len(self._events))
        return self._later()


@pytest.mark.parametrize(
    "until, polls", [("covered", None), ("optimal", 3)], ids=["never-ready", "late"]
)
def test_the_learning_goes_on_while_the_child_walks(monkeypatch, until, polls):
    """The learning starts without the child's numbers; a run stops only as it would with them
    (covered at the reachable share, not at the frontier's end; optimal once known), and a run
    whose child never answered waits for it only as it stops."""
    maze = _cut_off_maze()
    here = _outcome(maze, until)
    events, waits = [], []
    _bfs_in_child(monkeypatch, lambda fn, *a: _SlowChild(fn, a, polls, events, waits))
    assert _outcome(maze, until, events) == here
    assert len(waits) == 1 and waits[0] >= 1  # asked for after a progress event at least
    if polls is None:
        assert waits[0] == len(events) - 1  # as the run stopped, before its last event


def test_a_child_that_cannot_start_taichi_leaves_the_walk_to_the_run(monkeypatch):
    """The child's own trouble (its Taichi start failing for want of memory) is not the run's:
    the run walks the maze itself, after its build."""
    maze = generate(41, 41, seed=6)
    config = make_config(heuristic="deadend", episodes=50, max_moves=300, threads=1, seed=1)

    def failed(fn, *args):
        def walked():
            raise EnvironmentFailure("Taichi could not start: out of memory")

        return background.Later(walked, (), None)

    monkeypatch.setattr(reach, "CHILD_BFS_CELLS", 0)
    monkeypatch.setattr(runtime, "started", lambda: False)
    monkeypatch.setattr(background, "start", failed)
    run = Learner(maze, config)
    for _ in run.run():
        pass
    assert run.result().shortest_path_length == metrics.shortest_path_length(maze)


def test_train_starts_the_bfs_child_before_it_reads_the_maze(monkeypatch, tmp_path, capsys):
    """`tmaze train` on a big file starts the child first (tmaze.core.background.prepare), and
    the run's walk is the one that child makes: no second child, the same numbers."""
    maze = generate(41, 41, seed=2)
    path = tmp_path / "m.txt"
    save(maze, path)
    spawned = []
    spawn = background._spawn
    monkeypatch.setattr(background, "_spawn", lambda *warm: spawned.append(warm) or spawn(*warm))
    monkeypatch.setattr(reach, "CHILD_BFS_CELLS", 0)
    monkeypatch.setattr(runtime, "started", lambda: False)
    monkeypatch.setattr(metrics, "reach", lambda m: pytest.fail("walked after the build"))
    code, out, _ = run(["train", path, "--episodes", "200", "--json", "-q"], capsys)
    assert code == 0 and spawned == [("tmaze.engine.bfs:warm",)]
    assert background._prepared is None  # taken by the run
    assert json.loads(out)["shortest_path_length"] == metrics.shortest_path_length(maze)
