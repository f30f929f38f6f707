"""The engine against a pure-Python reimplementation of the paper's loop, the exact episode budget,
reproducibility, and the invariants that must hold however agents race over the shared Q and mask.
"""

import math

import numpy as np
import pytest
from helpers import (
    DATA,
    learn,
    mask_distances,
    mask_reaches_goal,
    numpy_covered,
    successor_distances,
)

from tmaze.core import metrics
from tmaze.core.generate import generate
from tmaze.core.maze import load
from tmaze.core.metrics import UNKNOWN, initial_mask, pruned_cells
from tmaze.engine import Engine, EngineParams, agent_seeds
from tmaze.learning.learner import Learner, make_config

M64 = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15


# --------------------------------------------------------------------------------------------------
# The paper's loop in plain Python, on the engine's random stream


class SplitMix64:
    """The engine's per-agent stream: the state advances by the golden gamma, the output is the
    splitmix64 finaliser of the state."""

    def __init__(self, state):
        self.state = int(state)

    def next(self):
        self.state = (self.state + GOLDEN) & M64
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M64
        return z ^ (z >> 31)


def nth_set_bit(bits, n):
    for a in range(4):
        if bits >> a & 1:
            if n == 0:
                return a
            n -= 1
    raise AssertionError("fewer set bits than asked for")


def reference(maze, config):
    """One agent, learning rate 1, as the paper's code does it: returns (D (H, W, 4), mask (H, W),
    moves, episodes, pruned actions). D = moves to the goal after the action (2**30 = unknown), so
    Q = reward * gamma^D; its update Q = r + gamma max Q(s') is D = 0 at the goal, else
    min D(s') + 1. Random numbers: one 64-bit draw per move (top 32 bits: explore iff below
    epsilon * 2^32; low 32 bits: which action, by multiply-shift), one per varied start."""
    c = config
    h, w = maze.grid.shape
    start = maze.start[0] * w + maze.start[1]
    goal = maze.goal[0] * w + maze.goal[1]
    big = int(UNKNOWN)
    mask = [int(b) for b in initial_mask(maze.grid)]
    value = [big] * (4 * h * w)
    free = maze.grid.ravel()
    starts = [s for s in range(h * w) if free[s] and s != goal]
    rng = SplitMix64(agent_seeds(c.seed, 1)[0])
    step = (-w, w, -1, 1)

    def best(s):
        return min([value[4 * s + a] for a in range(4) if mask[s] >> a & 1], default=big)

    moves = episodes = pruned = 0
    for e in range(c.episodes):
        episodes += 1
        eps = c.eps_min + (c.eps_max - c.eps_min) * math.exp(-c.decay * e)
        threshold = int(eps * 4294967296.0)
        if c.start == "varied":
            s = starts[((rng.next() >> 32) * len(starts)) >> 32]
        else:
            s = start
        prev = -1
        k = 0
        while mask[s]:
            bits = mask[s]
            r = rng.next()
            low = r & 0xFFFFFFFF
            if (r >> 32) < threshold:
                a = nth_set_bit(bits, (low * bin(bits).count("1")) >> 32)
            else:
                vals = [value[4 * s + b] if bits >> b & 1 else big + 1 for b in range(4)]
                ties = sum(1 << b for b in range(4) if bits >> b & 1 and vals[b] == min(vals))
                n = 0 if c.tie_break == "first" else (low * bin(ties).count("1")) >> 32
                a = nth_set_bit(ties, n)
            s2 = s + step[a]
            moves += 1
            k += 1
            if c.deadend and s2 == prev and bits == 1 << a and s2 != goal:
                # s -> s2 -> s: s is a dead end; cut s2 -> s and skip the update
                if mask[s2] >> (a ^ 1) & 1:
                    pruned += 1
                mask[s2] &= ~(1 << (a ^ 1))
            else:
                target = 0 if s2 == goal else best(s2)
                if s2 != goal and target < big:
                    target += 1
                value[4 * s + a] = min(value[4 * s + a], target)
            prev, s = s, s2
            if s2 == goal or k >= c.max_moves:
                break
        if c.greedy and best(start) < big:
            break
    return (
        np.array(value, np.int32).reshape(h, w, 4),
        np.array(mask, np.uint8).reshape(h, w),
        moves,
        episodes,
        pruned,
    )


