"""Learning outcomes: converged values, the paper's heuristics, dead-end pruning, coverage, agent
counts, replay, and mazes whose paths are far longer than float32 can value.

Reference values come from BFS (tmaze.core.metrics), never from the learner: with learning rate 1
the converged Q of a state-action is reward * gamma^d(s'), so the best action of a cell s is worth
reward * gamma^(d(s) - 1), and the exact mode's integer D(s, a) is d(s').
"""

import time
from collections import deque

import numpy as np
import pytest
from helpers import (
    DATA,
    DESIGN_RECORD_KEYS,
    PAPER_FILES,
    RECORD_CONTEXT_KEYS,
    learn,
    mask_reaches_goal,
    numpy_coverage_pct,
    numpy_covered,
    successor_distances,
)

from tmaze.core import metrics
from tmaze.core.generate import generate
from tmaze.core.maze import from_grid, load
from tmaze.core.metrics import UNKNOWN, initial_mask, pruned_cells
from tmaze.learning.learner import Learner, make_config

STEP_RC = ((-1, 0), (1, 0), (0, -1), (0, 1))  # actions 0 up, 1 down, 2 left, 3 right


def cell(maze, rc):
    return rc[0] * maze.width + rc[1]


def greedy_path_cells(learner):
    """Cell indices of the learner's greedy path from the start (the goal last if it gets there)."""
    m = learner.maze
    return [cell(m, rc) for rc in learner.policy().path(m, m.start)]


def best_q(learner):
    """(cells,) max Q over the actions of each cell (0 where nothing is known)."""
    return learner.q_values().reshape(-1, 4).max(axis=1)


def expected_best_q(maze, config):
    """(cells,) reward * gamma^(d - 1): the converged max Q of every cell (d = BFS distance)."""
    d = metrics.bfs_distances(maze.grid, maze.goal).ravel().astype(np.float64)
    return config.reward * config.gamma ** (d - 1)


def covered_by_walk(learner):
    m = learner.maze
    return numpy_covered(learner.policy().actions(), m.width, cell(m, m.goal))


def toward_goal_actions(maze):
    """(cells, 4) bool: the action leads one step closer to the goal (on a shortest path)."""
    d = metrics.bfs_distances(maze.grid, maze.goal).ravel()
    nd = successor_distances(maze)
    return (nd >= 0) & (nd == d[:, None] - 1) & (d[:, None] > 0)


def prunable_cells(maze):
    """(H, W) bool: the cells dead-end pruning can cut off, computed on the graph: peel leaves (free
    cells with one free neighbour left) repeatedly, never the goal. A peeled cell d loses the
    action into it from its last neighbour n, unless n is the goal (the goal never acts)."""
    free = np.asarray(maze.grid, bool)
    h, w = free.shape

    def neighbours(rc):
        for dr, dc in STEP_RC:
            r, c = rc[0] + dr, rc[1] + dc
            if 0 <= r < h and 0 <= c < w and free[r, c]:
                yield (r, c)

    alive = {(int(r), int(c)) for r, c in zip(*np.nonzero(free), strict=True)}
    degree = {rc: sum(1 for _ in neighbours(rc)) for rc in alive}
    queue = deque(rc for rc in alive if rc != maze.goal and degree[rc] == 1)
    out = np.zeros((h, w), bool)
    while queue:
        d = queue.popleft()
        alive.discard(d)
        (n,) = [x for x in neighbours(d) if x in alive]
        degree[n] -= 1
        if n != maze.goal:
            out[d] = True
            if degree[n] == 1:
                queue.append(n)
    return out


BRAIDED = generate(15, 15, kind="perfect", seed=3, braid=0.5)
"""A generated maze with loops (half its dead ends knocked through)."""


def small_mazes():
    mazes = [
        load(DATA / "maze7x7.txt"),
        load(DATA / "maze11x11.txt"),
        load(DATA / "maze15x15MultiSol.txt"),
        BRAIDED,
    ]
    assert not metrics.is_perfect(mazes[2].grid) and not metrics.is_perfect(BRAIDED.grid)
    return mazes


