"""Fuzzing the Python API and the Gymnasium env with the arguments a careless caller passes: each
call either works or raises ValueError or TypeError (tmaze's TmazeError, TmazeTypeError) with a
one-line message naming the argument; never AttributeError, IndexError, KeyError, MemoryError or
OverflowError, and never a result built on a bad argument."""

import dataclasses
import functools
import math

import numpy as np
import pytest
from helpers import DATA
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tmaze
from tmaze.core.config import LearnConfig
from tmaze.core.errors import TmazeError, TmazeTypeError
from tmaze.core.generate import generate
from tmaze.core.limits import MAX_RUNS
from tmaze.core.maze import Maze, from_grid, load
from tmaze.experiments import paper as bench

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

M7 = load(DATA / "maze7x7.txt")

ODD_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5),
    st.tuples(st.integers(-3, 9), st.integers(-3, 9)),
    st.tuples(st.floats(-3, 9), st.floats(-3, 9)),
    st.lists(st.integers(-3, 9), max_size=3),
    st.sampled_from([object(), {}, {"cell": (1, 1)}, np.int64(3), np.float32(1.5), b"x"]),
)
"""Values of every kind an argument can wrongly receive."""

CELLS = st.one_of(
    st.tuples(st.integers(-2, 8), st.integers(-2, 8)),
    st.tuples(st.integers(-2, 8).map(np.int32), st.integers(-2, 8).map(np.int64)),
    ODD_VALUES,
)


def refused(call, *args, **kwargs):
    """Run the call; returns its result, or None when it raised a clean ValueError/TypeError."""
    try:
        return call(*args, **kwargs)
    except (ValueError, TypeError) as e:
        assert isinstance(e, TmazeError), f"{type(e).__name__} is not a tmaze error: {e}"
        assert "\n" not in str(e) and str(e), repr(e)
        return None


# -- mazes -----------------------------------------------------------------------------------------


GRIDS = st.one_of(
    st.sampled_from(
        [
            np.asarray(M7.grid),
            np.asarray(M7.grid).astype(np.float64) * 0.5,
            np.asarray(M7.grid).astype(np.int64) * 2,
            np.asarray(M7.grid).astype(bool),
            -np.asarray(M7.grid).astype(np.int8),
            np.zeros((0, 7), np.uint8),
            np.ones((7,), np.uint8),
            np.ones((2, 2, 2), np.uint8),
            np.asarray(M7.grid).T.copy(),
            np.asarray(M7.grid)[:, ::-1],
        ]
    ),
    ODD_VALUES,
)


@FUZZ
@given(GRIDS, CELLS, CELLS, ODD_VALUES)
def test_a_hand_built_maze_is_valid_or_refused(grid, start, goal, source):
    source = source if isinstance(source, str) else "<memory>"
    maze = refused(Maze, grid=grid, start=start, goal=goal, source=source)
    if maze is None:
        return
    g = maze.grid
    assert g.dtype == np.uint8 and g.ndim == 2 and set(np.unique(g)) <= {0, 1}
    for r, c in (maze.start, maze.goal):
        assert type(r) is int and type(c) is int and g[r, c] == 1
    assert maze.start != maze.goal


@FUZZ
@given(GRIDS, st.one_of(st.none(), CELLS), st.one_of(st.none(), CELLS))
def test_from_grid_never_rounds_a_cell(grid, start, goal):
    maze = refused(from_grid, grid, start=start, goal=goal)
    if maze is not None and start is not None:
        assert tuple(int(v) for v in start) == maze.start
        assert all(float(v).is_integer() for v in start)


@FUZZ
@given(CELLS)
def test_a_policy_path_starts_at_a_free_cell_or_is_refused(policy, start):
    path = refused(policy.path, M7, start)
    if path is not None:
        assert path[0] == (M7.start if start is None else tuple(start)) and M7.grid[path[0]] == 1


@pytest.fixture(scope="module")
def policy():
    return tmaze.train(M7, episodes=50, agents=1, threads=1, seed=1).policy


@pytest.fixture(scope="module")
def learner():
    learner = tmaze.Learner(M7, tmaze.make_config(episodes=50, agents=1, threads=1, seed=1))
    list(learner.run())
    return learner


