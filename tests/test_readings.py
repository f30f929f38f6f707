"""One path-and-coverage computation (tmaze.engine.readings) for both engines: the Learner's
result, a packed run's outcome and the readings of the same arrays agree, and all of them agree
with metrics' numpy definitions (first best action, a cycle never reaches the goal, coverage over
the free cells but the goal), in exact and float mode."""

import numpy as np
import pytest
from helpers import DATA, learn, numpy_coverage_pct, numpy_covered, successor_distances

from tmaze.core import metrics
from tmaze.core.generate import generate
from tmaze.core.maze import from_grid, load
from tmaze.core.metrics import MASK_BITS, UNKNOWN, initial_mask
from tmaze.engine import readings
from tmaze.engine.layout import stored
from tmaze.engine.packed import PackedEngine
from tmaze.learning.learner import make_config
from tmaze.learning.many_runs import PackedRuns, RunRequest, packed_run


def cell(maze, rc) -> int:
    return rc[0] * maze.width + rc[1]


def numpy_outcome(maze, value, mask, exact: bool):
    """(path length or None, coverage %) by metrics' numpy definitions: a Python walk that stops
    at a repeated cell, coverage by pointer doubling over the greedy actions."""
    w, goal = maze.width, cell(maze, maze.goal)
    actions = metrics.greedy_actions(metrics.scores(value, exact), mask)
    covered = numpy_covered(actions, w, goal)
    path = metrics.greedy_path(actions, w, cell(maze, maze.start), goal, maze.free_cells)
    length = len(path) - 1 if path[-1] == goal else None
    return length, numpy_coverage_pct(covered, maze.grid, goal)


def as_stored(value):
    """Values as the engines store them: exact D less UNKNOWN (tmaze.engine.layout.stored)."""
    return stored(value) if value.dtype == np.int32 else value


def readings_outcome(maze, value, mask):
    """(path length or None, coverage %) of numpy arrays through tmaze.engine.readings."""
    value = as_stored(value)
    w, start, goal = maze.width, cell(maze, maze.start), cell(maze, maze.goal)
    path = readings.greedy_path(
        value, mask, start, goal, w, np.empty(maze.free_cells + 1, np.int32)
    )
    covered = readings.covered_cells(value, mask, goal, w)
    return readings.path_length(path, goal), readings.coverage_pct(covered, maze.free_cells)


def packed_outcome(maze, value, mask):
    """The same through the packed engine's in-place reading of a run holding these arrays."""
    value = as_stored(value)
    config = make_config(alpha=1.0 if value.dtype == np.int32 else 0.5, agents=1)
    run = packed_run(maze, config)
    available = MASK_BITS[mask].ravel()
    run.initial["value"] = np.where(available, value, run.initial["value"])  # walls stay walls
    run.initial["mask"] = mask
    engine = PackedEngine(1)
    engine.add(packed_run(maze, config))  # another run first: this one's cells do not start at 0
    engine.add(run)
    ((length, covered),) = engine.outcomes([run])
    return length, readings.coverage_pct(covered, maze.free_cells)


LOOPY = generate(25, 25, "perfect", 4, braid=0.6)
CONFIGS = {
    "exact": dict(episodes=40, start="varied"),
    "exact-deadend": dict(episodes=40, start="varied", heuristic="deadend"),
    "float": dict(episodes=40, start="varied", alpha=0.5),
    "float-deadend": dict(episodes=40, start="varied", alpha=0.5, heuristic="deadend"),
}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_a_learners_result_is_the_packed_outcome_of_its_arrays(name):
    """A run learned part way (some cells covered, some not): the Learner's path length and
    coverage, the readings of its arrays (raw in the engine and as handed out) and the numpy
    definitions are one answer."""
    config = dict(CONFIGS[name], agents=1, threads=1, max_moves=3000, seed=5)
    learner = learn(LOOPY, **config)
    r = learner.result()
    assert 0 < r.coverage_pct < 100  # part way: the rules have cells of both kinds to tell
    value, mask = learner.values().ravel(), learner.mask().ravel()
    expected = (r.path_length, r.coverage_pct)
    assert readings_outcome(LOOPY, value, mask) == expected
    assert packed_outcome(LOOPY, value, mask) == expected
    assert numpy_outcome(LOOPY, value, mask, learner.exact) == expected
    engine = learner._started_engine()
    assert readings.coverage_pct(engine.covered_cells(), LOOPY.free_cells) == r.coverage_pct