TINY = load(DATA / "maze7x7.txt")
TINY_LOOPS = generate(9, 9, kind="perfect", seed=1, braid=0.5)
assert not metrics.is_perfect(TINY_LOOPS.grid)

PAPER_OPTIONS = dict(agents=1, tie_break="first", episodes=300, decay=0.01, max_moves=500)


@pytest.mark.parametrize("maze", [TINY, TINY_LOOPS], ids=["7x7", "braided9"])
@pytest.mark.parametrize(
    "options",
    [
        dict(),
        dict(heuristic="deadend"),
        dict(heuristic="greedy"),
        dict(heuristic="greedy-deadend", seed=5),
        dict(start="varied", seed=2),
        dict(start="varied", heuristic="deadend", seed=3),
        dict(tie_break="random", seed=4),
        dict(max_moves=30, seed=6),
    ],
    ids=[
        "default",
        "deadend",
        "greedy",
        "greedy-deadend",
        "varied",
        "varied-deadend",
        "tie-random",
        "max-moves-30",
    ],
)
def test_replay_off_equals_the_papers_loop_in_pure_python(maze, options):
    """With one agent, the engine is the paper's algorithm move for move: the same D, mask, moves,
    episodes and pruned actions as the reference above on the same random stream."""
    config = make_config(**{**PAPER_OPTIONS, **options})
    value, mask, moves, episodes, pruned = reference(maze, config)
    learner = learn(maze, **{**PAPER_OPTIONS, **options})
    r = learner.result()
    policy = learner.policy()
    assert (r.moves, r.episodes, r.pruned_actions) == (moves, episodes, pruned)
    assert np.array_equal(policy.value, value)
    assert np.array_equal(policy.mask, mask)
    assert (value < UNKNOWN).any()


@pytest.mark.parametrize("moves_per_call", [pytest.param(1, marks=pytest.mark.slow), 7, 333])
def test_chunking_does_not_change_the_run(moves_per_call):
    """Agents keep their state between kernel calls: stepping the engine a few moves per call
    gives the very same run as the reference."""
    maze = TINY_LOOPS
    config = make_config(**{**PAPER_OPTIONS, "episodes": 400, "heuristic": "deadend"})
    value, mask, moves, _, _ = reference(maze, config)
    w = maze.width
    params = EngineParams(
        agents=1,
        threads=2,
        seed=config.seed,
        episodes=config.episodes,
        max_moves=config.max_moves,
        gamma=config.gamma,
        alpha=config.alpha,
        reward=config.reward,
        eps_min=config.eps_min,
        eps_max=config.eps_max,
        decay=config.decay,
        deadend=True,
        tie_first=True,
    )
    engine = Engine(
        maze.grid, maze.start[0] * w + maze.start[1], maze.goal[0] * w + maze.goal[1], params
    )
    calls = 0
    while not engine.stats().finished:
        engine.run_chunk(moves_per_call)
        calls += 1
    assert calls >= moves // moves_per_call
    assert engine.stats().moves == moves
    assert np.array_equal(engine.values().reshape(value.shape), value)
    assert np.array_equal(engine.mask().reshape(mask.shape), mask)


# --------------------------------------------------------------------------------------------------
# The episode budget


@pytest.mark.parametrize("agents", [1, 3, 8, 64])
@pytest.mark.parametrize("episodes", [500, 1001])
@pytest.mark.parametrize(
    "options",
    [
        dict(max_moves=200),
        dict(heuristic="deadend", start="varied", max_moves=30),
        dict(replay="respawn", start="varied", max_moves=200),
    ],
    ids=["default", "deadend-varied", "respawn"],
)
def test_default_mode_runs_exactly_the_episode_budget(agents, episodes, options):
    """Whatever N: exactly `episodes` episodes end (max_moves such that both ways of ending
    occur)."""
    maze = load(DATA / "maze11x11.txt")
    learner = learn(
        maze, agents=agents, threads=2, episodes=episodes, decay=0.01, seed=agents, **options
    )
    r = learner.result()
    stats = learner._engine.stats()
    assert r.stop_reason == "budget"
    assert r.episodes == episodes
    assert stats.episodes_ended == episodes
    if options.get("replay", "off") == "off":
        assert stats.reached_goal + stats.at_max_moves == episodes
        assert 0 < stats.at_max_moves < episodes
    assert 0 < r.moves <= episodes * options["max_moves"]