SMALL = small_mazes()
SMALL_IDS = ["7x7", "11x11", "15x15MultiSol", "braided15"]


# --------------------------------------------------------------------------------------------------
# Shared runs: each learner runs once per module and several tests read it.


@pytest.fixture(scope="module")
def paper_runs():
    """{(file name, heuristic): Learner} for the paper's own maze files, Table I, fixed start."""
    runs = {}
    for path in PAPER_FILES:
        maze = load(path)
        for heuristic in ("default", "greedy", "deadend"):
            runs[path.name, heuristic] = learn(maze, preset="table1", heuristic=heuristic, seed=1)
    return runs


@pytest.fixture(scope="module")
def varied_runs():
    """{(maze index, alpha): Learner}: varied start, 3000 episodes, on the small mazes."""
    return {
        (i, alpha): learn(m, start="varied", episodes=3000, alpha=alpha, seed=2)
        for i, m in enumerate(SMALL)
        for alpha in (1.0, 0.5)
    }


# --------------------------------------------------------------------------------------------------
# Converged values


@pytest.mark.parametrize("index", range(len(SMALL)), ids=SMALL_IDS)
def test_converged_q_on_the_greedy_path_is_reward_times_gamma_to_the_bfs_distance(index):
    """Fixed start, Table I: every cell the greedy path leaves from has max Q = 100 gamma^(d-1)."""
    maze = SMALL[index]
    learner = learn(maze, preset="table1", seed=3)
    path = greedy_path_cells(learner)
    assert path[-1] == cell(maze, maze.goal)
    cells = np.array(path[:-1])
    expected = expected_best_q(maze, learner.config)
    np.testing.assert_allclose(best_q(learner)[cells], expected[cells], rtol=1e-6, atol=0)
    # in exact mode the stored integer is the distance itself
    d = metrics.bfs_distances(maze.grid, maze.goal).ravel()
    value = learner.policy().value.reshape(-1, 4)
    assert np.array_equal(value[cells].min(axis=1), d[cells] - 1)


@pytest.mark.parametrize("index", range(len(SMALL)), ids=SMALL_IDS)
def test_varied_start_converges_every_cell(varied_runs, index):
    """Varied start: every cell reaches the goal greedily and its max Q is 100 gamma^(d-1)."""
    maze = SMALL[index]
    learner = varied_runs[index, 1.0]
    assert learner.result().coverage_pct == 100.0
    free = maze.grid.ravel().astype(bool)
    free[cell(maze, maze.goal)] = False
    covered = covered_by_walk(learner)
    assert covered[free].all()
    expected = expected_best_q(maze, learner.config)
    np.testing.assert_allclose(best_q(learner)[free], expected[free], rtol=1e-6, atol=0)


@pytest.mark.parametrize("index", range(len(SMALL)), ids=SMALL_IDS)
def test_float_mode_never_exceeds_the_fixed_point_and_converges_on_the_path(varied_runs, index):
    """alpha = 0.5 (eq. 1, float Q): every Q stays at or below reward * gamma^d(s'); on the greedy
    path from the start it has converged to the same values as exact mode (float32 tolerance)."""
    maze = SMALL[index]
    learner = varied_runs[index, 0.5]
    assert not learner.policy().exact
    q = learner.q_values().reshape(-1, 4)
    nd = successor_distances(maze)
    bound = np.where(nd >= 0, learner.config.reward * learner.config.gamma ** nd.astype(float), 0.0)
    assert np.all(q <= bound * (1 + 1e-12))
    assert np.all(q >= 0)
    path = greedy_path_cells(learner)
    assert path[-1] == cell(maze, maze.goal)
    assert len(path) - 1 == metrics.shortest_path_length(maze)
    cells = np.array(path[:-1])
    np.testing.assert_allclose(
        best_q(learner)[cells], expected_best_q(maze, learner.config)[cells], rtol=1e-6, atol=0
    )