@pytest.mark.parametrize("name", list(CONFIGS))
def test_a_packed_runs_outcome_is_the_numpy_definitions_of_its_arrays(name):
    config = make_config(**CONFIGS[name], agents=4, max_moves=3000, seed=6)
    (done,) = PackedRuns([RunRequest(LOOPY, config)], threads=1).run()
    r = done.result
    assert 0 < r.coverage_pct < 100
    expected = (r.path_length, r.coverage_pct)
    assert numpy_outcome(LOOPY, done.value, done.mask, config.exact) == expected
    assert readings_outcome(LOOPY, done.value, done.mask) == expected
    assert packed_outcome(LOOPY, done.value, done.mask) == expected


@pytest.mark.parametrize("until", ["covered", "budget"])
def test_a_packed_frontier_runs_count_of_valued_cells_is_the_scan(until):
    """Runs that keep a count of their valued cells report coverage from it: it equals the
    parallel count over the arrays, and the numpy walk."""
    maze = load(DATA / "maze31x31.txt")
    options = dict(start="frontier", heuristic="deadend", replay="trail")
    config = make_config(**options, until=until, episodes=40, agents=4, seed=2)
    (done,) = PackedRuns([RunRequest(maze, config)], threads=1).run()
    r = done.result
    goal = cell(maze, maze.goal)
    scanned = readings.covered_cells(as_stored(done.value), done.mask, goal, maze.width)
    assert readings.coverage_pct(scanned, maze.free_cells) == r.coverage_pct
    assert numpy_outcome(maze, done.value, done.mask, True) == (r.path_length, r.coverage_pct)


def ring_maze():
    """A 3 x 3 ring of free cells around a wall, a corridor from it to the goal: a greedy policy
    can go round the ring for ever."""
    grid = np.array(
        [
            [0, 0, 0, 0, 0, 0, 0],
            [0, 1, 1, 1, 0, 0, 0],
            [0, 1, 0, 1, 1, 1, 0],
            [0, 1, 1, 1, 0, 1, 0],
            [0, 0, 0, 0, 0, 1, 0],
            [0, 0, 0, 0, 0, 0, 0],
        ]
    )
    return from_grid(grid, start=(1, 1), goal=(4, 5))


def float_policy(maze, towards: dict) -> np.ndarray:
    """Float Q with value 1 on one action per listed cell ({(r, c): action}), 0 elsewhere."""
    value = np.zeros((maze.height * maze.width, 4))
    for rc, a in towards.items():
        value[cell(maze, rc), a] = 1.0
    return value.ravel()


UP, DOWN, LEFT, RIGHT = range(4)


def test_a_float_cycle_never_reaches_the_goal():
    """Greedy actions round the ring (1,1) -> (1,2) -> (1,3) -> (2,3) -> (3,3) -> (3,2) -> (3,1)
    -> (1,1): the start's path cycles; (2,4) and (2,5) lead to the goal. The kernel walks the cycle
    to the move limit, the numpy walk stops at the repeated cell: neither reaches the goal."""
    maze = ring_maze()
    ring = {(1, 1): RIGHT, (1, 2): RIGHT, (1, 3): DOWN, (2, 3): DOWN, (3, 3): LEFT}
    ring |= {(3, 2): LEFT, (3, 1): UP, (2, 1): UP}
    value = float_policy(maze, ring | {(2, 4): RIGHT, (2, 5): DOWN, (3, 5): DOWN})
    mask = initial_mask(maze.grid)
    expected = (None, 100.0 * 3 / (maze.free_cells - 1))  # (2,4), (2,5), (3,5)
    assert numpy_outcome(maze, value, mask, False) == expected
    assert readings_outcome(maze, value, mask) == expected
    assert packed_outcome(maze, value, mask) == expected
    # and the walk itself: round the ring to the limit
    start, goal = cell(maze, maze.start), cell(maze, maze.goal)
    path = readings.greedy_path(value, mask, start, goal, maze.width, np.empty(20, np.int32))
    assert path.size == 20 and path[8] == start
    # a tie at (2,3), down and right: the first best action (down) keeps the cycle
    value = value.reshape(-1, 4)
    value[cell(maze, (2, 3)), RIGHT] = 1.0
    assert readings_outcome(maze, value.ravel(), mask) == expected
    assert packed_outcome(maze, value.ravel(), mask) == expected
    assert numpy_outcome(maze, value.ravel(), mask, False) == expected
    # right the better: the whole ring drains to the goal
    value[cell(maze, (2, 3)), RIGHT] = 2.0
    assert readings_outcome(maze, value.ravel(), mask) == (7, 100.0)
    assert packed_outcome(maze, value.ravel(), mask) == (7, 100.0)
    assert numpy_outcome(maze, value.ravel(), mask, False) == (7, 100.0)