def test_zero_episodes_moves_nothing():
    learner = learn(TINY, episodes=0, agents=4)
    r = learner.result()
    assert (r.episodes, r.moves, r.stop_reason, r.solved) == (0, 0, "budget", False)


# --------------------------------------------------------------------------------------------------
# Reproducibility


@pytest.mark.slow
@pytest.mark.parametrize(
    "options",
    [
        dict(),
        dict(heuristic="deadend", start="varied"),
        dict(alpha=0.5),
        dict(replay="respawn", start="varied"),
    ],
    ids=["default", "deadend-varied", "float", "respawn"],
)
def test_one_agent_with_a_seed_is_bit_identical_run_to_run_and_across_thread_counts(options):
    maze = load(DATA / "maze15x15MultiSol.txt")
    runs = []
    for threads in (2, 2, 1):
        learner = learn(maze, agents=1, threads=threads, seed=11, episodes=1500, **options)
        r = learner.result()
        runs.append((learner.policy(), r.moves, r.episodes, r.pruned_actions))
    first = runs[0]
    for other in runs[1:]:
        assert np.array_equal(other[0].value, first[0].value)
        assert np.array_equal(other[0].mask, first[0].mask)
        assert other[1:] == first[1:]
    # and a different seed is a different run
    learner = learn(maze, agents=1, threads=2, seed=12, episodes=1500, **options)
    assert learner.result().moves != first[1]


# --------------------------------------------------------------------------------------------------
# Invariants under parallel races


class Invariants:
    """Checks of a learner's state that hold at every moment, however agents interleave."""

    def __init__(self, maze, config):
        self.maze = maze
        self.config = config
        w = maze.width
        self.start = maze.start[0] * w + maze.start[1]
        self.goal = maze.goal[0] * w + maze.goal[1]
        self.next_d = successor_distances(maze)
        d = metrics.bfs_distances(maze.grid, maze.goal).ravel()
        self.reachable = d >= 0
        self.toward = (self.next_d >= 0) & (self.next_d == d[:, None] - 1) & (d[:, None] > 0)
        self.exists = ((initial_mask(maze.grid)[:, None] >> np.arange(4)) & 1).astype(bool)

    def check(self, learner, progress):
        policy = learner.policy()
        value = policy.value.reshape(-1, 4)
        mask = policy.mask.ravel()
        available = ((mask[:, None] >> np.arange(4)) & 1).astype(bool)
        c = self.config
        if policy.exact:
            # Q never above its fixed point: D(s, a) >= d(s') for every learned action
            known = value < UNKNOWN
            assert np.all(value[known] >= self.next_d[known])
            assert not (known & ~self.exists).any()
            valued = (known & available).any(axis=1)
        else:
            bound = np.where(self.next_d >= 0, c.reward * c.gamma ** self.next_d.astype(float), 0)
            assert np.all(value <= bound * (1 + 1e-12))
            valued = ((value > 0) & available).any(axis=1)
        actions = policy.actions()
        walk = numpy_covered(actions, self.maze.width, self.goal)
        # Q(start) > 0 implies the greedy path reaches the goal (each step to a strictly better
        # cell)
        assert progress.solved == bool(valued[self.start])
        if valued[self.start]:
            route = metrics.greedy_path(
                actions, self.maze.width, self.start, self.goal, self.maze.free_cells
            )
            assert route[-1] == self.goal
        if policy.exact:
            # in exact mode the same holds from every cell
            assert np.array_equal(
                walk & (np.arange(walk.size) != self.goal),
                valued & (np.arange(walk.size) != self.goal),
            )
        if c.deadend:
            # pruning never removes an action toward the goal, so nothing is cut off from it
            assert available[self.toward].all()
            assert mask_reaches_goal(self.maze, mask)[self.reachable].all()
            assert progress.pruned_actions == int((self.exists & ~available).sum())
        else:
            assert np.array_equal(available, self.exists)