# --------------------------------------------------------------------------------------------------
# The paper's heuristics on the paper's own mazes (Table I: 10000 episodes, 100000 max moves)


@pytest.mark.parametrize("path", PAPER_FILES, ids=lambda p: p.name)
@pytest.mark.parametrize("heuristic", ["default", "deadend"])
def test_default_and_deadend_learn_the_shortest_path_within_table1(paper_runs, path, heuristic):
    r = paper_runs[path.name, heuristic].result()
    assert r.stop_reason == "budget"
    assert r.episodes == 10000
    assert r.solved and r.optimal
    assert r.path_length == r.shortest_path_length == metrics.shortest_path_length(load(path))


@pytest.mark.parametrize("path", PAPER_FILES, ids=lambda p: p.name)
def test_greedy_stops_before_the_budget_with_a_path_to_the_goal(paper_runs, path):
    learner = paper_runs[path.name, "greedy"]
    r = learner.result()
    assert r.stop_reason == "greedy"
    assert 1 <= r.episodes < 10000
    assert r.solved
    maze = learner.maze
    route = learner.policy().path(maze, maze.start)
    assert route[0] == maze.start and route[-1] == maze.goal
    assert r.path_length == len(route) - 1 >= r.shortest_path_length


# --------------------------------------------------------------------------------------------------
# Dead-end pruning

# A main corridor along row 1 from S to G; the start sits in a 2x2 block (a tiny loop), so no
# corridor cell ever becomes a dead end. Two dead-end branches hang below: A (a chain of 4 cells)
# and B (a forked branch of 5 cells).
HAND_DRAWN = """
#############
#S.........G#
#..##A###B###
####AA#BBB###
####A###B####
#############
"""


def hand_drawn():
    rows = [line for line in HAND_DRAWN.strip().splitlines()]
    grid = np.array([[ch != "#" for ch in row] for row in rows], dtype=np.uint8)

    def find(ch):
        return [(r, c) for r, row in enumerate(rows) for c, x in enumerate(row) if x == ch]

    maze = from_grid(grid, start=find("S")[0], goal=find("G")[0], source="hand-drawn")
    branches = np.zeros(grid.shape, bool)
    for rc in find("A") + find("B"):
        branches[rc] = True
    return maze, branches