@FUZZ
@given(CELLS)
def test_a_learners_greedy_path_starts_at_a_free_cell_or_is_refused(learner, cell):
    path = refused(learner.greedy_path_from, cell)
    if path is not None:
        assert tuple(path[0]) == tuple(cell) and M7.grid[tuple(path[0])] == 1
        assert ((0 <= path) & (path < M7.grid.shape)).all()


def test_a_learners_greedy_path_refuses_a_cell_off_the_maze_by_name(learner):
    for cell in ((-1, -1), (10**6, 10**6), (10**30, 1)):
        with pytest.raises(TmazeError, match=r"cell \(.*\) is outside"):
            learner.greedy_path_from(cell)
    with pytest.raises(TmazeError, match=r"cell \(0,0\) is on a wall"):
        learner.greedy_path_from((0, 0))
    with pytest.raises(TmazeTypeError, match="cell must be a"):
        learner.greedy_path_from((1.5, 1))


def test_the_examples_of_bad_arguments():
    with pytest.raises(TmazeTypeError, match="config must be a tmaze.LearnConfig.*preset='table1'"):
        tmaze.train(M7, config="table1")
    with pytest.raises(TmazeError, match=r"start \(50,50\) is outside"):
        Maze(grid=M7.grid, start=(50, 50), goal=M7.goal)
    with pytest.raises(TmazeError, match=r"start \(0,0\) is on a wall"):
        Maze(grid=M7.grid, start=(0, 0), goal=M7.goal)
    with pytest.raises(TmazeError, match="start and goal are the same cell"):
        Maze(grid=M7.grid, start=M7.goal, goal=M7.goal)
    with pytest.raises(TmazeTypeError, match="grid must hold integers"):
        Maze(grid=np.asarray(M7.grid) * 0.5, start=M7.start, goal=M7.goal)
    with pytest.raises(TmazeTypeError, match=r"start must be a \(row, col\) pair of integers"):
        from_grid(M7.grid, start=(1.9, 1.2))
    with pytest.raises(TmazeError, match="more than --max-cells"):
        tmaze.generate_maze(100_000, 100_000)
    with pytest.raises(TmazeError, match="5000x5000 maze has 25000000 cells"):
        tmaze.figure3(sizes=[5000], repeats=1)
    with pytest.raises(TmazeError, match="more than 100000"):
        tmaze.figure3(repeats=10**9)


@pytest.mark.parametrize("shortest", ["x", "BFS", -5, 0, True, 1.5, 10**30, M7.free_cells])
def test_a_learner_refuses_a_wrong_shortest_by_name(shortest):
    with pytest.raises(TmazeError, match="Learner: shortest must be"):
        tmaze.Learner(M7, LearnConfig(), shortest=shortest)


def test_a_learners_shortest_is_the_one_its_result_reports():
    bfs = tmaze.train(M7, episodes=5, agents=1, threads=1).shortest_path_length
    config = tmaze.make_config(episodes=2000, agents=1, threads=1, seed=1, until="optimal")
    for shortest, expected in ((None, None), ("bfs", bfs), (np.int64(bfs), bfs)):
        learner = tmaze.Learner(M7, config, shortest=shortest)
        list(learner.run())
        found = learner.result().shortest_path_length
        assert found == expected and type(found) is type(expected)
    assert learner.result().stop_reason == "optimal"


@pytest.mark.parametrize("chunk_s", [math.nan, math.inf, -0.05, 0, "x", True, None])
def test_a_learners_run_refuses_a_wrong_chunk_s_by_name(chunk_s):
    learner = tmaze.Learner(M7, tmaze.make_config(episodes=5, agents=1, threads=1))
    with pytest.raises(TmazeError, match="Learner.run: chunk_s must be"):
        next(learner.run(chunk_s=chunk_s))


def test_a_hand_built_policy_is_checked_against_its_fields(policy):
    with pytest.raises(TmazeTypeError, match="Policy.save: path must be a file path"):
        policy.save(None)
    wrong = {
        "value must be a numpy array of int32, not float32": {
            "value": policy.value.astype(np.float32)
        },
        "value must be a numpy array of int32, not list": {"value": policy.value.tolist()},
        "mask must be a numpy array of uint8, not int64": {"mask": policy.mask.astype(np.int64)},
        "exact must be a bool": {"exact": 1},
        "maze_digest must be a str": {"maze_digest": None},
        "config must be a tmaze.LearnConfig": {"config": {}},
        r"mask must be \(H, W\) and value \(H, W, 4\)": {"mask": policy.mask[:, :3].copy()},
    }
    for message, fields in wrong.items():
        with pytest.raises(TmazeError, match=f"Policy: {message}"):
            dataclasses.replace(policy, **fields)
    assert policy.exact  # (the value dtype above is the exact mode's)
    through_walls = dataclasses.replace(policy, mask=np.full_like(policy.mask, 0xF))
    with pytest.raises(TmazeError, match="mask allows moves into walls"):
        through_walls.path(M7)