@pytest.mark.parametrize("exact", [True, False], ids=["exact", "float"])
def test_random_values_with_ties_and_pruned_actions(exact):
    """Values with many ties and a mask with actions removed: paths from many cells and the
    coverage walk agree with the numpy definitions, cycles and dead ends included."""
    rng = np.random.default_rng(3)
    maze = generate(21, 21, "paper", 8)
    w, goal = maze.width, cell(maze, maze.goal)
    cells = maze.height * w
    removed = (rng.random((cells, 4)) < 0.03) << np.arange(4)
    mask = initial_mask(maze.grid) & ~removed.sum(axis=1).astype(np.uint8)
    # actions toward the goal mostly better, with noise: paths that get there, cycles, dead ends
    d = metrics.bfs_distances(maze.grid, maze.goal).ravel()
    toward = successor_distances(maze) < d[:, None]
    level = 2 * toward + rng.integers(0, 2, (cells, 4))  # ties among either kind
    lost = rng.random(cells) < 0.05  # cells whose values point anywhere
    level[lost] = rng.integers(0, 4, (int(lost.sum()), 4))
    if exact:
        value = (8 - level).astype(np.int32)
        value[rng.random((cells, 4)) < 0.03] = UNKNOWN
    else:
        value = level / 4.0
    value = value.ravel()
    actions = metrics.greedy_actions(metrics.scores(value, exact), mask)
    free = np.flatnonzero(maze.grid.ravel())
    raw = as_stored(value)
    for start in free:
        path = readings.greedy_path(raw, mask, start, goal, w, np.empty(free.size + 1, np.int32))
        walked = metrics.greedy_path(actions, w, start, goal, maze.free_cells)
        assert readings.path_length(path, goal) == (len(walked) - 1 if walked[-1] == goal else None)
        assert list(path[: len(walked)]) == walked
    # the start's path and the coverage alike through either engine's reading
    assert packed_outcome(maze, value, mask) == readings_outcome(maze, value, mask)
    covered = numpy_covered(actions, w, goal)
    reached = int(np.count_nonzero(covered[free])) - 1  # less the goal
    assert 0 < reached < free.size - 1
    from tmaze.engine import reading_kernels  # the walk's count, in either mode

    state = np.zeros(cells, np.uint8)
    assert reading_kernels.count_covered(raw, mask, state, goal, w, exact) == reached
    if not exact:
        assert readings.covered_cells(value, mask, goal, w) == reached


def test_in_exact_mode_the_valued_cells_are_the_cells_whose_walk_reaches_the_goal():
    """The exact mode's coverage counts valued cells, not walks: on learned D values the two are
    the same cells (each greedy step goes to a strictly smaller D)."""
    learner = learn(LOOPY, episodes=40, start="varied", agents=4, threads=2, seed=9)
    from tmaze.engine import reading_kernels

    value, mask = as_stored(learner.values().ravel()), learner.mask().ravel()
    goal = cell(LOOPY, LOOPY.goal)
    state = np.zeros(mask.size, np.uint8)
    walked = reading_kernels.count_covered(value, mask, state, goal, LOOPY.width, True)
    assert 0 < walked == readings.covered_cells(value, mask, goal, LOOPY.width)