def test_hand_drawn_branches_are_the_prunable_cells():
    """The graph peel used below agrees with the drawing (guards the helper itself)."""
    maze, branches = hand_drawn()
    assert np.array_equal(prunable_cells(maze), branches)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_deadend_prunes_exactly_the_branches_of_a_hand_drawn_maze(seed):
    maze, branches = hand_drawn()
    learner = learn(maze, preset="table1", heuristic="deadend", seed=seed)
    r = learner.result()
    mask = learner.policy().mask.ravel()
    assert np.array_equal(pruned_cells(maze.grid, mask), branches)
    # exactly one action removed per branch cell: the one leading into it from its parent
    removed = initial_mask(maze.grid) & ~mask
    assert r.pruned_actions == int(branches.sum()) == sum(bin(int(b)).count("1") for b in removed)
    into = np.zeros(maze.grid.shape, bool)
    for s in np.flatnonzero(removed):
        for a in range(4):
            if removed[s] >> a & 1:
                dr, dc = STEP_RC[a]
                into[s // maze.width + dr, s % maze.width + dc] = True
    assert np.array_equal(into, branches)
    # (count and targets together: every removed action leads into a branch cell, none elsewhere)
    kept = ((mask[:, None] >> np.arange(4)) & 1).astype(bool)
    assert kept[toward_goal_actions(maze)].all()
    assert r.optimal and r.path_length == 10
    assert mask_reaches_goal(maze, mask)[maze.grid.ravel().astype(bool)].all()


@pytest.mark.parametrize("episodes", [1, 5, 20, 100])
def test_deadend_pruning_is_a_subset_of_the_branches_at_every_point(episodes):
    """Early on only part of each branch is peeled, never anything else; checked on every
    snapshot of the run."""
    maze, branches = hand_drawn()
    learner = Learner(maze, make_config(heuristic="deadend", episodes=episodes, seed=episodes))
    seen = 0
    for p in learner.run(chunk_s=0.001, snapshot=True):
        assert not (p.snapshot.pruned & ~branches).any()
        assert p.snapshot.pruned.sum() == p.pruned_actions
        seen += 1
    assert seen >= 1
    assert not (pruned_cells(maze.grid, learner.policy().mask.ravel()) & ~branches).any()


@pytest.mark.parametrize(
    "maze",
    [
        BRAIDED,
        load(DATA / "maze15x15MultiSol.txt"),
        generate(21, 21, kind="paper", seed=2),
        load(DATA / "maze11x11.txt"),
    ],
    ids=["braided15", "15x15MultiSol", "paper21", "perfect11x11"],
)
def test_deadend_on_mazes_with_loops_prunes_only_dead_ends(maze):
    """Fixed start (Table I): pruned cells are a subset of the graph's dead-end branches; no action
    on any shortest path toward the goal is removed; every cell still reaches the goal through the
    mask. Varied start (everything explored): the pruned cells are exactly the dead-end branches."""
    expected = prunable_cells(maze)
    toward = toward_goal_actions(maze)
    free = maze.grid.ravel().astype(bool)
    for start, episodes in (("fixed", 10000), ("varied", 5000)):
        learner = learn(maze, heuristic="deadend", start=start, episodes=episodes, seed=4)
        mask = learner.policy().mask.ravel()
        pruned = pruned_cells(maze.grid, mask)
        assert not (pruned & ~expected).any()
        kept = ((mask[:, None] >> np.arange(4)) & 1).astype(bool)
        assert kept[toward].all()
        assert mask_reaches_goal(maze, mask)[free].all()
        assert learner.result().optimal
        if start == "varied":
            assert np.array_equal(pruned, expected)
    assert expected.any()


# --------------------------------------------------------------------------------------------------
# Fixed vs varied start (Table II: 5000 episodes, 50000 max moves, decay 0.001)


def test_varied_start_covers_the_11x11_maze_and_fixed_start_covers_less():
    """With a fixed start no episode ever visits the cells behind the goal (an episode ends there),
    so they never learn a value; varied starts reach every cell."""
    maze = load(DATA / "maze11x11.txt")
    for seed in (0, 1, 2):
        varied = learn(maze, preset="table2", start="varied", seed=seed).result()
        fixed = learn(maze, preset="table2", start="fixed", seed=seed).result()
        assert varied.episodes == fixed.episodes == 5000
        assert varied.coverage_pct == 100.0
        assert fixed.coverage_pct < 100.0
        assert fixed.optimal and varied.optimal


# --------------------------------------------------------------------------------------------------
# Many agents


@pytest.mark.parametrize(
    "path", [DATA / "maze11x11.txt", DATA / "maze15x15MultiSol.txt"], ids=lambda p: p.name
)
def test_many_agents_agree_statistically_with_one(path):
    """N > 1 learns like N = 1: over 6 seeds (2000 episodes, decay 0.002) the mean moves per
    episode of N = 8 and N = 64 are within 15 % of N = 1's, and every run of every N ends with the
    optimal greedy path and the BFS-derived values on it (the same converged values as N = 1)."""
    maze = load(path)
    expected = expected_best_q(maze, make_config())
    mean = {}
    for agents in (1, 8, 64):
        per_episode = []
        for seed in range(6):
            learner = learn(maze, agents=agents, seed=seed, episodes=2000, decay=0.002)
            r = learner.result()
            assert r.episodes == 2000 and r.optimal
            cells = np.array(greedy_path_cells(learner)[:-1])
            np.testing.assert_allclose(best_q(learner)[cells], expected[cells], rtol=1e-6)
            per_episode.append(r.moves / r.episodes)
        mean[agents] = float(np.mean(per_episode))
    for agents in (8, 64):
        assert abs(mean[agents] - mean[1]) <= 0.15 * mean[1], mean


# --------------------------------------------------------------------------------------------------
# Paths far beyond what float32 can value (100 * 0.9^d underflows near d = 990)

BIG = generate(101, 101, kind="perfect", seed=0)


def check_exact_path(learner):
    """The greedy path from the start is a shortest path, and every value on it is reward *
    gamma^D with D the BFS distance of the cell it leads to, consistently step after step."""
    maze = learner.maze
    r = learner.result()
    d = metrics.bfs_distances(maze.grid, maze.goal).ravel()
    path = greedy_path_cells(learner)
    assert path[-1] == cell(maze, maze.goal)
    assert len(path) - 1 == r.path_length == metrics.shortest_path_length(maze)
    cells = np.array(path[:-1])
    value = learner.policy().value.reshape(-1, 4)
    best_d = value[cells].min(axis=1)
    assert np.array_equal(best_d, d[cells] - 1)
    assert np.array_equal(np.diff(best_d), -np.ones(len(cells) - 1, int))  # one step, one move less
    q = best_q(learner)[cells]
    assert q[0] > 0  # no underflow: Q(start) = 100 * 0.9^(d - 1) ~ 1e-96 in float64
    np.testing.assert_allclose(q, expected_best_q(maze, learner.config)[cells], rtol=1e-9, atol=0)
    # no learned value anywhere is better than the truth
    nd = successor_distances(maze)
    known = value < UNKNOWN
    assert np.all(value[known] >= nd[known])


def test_the_big_maze_is_beyond_float32():
    d = metrics.shortest_path_length(BIG)
    assert d > 1500
    assert np.float32(100) * np.float32(0.9) ** np.float32(d) == 0


@pytest.mark.slow
@pytest.mark.parametrize("start", ["varied", "fixed"])
def test_exact_mode_learns_a_101x101_perfect_maze_with_respawn(start):
    t = time.perf_counter()
    learner = learn(
        BIG,
        start=start,
        heuristic="deadend",
        replay="respawn",
        until="optimal",
        episodes=10**7,
        max_moves=10**6,
        time_limit_s=60,
        seed=5,
    )
    assert learner.result().stop_reason == "optimal"
    check_exact_path(learner)
    assert time.perf_counter() - t < 30  # about 1 s measured; far more means something broke


@pytest.mark.slow
def test_exact_mode_learns_a_101x101_perfect_maze_with_respawn_and_no_pruning():
    """Without dead-end pruning, varied start: replay alone propagates the values (10-30 s)."""
    learner = learn(
        BIG,
        start="varied",
        replay="respawn",
        until="optimal",
        episodes=10**8,
        max_moves=10**6,
        time_limit_s=300,
        seed=6,
    )
    assert learner.result().stop_reason == "optimal"
    check_exact_path(learner)


# --------------------------------------------------------------------------------------------------
# Replay


@pytest.mark.parametrize("index", [1, 2, 3], ids=SMALL_IDS[1:])
def test_replay_never_changes_a_converged_value(index):
    """Varied start, 3000 episodes, one thread (a reproducible run): with replay off and trail,
    every action's D is exactly the BFS distance of the cell it leads to. With respawn no D is
    ever below that either, and the greedy path from the start carries exactly the same values;
    on a perfect maze every cell's best D is the same as without replay. (On mazes with loops
    respawn can leave cells off the start's path valued through a longer way round for many
    episodes: an episode ends at the first valued cell, so the shorter way is seldom tried. Not
    converged, but never wrong.)"""
    maze = SMALL[index]
    truth = successor_distances(maze)
    exists = truth >= 0
    exists[cell(maze, maze.goal)] = False
    values = {}
    for replay in ("off", "trail", "respawn"):
        learner = learn(maze, start="varied", episodes=3000, replay=replay, seed=7, threads=1)
        r = learner.result()
        assert r.coverage_pct == 100.0 and r.optimal
        values[replay] = learner.policy().value.reshape(-1, 4)
        if replay == "respawn":
            path = np.array(greedy_path_cells(learner)[:-1])
    for replay in ("off", "trail"):
        assert np.array_equal(values[replay][exists], truth[exists]), replay
    respawn = values["respawn"]
    assert np.all(respawn[exists] >= truth[exists])

    def best(v):
        return np.where(exists, v, UNKNOWN).min(axis=1)

    assert np.array_equal(best(respawn)[path], best(values["off"])[path])
    if metrics.is_perfect(maze.grid):
        assert np.array_equal(best(respawn), best(values["off"]))


@pytest.mark.parametrize(
    "options",
    [
        dict(replay="off"),
        dict(replay="trail"),
        dict(replay="respawn"),
        dict(replay="respawn", heuristic="deadend"),
        dict(replay="off", heuristic="deadend"),
        dict(replay="trail", start="fixed", heuristic="deadend"),
    ],
    ids=["off", "trail", "respawn", "respawn-deadend", "off-deadend", "trail-fixed-deadend"],
)
@pytest.mark.parametrize("index", [2, 3], ids=SMALL_IDS[2:])
def test_coverage_from_values_equals_coverage_from_walking_greedy_paths(index, options):
    """Exact mode counts a cell covered when one of its available actions has a value; walking the
    greedy path from every cell must give the same set, at every progress event."""
    maze = SMALL[index]
    # respawn episodes are a few moves long: more of them for several chunks (the first chunk is
    # 20000 moves)
    episodes = 30000 if options["replay"] == "respawn" else 600
    config = make_config(
        **{"start": "varied", "episodes": episodes, "agents": 4, "seed": 8, **options}
    )
    learner = Learner(maze, config)
    goal = cell(maze, maze.goal)
    events = 0
    for p in learner.run(chunk_s=0.0002, coverage=True):
        walked = numpy_coverage_pct(covered_by_walk(learner), maze.grid, goal)
        assert p.coverage_pct == walked
        events += 1
    assert events >= 2
    assert learner.result().coverage_pct == numpy_coverage_pct(
        covered_by_walk(learner), maze.grid, goal
    )


def test_the_201x201_perfect_maze_reaches_full_coverage_in_seconds():
    maze = generate(201, 201, kind="perfect", seed=0)
    assert metrics.shortest_path_length(maze) > 4000
    config = make_config(
        start="varied",
        heuristic="deadend",
        replay="respawn",
        until="covered",
        episodes=10**9,
        max_moves=10**6,
        agents=64,
        time_limit_s=60,
        seed=0,
    )
    t = time.perf_counter()
    learner = Learner(maze, config)
    for _ in learner.run():
        pass
    r = learner.result()
    assert r.stop_reason == "covered" and r.coverage_pct == 100.0
    assert r.solved
    assert time.perf_counter() - t < 30  # about 1 s measured
    free = maze.grid.ravel().astype(bool)
    free[cell(maze, maze.goal)] = False
    assert covered_by_walk(learner)[free].all()
    value = learner.policy().value.reshape(-1, 4)
    nd = successor_distances(maze)
    known = value < UNKNOWN
    assert np.all(value[known] >= nd[known])


# --------------------------------------------------------------------------------------------------
# Stop rules, progress events, snapshots


@pytest.mark.parametrize(
    "options",
    [
        dict(),
        dict(alpha=0.5),
        dict(heuristic="deadend"),
        dict(start="varied", replay="respawn", episodes=3000),
    ],
    ids=["exact", "float", "deadend", "respawn"],
)
def test_the_reported_path_is_the_greedy_path_of_the_policy(options):
    for maze in (SMALL[2], SMALL[3], load(DATA / "maze31x31.txt")):
        learner = learn(maze, seed=12, **options)
        r = learner.result()
        route = learner.policy().path(maze, maze.start)
        assert r.solved == (route[-1] == maze.goal)
        assert r.path_length == (len(route) - 1 if r.solved else None)
        assert r.optimal == (r.path_length == metrics.shortest_path_length(maze))


def test_progress_events_and_snapshots():
    maze = load(DATA / "maze31x31.txt")
    learner = Learner(maze, make_config(heuristic="deadend", episodes=4000, agents=8, seed=13))
    events = list(learner.run(chunk_s=0.001, coverage=True, snapshot=True))
    assert len(events) >= 3
    assert [p.done for p in events] == [False] * (len(events) - 1) + [True]
    for a, b in zip(events, events[1:], strict=False):
        assert a.episode <= b.episode and a.moves <= b.moves and a.elapsed_s <= b.elapsed_s
        assert a.pruned_actions <= b.pruned_actions
    last = events[-1]
    r = learner.result()
    assert (last.episode, last.moves) == (r.episodes, r.moves)
    assert last.pruned_actions == r.pruned_actions
    assert last.episodes_total == 4000
    assert last.coverage_pct == r.coverage_pct and last.path_length == r.path_length
    for p in events:
        s = p.snapshot
        assert s.value.shape == s.mask.shape == s.pruned.shape == maze.grid.shape
        assert s.agents.ndim == 2 and s.agents.shape[1] == 2 and len(s.agents) <= 8
        assert all(maze.grid[r_, c_] for r_, c_ in s.agents)
        assert tuple(s.greedy_path[0]) == maze.start
        assert (tuple(s.greedy_path[-1]) == maze.goal) == p.solved
        assert 0.05 <= p.epsilon <= 1.0
    # the last snapshot is the final state
    s = last.snapshot
    np.testing.assert_allclose(s.value.ravel(), best_q(learner))
    assert np.array_equal(s.mask, learner.policy().mask)
    assert len(s.greedy_path) - 1 == r.path_length


@pytest.mark.parametrize(
    "options",
    [dict(heuristic="deadend", start="varied"), dict(start="varied"), dict(alpha=0.5)],
    ids=["exact-deadend", "exact", "float"],
)
def test_snapshots_mid_run_match_the_numpy_definitions(options):
    """The snapshot's kernel (values, pruning, coverage) against metrics' numpy definitions, at
    points of a run where part of the maze is learned and part pruned."""
    maze = generate(41, 41, "perfect", 7)
    learner = Learner(maze, make_config(episodes=600, agents=4, seed=3, **options))
    checked = 0
    for p in learner.run(chunk_s=0.002, coverage=True, snapshot=True):
        s = p.snapshot
        q = learner.q_values()
        np.testing.assert_allclose(s.value, q.max(axis=2), rtol=1e-12, atol=0)
        mask = learner.mask()
        assert np.array_equal(s.mask, mask)
        assert np.array_equal(s.pruned, pruned_cells(maze.grid, mask.ravel()))
        engine = learner._started_engine()
        assert p.coverage_pct == learner._coverage_pct(engine)  # the kernel's count or the walk
        path = [tuple(rc) for rc in s.greedy_path]
        assert path[0] == maze.start and all(maze.grid[rc] for rc in path)
        checked += 0 < p.coverage_pct < 100
    assert checked >= 2


def test_cancel_stops_after_the_current_chunk():
    learner = Learner(BIG, make_config(episodes=10**9, max_moves=10**6, seed=14))
    events = 0
    for p in learner.run(chunk_s=0.01):  # noqa: B007 (the last event is checked below)
        events += 1
        if events == 3:
            learner.cancel()
    assert events == 4 and p.done
    r = learner.result()
    assert r.stop_reason == "cancelled"
    assert 0 < r.episodes < 10**9 and r.moves > 0


def test_time_limit_stops_the_run():
    learner = learn(BIG, chunk_s=0.02, episodes=10**9, max_moves=10**6, time_limit_s=0.3, seed=15)
    r = learner.result()
    assert r.stop_reason == "time_limit"
    assert 0.3 <= r.learning_time_s < 2.0


def test_progress_events_walk_the_greedy_path_only_within_their_share(monkeypatch):
    """A big maze's greedy path is millions of moves: progress events walk it again only while
    walks stay within CHECK_SHARE of the learning time, and the result walks it afresh."""
    from tmaze.engine import Engine
    from tmaze.learning import learner as learn_module

    walks = []
    walk = Engine.greedy_path

    def counted(engine, start, max_moves):
        walks.append(start)
        return walk(engine, start, max_moves)

    monkeypatch.setattr(Engine, "greedy_path", counted)
    monkeypatch.setattr(learn_module, "CHECK_SHARE", 0.0)
    monkeypatch.setattr(learn_module, "CHECK_ALWAYS_CELLS", 0)  # as if the maze were big
    maze = load(DATA / "maze31x31.txt")
    config = make_config(heuristic="deadend", start="varied", episodes=3000, agents=4, seed=3)
    learner = Learner(maze, config)
    events = list(learner.run(chunk_s=0.0005, coverage=True))
    solved = [p for p in events if p.solved]
    assert len(solved) >= 3
    start = cell(maze, maze.start)
    assert walks.count(start) == 2  # the first solved event's walk, then the result's
    assert {p.path_length for p in solved[:-1]} == {solved[0].path_length}
    route = learner.policy().path(maze, maze.start)
    assert learner.result().path_length == events[-1].path_length == len(route) - 1


def test_coverage_scans_are_taken_only_within_their_share(monkeypatch):
    """Without frontier starts exact coverage is a scan of the maze: progress events take it
    again only within CHECK_SHARE, the result afresh; mazes under CHECK_ALWAYS_CELLS read it at
    every event."""
    from tmaze.engine import Engine
    from tmaze.learning import learner as learn_module

    scans = []
    scan = Engine.covered_cells

    def counted(engine):
        scans.append(1)
        return scan(engine)

    monkeypatch.setattr(Engine, "covered_cells", counted)
    maze = load(DATA / "maze31x31.txt")
    config = make_config(heuristic="deadend", start="varied", episodes=3000, agents=4, seed=3)

    def run():
        scans.clear()
        learner = Learner(maze, config)
        events = list(learner.run(chunk_s=0.0005, coverage=True))
        assert len(events) >= 4
        return learner, events

    learner, events = run()  # a small maze: every event reads afresh
    assert len(scans) == len(events)
    monkeypatch.setattr(learn_module, "CHECK_SHARE", 0.0)
    monkeypatch.setattr(learn_module, "CHECK_ALWAYS_CELLS", 0)
    learner, events = run()
    assert len(scans) == 2  # the first event's scan, then the result's
    assert {p.coverage_pct for p in events[:-1]} == {events[0].coverage_pct}
    walked = numpy_coverage_pct(covered_by_walk(learner), maze.grid, cell(maze, maze.goal))
    assert learner.result().coverage_pct == events[-1].coverage_pct == walked


@pytest.mark.parametrize("until", ["solved", "optimal", "covered"])
def test_until_stops_as_soon_as_the_rule_holds(until):
    maze = load(DATA / "maze31x31.txt")
    learner = learn(maze, until=until, start="varied", episodes=10**7, seed=16)
    r = learner.result()
    assert r.stop_reason == until and r.episodes < 10**7
    assert r.solved
    if until == "optimal":
        assert r.optimal
    if until == "covered":
        assert r.coverage_pct == 100.0


def test_the_result_record_uses_designs_names():
    r = learn(SMALL[0], episodes=100, seed=17).result()
    record = r.to_record()
    for key in (DESIGN_RECORD_KEYS - RECORD_CONTEXT_KEYS) | {"stop_reason"}:
        assert key in record, key
    assert record["config"]["episodes"] == 100 and record["seed"] == 17
    assert record["config"]["agents"] >= 1 and record["config"]["threads"] >= 1  # resolved