# -- generate and the experiments' plan ----------------------------------------------------------


@FUZZ
@given(
    st.one_of(st.integers(-5, 30), ODD_VALUES),
    st.one_of(st.integers(-5, 30), ODD_VALUES),
    st.one_of(st.sampled_from(["perfect", "paper"]), ODD_VALUES),
    st.one_of(st.integers(0, 2**64), ODD_VALUES),
    st.one_of(st.floats(0, 1), ODD_VALUES),
)
def test_generate_makes_a_maze_or_refuses(height, width, kind, seed, braid):
    maze = refused(generate, height, width, kind=kind, seed=seed, braid=braid, carver="python")
    if maze is not None:
        assert (maze.height, maze.width) == (height, width)


@FUZZ
@given(
    st.one_of(
        st.lists(st.integers(-2, 30), max_size=3),
        st.sampled_from(["7,9", "7:9", "5:10**9", "", "x", [10**6], [7.0], (5000,)]),
        ODD_VALUES,
    ),
    st.one_of(st.integers(-2, 10**10), ODD_VALUES),
    st.one_of(st.integers(-2, 10), ODD_VALUES),
)
def test_an_experiment_plan_is_bounded_or_refused(sizes, repeats, seed):
    specs = refused(bench.plan, ("heuristics",), sizes=sizes, repeats=repeats, seed=seed)
    if specs is not None:
        assert 0 < len(specs) <= MAX_RUNS


@FUZZ
@given(st.one_of(ODD_VALUES, st.just(LearnConfig())), ODD_VALUES)
def test_train_refuses_a_bad_config_or_maze_before_learning(config, maze):
    if isinstance(config, LearnConfig) and isinstance(maze, Maze):
        return  # a valid pair would learn: not what this fuzzer is for
    assert refused(tmaze.train, maze, config=config) is None


# -- the Gymnasium env -----------------------------------------------------------------------------

gymnasium = pytest.importorskip("gymnasium", reason='the "gym" extra (gymnasium) is absent')
from tmaze.gym import MazeEnv  # noqa: E402  (after the importorskip)


@FUZZ
@given(
    st.one_of(st.integers(-2, 40), ODD_VALUES),
    st.one_of(st.floats(-200, 200), ODD_VALUES),
    st.one_of(st.sampled_from(["index", "cell"]), ODD_VALUES),
    st.one_of(st.sampled_from(["fixed", "varied"]), ODD_VALUES),
    st.one_of(st.sampled_from([None, "ansi", "rgb_array"]), ODD_VALUES),
    st.one_of(st.integers(-1, 70), ODD_VALUES),
    st.one_of(st.none(), st.fixed_dictionaries({"cell": CELLS}), ODD_VALUES),
    st.one_of(st.none(), st.integers(-2, 2**65), ODD_VALUES),
    st.lists(st.one_of(st.integers(-1, 4), ODD_VALUES), max_size=60),
)
def test_the_env_works_or_refuses_and_keeps_its_promises(
    max_moves, reward, observation, start, render_mode, cell_pixels, options, seed, actions
):
    env = refused(
        MazeEnv,
        M7,
        max_moves=max_moves,
        reward=reward,
        observation=observation,
        start=start,
        render_mode=render_mode,
        cell_pixels=cell_pixels,
    )
    if env is None:
        return
    assert math.isfinite(env.reward) and env.max_moves >= 1
    reset = refused(env.reset, seed=seed, options=options)
    if reset is None:
        return
    obs, info = reset
    assert env.observation_space.contains(obs)
    ended, paid = False, 0
    for action in actions:
        if ended:
            with pytest.raises(TmazeError, match="call reset"):
                env.step(action)
            return
        out = refused(env.step, action)
        if out is None:
            continue
        obs, r, terminated, truncated, info = out
        assert env.observation_space.contains(obs)
        assert info["moves"] <= env.max_moves
        paid += r != 0
        ended = terminated or truncated
        if env.render_mode is not None:
            assert env.render() is not None
    assert paid <= 1  # the goal pays once an episode