RACE_MAZES = {
    "perfect31": load(DATA / "maze31x31.txt"),
    "braided21": generate(21, 21, kind="perfect", seed=4, braid=0.4),
    "paper21": generate(21, 21, kind="paper", seed=5),
}


@pytest.mark.parametrize("name", list(RACE_MAZES))
@pytest.mark.parametrize(
    "options",
    [
        dict(heuristic="greedy"),
        dict(heuristic="greedy-deadend"),
        dict(heuristic="deadend"),
        dict(heuristic="deadend", start="varied"),
        dict(heuristic="deadend", start="varied", replay="respawn"),
        dict(heuristic="deadend", start="varied", replay="trail", tie_break="first"),
        dict(heuristic="deadend", start="varied", alpha=0.5),
        dict(start="varied", alpha=0.7),
    ],
    ids=[
        "greedy",
        "greedy-deadend",
        "deadend",
        "deadend-varied",
        "deadend-respawn",
        "deadend-trail-first",
        "deadend-float",
        "float",
    ],
)
def test_invariants_hold_after_every_chunk_with_many_agents(name, options):
    maze = RACE_MAZES[name]
    episodes = 30000 if options.get("replay") == "respawn" else 3000
    config = make_config(**{"agents": 64, "episodes": episodes, "seed": 9, **options})
    learner = Learner(maze, config)
    invariants = Invariants(maze, learner.config)
    events = 0
    for progress in learner.run(chunk_s=0.0005):
        invariants.check(learner, progress)
        events += 1
    assert events >= 2
    r = learner.result()
    if config.greedy:
        assert r.stop_reason == "greedy" and r.solved
    else:
        assert r.stop_reason == "budget" and r.episodes == episodes


@pytest.mark.parametrize(
    "maze",
    [
        RACE_MAZES["braided21"],
        RACE_MAZES["paper21"],
        generate(31, 31, kind="perfect", seed=6),
        load(DATA / "maze15x15MultiSol.txt"),
    ],
    ids=["braided21", "paper21", "perfect31", "15x15MultiSol"],
)
@pytest.mark.parametrize("agents", [16, 256])
def test_concurrent_pruning_never_disconnects_a_cell_from_the_goal(maze, agents):
    """Many agents pruning at once (varied start, every branch visited): every cell that reached the
    goal in the full maze still reaches it through the remaining actions, pruned cells included
    (pruning removes the action into a dead end, never the dead end's own way out), and a shortest
    path from the start is left whole (it never enters a dead end)."""
    learner = learn(
        maze, agents=agents, heuristic="deadend", start="varied", episodes=4000, seed=agents
    )
    mask = learner.policy().mask.ravel()
    reachable = (metrics.bfs_distances(maze.grid, maze.goal) >= 0).ravel()
    distances = mask_distances(maze, mask)
    reaches = distances >= 0
    pruned = pruned_cells(maze.grid, mask).ravel()
    assert pruned.any()
    assert reaches[reachable & ~pruned].all()
    assert reaches[reachable].all()
    start = maze.start[0] * maze.width + maze.start[1]
    assert distances[start] == metrics.shortest_path_length(maze)


def short_run(**changes) -> EngineParams:
    """EngineParams of a short run (2 agents on one thread, one episode of one move, the paper's
    gamma and epsilon schedule), with `changes`."""
    base = dict(agents=2, threads=1, seed=1, episodes=1, max_moves=1, gamma=0.9, alpha=1.0)
    base |= dict(reward=100.0, eps_min=0.05, eps_max=1.0, decay=0.001)
    return EngineParams(**(base | changes))


