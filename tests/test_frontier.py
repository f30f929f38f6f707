"""Frontier starts: every episode starts at a cell next to the learned region, read from the
learner's own values. Reference values come from BFS (tmaze.core.metrics), never from the
learner."""

import numpy as np
import pytest
from helpers import ROOT, learn

from tmaze.core import metrics
from tmaze.core.errors import TmazeError
from tmaze.core.generate import generate
from tmaze.core.maze import from_grid, load
from tmaze.core.metrics import UNKNOWN, initial_mask
from tmaze.learning.learner import Learner, make_config

FRONTIER = dict(start="frontier", replay="respawn", max_moves=1000)


def learn_frontier(maze, **options):
    """A Learner of frontier starts (FRONTIER, then `options`) run to the end."""
    return learn(maze, chunk_s=0.01, **{**FRONTIER, **options})


def best_d(learner):
    """(cells,) least learned D over the available actions (UNKNOWN where nothing is learned)."""
    p = learner.policy()
    value = p.value.reshape(-1, 4)
    bits = ((p.mask.ravel()[:, None] >> np.arange(4)) & 1).astype(bool)
    return np.where(bits, value, UNKNOWN).min(axis=1)


def bfs(maze):
    return metrics.bfs_distances(maze.grid, maze.goal).ravel()


def others(maze):
    """(cells,) bool: free cells but the goal."""
    free = np.asarray(maze.grid, bool).ravel().copy()
    free[maze.goal[0] * maze.width + maze.goal[1]] = False
    return free


@pytest.mark.parametrize("heuristic", ["default", "deadend"])
def test_a_tree_is_covered_with_every_value_its_bfs_distance(heuristic):
    # In a tree a cell is valued only through its parent, so at coverage (the run's stop: the
    # frontier is empty) every cell's value is already its exact distance.
    maze = generate(41, 41, kind="perfect", seed=3)
    learner = learn_frontier(maze, heuristic=heuristic, until="covered", episodes=10**9)
    r = learner.result()
    assert r.stop_reason == "covered" and r.coverage_pct == 100.0
    assert np.array_equal(best_d(learner)[others(maze)], bfs(maze)[others(maze)] - 1)
    assert r.optimal


def test_loops_converge_to_bfs_distances_after_coverage():
    # Braided: a cell may first be valued through a detour. Once the frontier is empty the run goes
    # on from uniform starts, and the values converge to the BFS distances (episodes to the goal:
    # the updates along whole walks carry improvements far in few episodes).
    maze = load(ROOT / "mazes" / "braid31.txt")
    assert metrics.edge_count(maze.grid) > maze.free_cells - 1  # it has loops
    learner = learn_frontier(maze, heuristic="deadend", episodes=4000, replay="off")
    r = learner.result()
    assert r.stop_reason == "budget" and r.coverage_pct == 100.0
    assert np.array_equal(best_d(learner)[others(maze)], bfs(maze)[others(maze)] - 1)


def test_frontier_covers_a_perfect_maze_with_few_moves_per_cell():
    # Not a timing test: the count of moves is what frontier starts buy. Varied starts spend
    # hundreds of moves per cell here (bench/README.md); frontier starts a few tens at most.
    maze = load(ROOT / "mazes" / "perfect101.txt")
    learner = learn_frontier(maze, heuristic="deadend", until="covered", episodes=10**9)
    r = learner.result()
    assert r.coverage_pct == 100.0
    assert r.moves / (maze.free_cells - 1) < 60


def walled_off_maze():
    """A 9 x 13 maze: the left room holds the start and the goal; the right room is cut off."""
    g = np.zeros((9, 13), np.uint8)
    g[1:8, 1:6] = 1
    g[1:8, 7:12] = 1
    return from_grid(g, start=(1, 1), goal=(7, 5))