def test_the_env_examples():
    with pytest.raises(TmazeTypeError, match="max_moves must be an integer, not inf"):
        MazeEnv(M7, max_moves=math.inf)
    with pytest.raises(TmazeError, match="reward must be a finite number, not nan"):
        MazeEnv(M7, reward=math.nan)
    with pytest.raises(TmazeTypeError, match="reset options must be a dict"):
        MazeEnv(M7).reset(options="x")
    env = MazeEnv(M7)
    env.reset(options={"cell": (M7.goal[0], M7.goal[1] - 1)})
    _, r, terminated, _, _ = env.step(3)  # right, into the goal
    assert terminated and r == 100.0
    with pytest.raises(TmazeError, match="the episode has ended"):
        env.step(0)
    with pytest.raises(TmazeError, match="on a wall"):
        env.reset(options={"cell": (0, 0)})


# -- every public function, each argument given a value of the wrong kind ------------------------


def nowhere(value):
    """A path value that can never name a file here: a text is put under a missing folder (so a
    call that accepts it writes nothing into the working folder)."""
    return f"/nonexistent/{value}" if isinstance(value, str) else value


PUBLIC_CALLS = {
    "load_maze(path)": lambda v: tmaze.load_maze(v),
    "load_maze(fmt)": lambda v: tmaze.load_maze(DATA / "maze7x7.txt", fmt=v),
    "load_maze(max_cells)": lambda v: tmaze.load_maze(DATA / "maze7x7.txt", max_cells=v),
    "loads_maze(text)": lambda v: tmaze.loads_maze(v),
    "save_maze(maze)": lambda v: tmaze.save_maze(v, "/nonexistent/m.txt"),
    "save_maze(path)": lambda v: tmaze.save_maze(M7, nowhere(v)),
    "save_maze(fmt)": lambda v: tmaze.save_maze(M7, "/nonexistent/m.txt", v),
    "make_config(preset)": lambda v: tmaze.make_config(v),
    "train(preset)": lambda v: tmaze.train(M7, preset=v, episodes=-1),
    "Policy.load(path)": lambda v: tmaze.Policy.load(v, M7),
    "Policy.load(maze)": lambda v: tmaze.Policy.load(DATA / "maze7x7.txt", v),
    "Learner(maze)": lambda v: tmaze.Learner(v, LearnConfig()),
    "Learner(config)": lambda v: tmaze.Learner(M7, v),
    "plan(name)": lambda v: bench.plan((v,)),
    "plan(kind)": lambda v: bench.plan(("init",), kind=v),
    "render_tables": lambda v: tmaze.render_tables(v),
    "render_tables([v])": lambda v: tmaze.render_tables([v]),
    "table_rows": lambda v: tmaze.table_rows(v),
    "render_plots": lambda v: tmaze.render_plots(v),
    "read_records": lambda v: tmaze.read_records(v),
    "write_records(path)": lambda v: tmaze.write_records(nowhere(v), []),
    "write_records(records)": lambda v: tmaze.write_records("/nonexistent/r.json", v),
    "generate_maze(max_cells)": lambda v: tmaze.generate_maze(9, 9, max_cells=v),
    "generate_maze(carver)": lambda v: tmaze.generate_maze(9, 9, carver=v),
}


@pytest.mark.parametrize("call", PUBLIC_CALLS, ids=list(PUBLIC_CALLS))
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(value=ODD_VALUES)
def test_public_functions_refuse_a_wrong_argument_by_name(call, value):
    refused(PUBLIC_CALLS[call], value)


@FUZZ
@given(
    st.sampled_from(["experiment", "variant", "row", "impl", "size", "coverage_pct", "config"]),
    ODD_VALUES,
)
def test_report_functions_refuse_a_bad_record_with_one_line(tmp_path_factory, key, value):
    records = [dict(good_record(), **{key: value})]
    for render in (tmaze.render_tables, tmaze.table_rows, tmaze.render_plots):
        refused(render, records)


@functools.cache
def good_record() -> dict:
    return tmaze.train(M7, episodes=5, agents=1, threads=1).record()