@pytest.mark.parametrize("block", [1, 5, 7, 64])
def test_the_start_list_is_the_free_cells_but_the_goal_whatever_the_search_block(
    monkeypatch, block
):
    """run_arrays finds the free cells a block of cells at a time: with the goal first, last, on
    a block's edge or anywhere, the list holds every free cell but the goal in increasing order
    (and with frontier starts a buffer of a slot per cell after them)."""
    from tmaze.engine import async_engine

    monkeypatch.setattr(async_engine, "START_BLOCK", block)
    rng = np.random.default_rng(block)
    params = short_run()
    for h, w in ((1, 2), (3, 7), (9, 9), (12, 5)):
        grid = (rng.random((h, w)) < 0.7).astype(np.uint8)
        grid.ravel()[[0, -1]] = 1
        free = np.flatnonzero(grid)
        for goal in {int(free[0]), int(free[-1]), int(free[rng.integers(free.size)])}:
            expected = free[free != goal]
            for track in (False, True):
                lists = async_engine.run_arrays(grid, 0, goal, params, 1, track, 1, False)["lists"]
                assert np.array_equal(lists[: expected.size], expected)
                assert lists.size == expected.size + h * w * track


@pytest.mark.parametrize("alpha", [1.0, 0.5], ids=["exact", "float"])
def test_a_new_runs_values_are_zero_pages_read_as_not_learned(alpha):
    """With dead-end pruning a new run's values are zeros, what fresh memory holds (nothing writes
    them before the agents: tmaze.engine.pages only maps their pages), and they read as not learned:
    UNKNOWN in exact mode, 0 in float mode. What the agents learn reads back as D (0 for a move
    into the goal, never below) or Q in (0, reward]."""
    maze = load(DATA / "maze15x15.txt")
    w = maze.width
    params = short_run(agents=1, seed=3, episodes=50, max_moves=1000, alpha=alpha, deadend=True)
    goal = maze.goal[0] * w + maze.goal[1]
    engine = Engine(maze.grid, maze.start[0] * w + maze.start[1], goal, params)
    assert not engine._value.any()
    assert np.all(engine.values() == (UNKNOWN if alpha == 1.0 else 0.0))
    engine.run_chunk(50_000)
    value = engine.values().reshape(-1, 4)
    learned = value < UNKNOWN if alpha == 1.0 else value > 0
    assert learned.any()
    # the actions into the goal from its free neighbours
    into = [(s, a) for a, s in enumerate((goal + w, goal - w, goal + 1, goal - 1))]
    into = [(s, a) for s, a in into if maze.grid.ravel()[s]]
    if alpha == 1.0:
        assert value[learned].min() == 0
        assert all(value[s, a] in (0, UNKNOWN) for s, a in into)
        assert any(value[s, a] == 0 for s, a in into)
    else:
        assert value.max() <= params.reward


def test_building_an_engine_leaves_the_interpreters_switch_interval_as_it_was(monkeypatch):
    """The Engine shortens the switch interval while its arrays' thread and Taichi's start share
    the GIL, also when the build fails, and gives the interval back afterwards."""
    import sys

    from tmaze.engine import async_engine

    maze = load(DATA / "maze7x7.txt")
    w = maze.width
    params = short_run(episodes=2, max_moves=10)
    cells = maze.start[0] * w + maze.start[1], maze.goal[0] * w + maze.goal[1]
    seen = []
    build = async_engine._initial_arrays

    def watched(*a):
        seen.append(sys.getswitchinterval())
        return build(*a)

    monkeypatch.setattr(async_engine, "_initial_arrays", watched)
    before = sys.getswitchinterval()
    Engine(maze.grid, *cells, params)
    assert seen[0] == async_engine.SWITCH_INTERVAL_S != before
    assert sys.getswitchinterval() == before
    monkeypatch.setattr(async_engine, "_initial_arrays", lambda *a: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        Engine(maze.grid, *cells, params)
    assert sys.getswitchinterval() == before


def test_engines_built_at_once_give_the_switch_interval_back_when_the_last_ends():
    """Builds overlapping in time (a compare view builds two engines in two threads) keep the
    short interval until the last one ends, then give back the interval from before the first."""
    import sys

    from tmaze.engine.async_engine import SWITCH_INTERVAL_S, _short_switch_interval

    before = sys.getswitchinterval()
    first, second = _short_switch_interval(), _short_switch_interval()
    first.__enter__()
    second.__enter__()
    first.__exit__(None, None, None)
    assert sys.getswitchinterval() == SWITCH_INTERVAL_S
    second.__exit__(None, None, None)
    assert sys.getswitchinterval() == before