@pytest.mark.parametrize(
    ("until", "reason"), [("budget", "frontier_empty"), ("covered", "covered")]
)
def test_an_empty_frontier_with_cells_left_stops_the_run_and_says_so(until, reason):
    # `until covered` holds once the cells that can reach the goal are covered; without it the
    # empty frontier says that what is left cannot reach the goal
    maze = walled_off_maze()
    learner = Learner(maze, make_config(**FRONTIER, until=until, episodes=10**6))
    progress = list(learner.run(chunk_s=0.01))
    r = learner.result()
    assert r.stop_reason == reason
    reachable = 5 * 7 - 1
    assert r.coverage_pct == pytest.approx(100.0 * reachable / (maze.free_cells - 1))
    assert progress[-1].done
    # every cell that can reach the goal has a value, the length of a path the agents walked (so
    # at least its distance; the run stops once all have one, not once they are shortest); the
    # others have none
    d, b = bfs(maze), best_d(learner)
    assert np.all(b[d > 0] < UNKNOWN) and np.all(b[d > 0] >= d[d > 0] - 1)
    assert np.all(b[others(maze) & (d < 0)] == UNKNOWN)


def test_the_frontier_stop_is_printed_by_train(tmp_path, capsys):
    from tmaze.cli import main
    from tmaze.core.maze import save

    path = tmp_path / "walled.txt"
    save(walled_off_maze(), path)
    code = main(
        [
            "train",
            str(path),
            "--start-cell",
            "1,1",
            "--goal-cell",
            "7,5",
            "--start",
            "frontier",
            "--replay",
            "--episodes",
            "1000000",
            "-q",
        ]
    )
    assert code == 0
    assert "frontier_empty" in capsys.readouterr().out


def test_frontier_buffer_is_exactly_the_unvalued_cells_next_to_valued_ones():
    # The engine keeps the frontier incrementally, a segment per worker thread; after each chunk
    # their entries must be the definition computed here from the values alone.
    maze = generate(201, 201, kind="perfect", seed=2, braid=0.3)
    config = make_config(
        **FRONTIER, heuristic="deadend", until="covered", episodes=10**9, threads=2
    )
    learner = Learner(maze, config)
    h, w = maze.grid.shape
    goal = maze.goal[0] * w + maze.goal[1]
    checked = 0
    for _ in learner.run(chunk_s=0.0005):
        valued = best_d(learner) < UNKNOWN
        valued[goal] = True
        mask = learner.policy().mask.ravel()
        nxt = np.arange(h * w)[:, None] + np.array([-w, w, -1, 1])
        bits = ((mask[:, None] >> np.arange(4)) & 1).astype(bool)
        into_valued = (bits & valued[np.clip(nxt, 0, h * w - 1)]).any(axis=1)
        expected = set(np.flatnonzero(~valued & into_valued).tolist())
        cells = learner._engine.frontier_cells()
        assert cells.size == len(expected) and set(cells.tolist()) == expected  # each cell once
        checked += 1
    assert checked > 3


def test_frontier_refuses_the_greedy_heuristic():
    with pytest.raises(TmazeError, match="fixed start"):
        make_config(start="frontier", heuristic="greedy")


def test_initial_frontier_is_the_goal_s_neighbours():
    maze = generate(21, 21, kind="perfect", seed=0)
    learner = Learner(maze, make_config(**FRONTIER, episodes=0))
    list(learner.run())
    w = maze.width
    goal = maze.goal[0] * w + maze.goal[1]
    mask = initial_mask(maze.grid)
    into_goal = {
        goal + d
        for a, d in enumerate((-w, w, -1, 1))
        if 0 <= goal + d < mask.size and mask[goal + d] >> (a ^ 1) & 1
    }
    assert set(learner._engine.frontier_cells().tolist()) == into_goal


@pytest.mark.parametrize(
    ("threads", "agents", "cells", "expected"),
    [
        (2, 8, 4001 * 4001, 2),
        (8, 3, 4001 * 4001, 3),
        (64, 64, 16001 * 16001, 7),
        (64, 64, 2**31, 1),
    ],
)
def test_frontier_segments_leave_the_kernels_indices_in_int32(threads, agents, cells, expected):
    # a worker a thread (at most one per agent), each with a frontier segment of the maze's cells:
    # no more workers than keep the buffer's last index below 2^31
    from tmaze.engine.async_engine import workers
    from tmaze.learning.learner import engine_params

    params = engine_params(make_config(**FRONTIER, threads=threads, agents=agents))
    assert workers(params, cells) == expected
    assert (workers(params, cells) + 1) * cells < 2**31 or expected == 1
