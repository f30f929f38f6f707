"""The packed engine and the PackedRuns API: a packed run is the one-thread async run of the same
agents, move for move; a run's result is the same alone or packed with others, on any thread
count; invariants with many agents; stop reasons."""

from dataclasses import asdict, replace

import numpy as np
import pytest
from helpers import DATA, mask_reaches_goal

from tmaze.core import config, metrics
from tmaze.core.config import AUTO_AGENTS
from tmaze.core.errors import TmazeError
from tmaze.core.generate import generate
from tmaze.core.maze import from_grid, load
from tmaze.core.metrics import UNKNOWN
from tmaze.learning.learner import Learner, make_config
from tmaze.learning.many_runs import PackedRuns, RunRequest, packed_config

TIMINGS = ("learning_time_s", "compile_time_s", "moves_per_s")


def outcome(done) -> dict:
    """Everything of a finished run but its timings."""
    fields = {k: v for k, v in asdict(done.result).items() if k not in TIMINGS}
    return dict(fields, value=done.value.tolist(), mask=done.mask.tolist())


def run_all(jobs, threads=1, **kw) -> list:
    """Finished runs in job order (each job exactly once)."""
    out = list(PackedRuns(jobs, threads=threads, **kw).run())
    assert sorted(d.index for d in out) == list(range(len(jobs)))
    return sorted(out, key=lambda d: d.index)


CASES = [
    dict(heuristic="default", start="fixed"),
    dict(heuristic="default", start="varied", tie_break="random"),
    dict(heuristic="greedy-deadend", start="fixed"),
    dict(heuristic="deadend", start="varied"),
    dict(heuristic="greedy", start="fixed", alpha=0.5),
    dict(heuristic="deadend", start="fixed", alpha=0.7, tie_break="random"),
]


def assert_same_run(maze, config):
    """The packed run of `config` is the one-thread async run (the Learner's), move for move."""
    learner = Learner(maze, config)
    for _ in learner.run():
        pass
    expected = learner.result()
    (done,) = run_all([RunRequest(maze, config)])
    got = done.result
    for name in (
        "episodes",
        "moves",
        "solved",
        "path_length",
        "optimal",
        "coverage_pct",
        "pruned_actions",
        "shortest_path_length",
    ):
        assert getattr(got, name) == getattr(expected, name), name
    # equal values for every action left; a pruned action's value is never read again and the
    # packed engine forgets it (its value becomes a wall, so a cell's values give its actions;
    # a replay may write it once more)
    assert np.array_equal(done.mask, learner.mask().ravel())
    left = ((done.mask[:, None] >> np.arange(4, dtype=np.uint8)) & 1).ravel() == 1
    assert np.array_equal(done.value[left], learner.values().ravel()[left])
    if config.replay == "off":
        assert np.all(done.value[~left] == (UNKNOWN if config.exact else 0.0))
    assert got.stop_reason == expected.stop_reason


NEW_CASES = [
    dict(heuristic="default", start="varied", replay="trail", trail_length=32),
    dict(heuristic="deadend", start="fixed", replay="respawn", trail_length=8),
    dict(heuristic="deadend", start="frontier", replay="respawn", trail_length=16),
    dict(heuristic="default", start="frontier", alpha=0.5),
]


@pytest.mark.slow
@pytest.mark.parametrize("agents", [1, 3, 8])
@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(map(str, c.values())))
def test_the_packed_run_is_the_one_thread_async_run(case, agents):
    # one thread: the async engine's one worker moves its agents in the packed run's turns, and
    # the Learner's chunks are whole turns
    config = make_config("table2", episodes=150, agents=agents, threads=1, seed=11, **case)
    assert_same_run(load(DATA / "maze15x15.txt"), config)


@pytest.mark.parametrize("agents", [1, 3, 8])
@pytest.mark.parametrize("case", NEW_CASES, ids=lambda c: "-".join(map(str, c.values())))
def test_replay_and_frontier_runs_are_the_one_thread_async_run(case, agents):
    # frontier starts too: the worker compacts its frontier segment after each round, as the
    # packed run compacts its buffer
    maze = generate(13, 13, kind="perfect", seed=4)
    config = make_config("table2", episodes=60, agents=agents, threads=1, seed=3, **case)
    assert_same_run(maze, config)


@pytest.mark.parametrize("until", ["optimal", "covered"])
def test_until_optimal_and_covered_stop_the_packed_run_when_they_hold(until):
    maze = load(DATA / "maze15x15.txt")
    config = make_config(heuristic="deadend", start="varied", until=until, seed=2, agents=4)
    (done,) = run_all([RunRequest(maze, config)], threads=2)
    r = done.result
    assert r.stop_reason == until
    if until == "optimal":
        assert r.optimal
    else:
        assert r.coverage_pct == 100.0


@pytest.mark.slow
def test_until_covered_stops_at_the_coverage_the_maze_allows():
    # a free pocket walled off from the goal: full coverage is out of reach, the reachable
    # cells' coverage is what `until covered` waits for
    grid = np.zeros((7, 9), np.uint8)
    grid[1, 1:6] = grid[1:6, 5] = 1  # the start's corridor to the goal
    grid[5, 1:4] = 1  # the pocket
    maze = from_grid(grid, (1, 1), (5, 5))
    config = make_config(start="varied", until="covered", seed=1, agents=2)
    (done,) = run_all([RunRequest(maze, config)])
    assert done.result.stop_reason == "covered"
    assert done.result.coverage_pct == pytest.approx(metrics.reachable_pct(maze))
    learner = Learner(maze, config)
    for _ in learner.run():
        pass
    assert learner.result().stop_reason == "covered"
    assert learner.result().coverage_pct == done.result.coverage_pct


def mixed_jobs():
    """Runs of different sizes, flags and agent counts (exact and float groups)."""
    jobs = []
    for i, size in enumerate((7, 21, 12, 31)):
        maze = generate(size, size, kind="paper", seed=100 + i)
        for case in CASES[:4]:
            jobs.append(
                RunRequest(maze, make_config("table2", episodes=120, seed=i, agents=3, **case))
            )
    jobs.append(
        RunRequest(load(DATA / "maze11x11.txt"), make_config(alpha=0.5, episodes=50, seed=5))
    )
    return jobs


def test_a_packed_run_equals_the_same_run_alone():
    jobs = mixed_jobs()
    together = run_all(jobs, in_flight=7)  # packings change as runs end and others come in
    for k in (0, 5, 10, len(jobs) - 1):
        (alone,) = run_all([jobs[k]])
        assert outcome(alone) == outcome(together[k])


def test_runs_start_biggest_maze_first_in_job_order_among_equals():
    # one run in flight at a time: runs end in the order they start
    mazes = [generate(n, n, kind="paper", seed=n) for n in (9, 21, 15, 21)]
    jobs = [RunRequest(m, make_config("table2", episodes=3, seed=i)) for i, m in enumerate(mazes)]
    order = [d.index for d in PackedRuns(jobs, threads=1, in_flight=1).run()]
    assert order == [1, 3, 2, 0]


def test_known_shortest_paths_are_taken_as_given():
    maze = load(DATA / "maze11x11.txt")
    job = RunRequest(maze, make_config("table2", episodes=5, seed=1))
    (found,) = run_all([job])
    (given,) = run_all([job], shortest={maze.digest(): 3})  # no BFS for this maze
    assert found.result.shortest_path_length == metrics.shortest_path_length(maze) != 3
    assert given.result.shortest_path_length == 3


@pytest.mark.slow
def test_results_do_not_depend_on_the_thread_count():
    jobs = mixed_jobs()
    one = [outcome(d) for d in run_all(jobs, threads=1)]
    two = [outcome(d) for d in run_all(jobs, threads=2, in_flight=5)]
    assert one == two


def test_many_agents_keep_the_invariants():
    maze = generate(25, 25, kind="perfect", seed=3)
    config = make_config("table2", heuristic="deadend", start="varied", episodes=400, agents=16)
    (done,) = run_all([RunRequest(maze, config)], threads=2)
    r = done.result
    assert r.episodes == 400 and r.stop_reason == "budget"
    assert done.result.config.agents == 16 and done.result.threads == 1
    # every learned D is the length of a real path: never below the BFS distance after the move
    w = maze.width
    dist = metrics.bfs_distances(np.asarray(maze.grid), maze.goal).ravel()
    d = done.value.reshape(-1, 4)
    step = np.array([-w, w, -1, 1])
    cells, acts = np.nonzero(d < UNKNOWN)
    assert cells.size > 0
    assert np.all(d[cells, acts] >= dist[cells + step[acts]])
    # pruning never cuts a free cell off the goal
    free = np.asarray(maze.grid, bool).ravel()
    assert mask_reaches_goal(maze, done.mask)[free].all()


def test_stop_reasons_and_default_agents():
    maze = load(DATA / "maze31x31.txt")
    jobs = [
        RunRequest(maze, make_config(heuristic="greedy", seed=1)),
        RunRequest(maze, make_config(until="solved", episodes=10**9, seed=2)),
        RunRequest(maze, make_config("table2", episodes=30, seed=3)),
    ]
    greedy, solved, budget = run_all(jobs, threads=2)
    assert greedy.result.stop_reason == "greedy" and greedy.result.solved
    assert greedy.result.episodes < 10000
    assert solved.result.stop_reason == "solved" and solved.result.solved
    assert budget.result.stop_reason == "budget" and budget.result.episodes == 30
    assert greedy.result.config.agents == AUTO_AGENTS
    assert packed_config(replace(jobs[0].config, threads=7)) == greedy.result.config


def test_a_time_limit_is_what_the_packed_engine_refuses():
    maze = load(DATA / "maze7x7.txt")
    with pytest.raises(TmazeError, match="packed engine"):
        PackedRuns([RunRequest(maze, make_config(time_limit_s=1.0))])


def test_a_sweep_whose_biggest_maze_would_not_fit_in_memory_is_refused(monkeypatch):
    small, big = load(DATA / "maze7x7.txt"), generate(41, 41, kind="paper", seed=1)
    c = make_config(agents=8)
    jobs = [RunRequest(small, c), RunRequest(big, c), RunRequest(small, c)]
    need = config.memory_needed(c, big.height * big.width)
    monkeypatch.setattr(config, "available_memory", lambda: need - 1)
    with pytest.raises(TmazeError, match="GiB"):
        PackedRuns(jobs)
    monkeypatch.setattr(config, "available_memory", lambda: need)
    PackedRuns(jobs)
    # a float run of the same maze needs more (8-byte values) than the exact one: it is checked
    floats = [RunRequest(big, c), RunRequest(big, make_config(agents=8, alpha=0.5))]
    with pytest.raises(TmazeError, match="GiB"):
        PackedRuns(floats)


def test_train_deterministic_gives_one_result_for_any_threads(capsys):
    import json

    from tmaze.cli import main

    out = []
    for threads in ("1", "2"):
        argv = [
            "train",
            str(DATA / "maze15x15.txt"),
            "--deterministic",
            "--json",
            "--agents",
            "6",
            "--threads",
            threads,
            "--episodes",
            "80",
            "--start",
            "varied",
        ]
        assert main(argv) == 0
        record = json.loads(capsys.readouterr().out)
        assert record["threads"] == 1 and record["config"]["agents"] == 6
        out.append({k: v for k, v in record.items() if k not in TIMINGS + ("time", "machine")})
    assert out[0] == out[1]
    assert out[0]["episodes"] == 80 and out[0]["stop_reason"] == "budget"


def test_train_deterministic_with_replay_and_frontier_is_the_same_for_any_threads(capsys):
    import json

    from tmaze.cli import main

    out = []
    for threads in ("1", "2"):
        argv = ["train", str(DATA / "maze15x15.txt"), "--deterministic", "--json", "--quiet"]
        argv += ["--threads", threads, "--start", "frontier", "--replay", "respawn"]
        argv += ["--agents", "4", "--episodes", "300", "--heuristic", "deadend"]
        assert main(argv) == 0
        record = json.loads(capsys.readouterr().out)
        out.append({k: v for k, v in record.items() if k not in TIMINGS + ("time", "machine")})
    assert out[0] == out[1]
    assert out[0]["config"]["replay"] == "respawn" and out[0]["config"]["start"] == "frontier"


def test_a_deterministic_run_reports_progress_between_its_launches():
    """PackedLearner.run: progress after each launch of about chunk_s seconds (what `tmaze train
    --deterministic` shows while a long run learns), then the result."""
    from tmaze.learning.many_runs import PackedLearner

    maze = generate(101, 101, kind="perfect", seed=2)
    c = make_config("table1", heuristic="deadend", start="varied", episodes=20_000, seed=1)
    learner = PackedLearner(maze, c)
    events = list(learner.run(chunk_s=0.001, coverage=True))
    assert len(events) > 2 and not any(e.done for e in events[:-1]) and events[-1].done
    assert [e.moves for e in events] == sorted(e.moves for e in events)
    assert events[-1].moves == learner.result().moves > events[0].moves


def test_train_deterministic_refuses_a_time_limit(capsys):
    from tmaze.cli import main

    argv = ["train", str(DATA / "maze7x7.txt"), "--deterministic", "--time-limit-s", "1"]
    assert main(argv) == 2
    assert "time limit" in capsys.readouterr().err


def bench_records(threads: int) -> list:
    from tmaze.batch import experiment_runs as pipeline
    from tmaze.experiments import paper as bench

    specs = bench.plan(
        ("heuristics", "init"),
        sizes=[7, 10],
        repeats=2,
        overrides=dict(threads=threads, episodes=60),
    )
    records, summary = pipeline.run_specs(specs)
    assert not summary.signum and summary.compile_time_s is not None
    drop = TIMINGS + ("time", "machine")
    return [{k: v for k, v in r.items() if k not in drop} for r in records]


def test_bench_records_are_the_same_for_any_thread_count():
    one, two = bench_records(1), bench_records(2)
    assert len(one) == 2 * 2 * (4 + 2)
    assert one == two  # in plan order, field by field
    # bench keeps the paper's protocol (one agent a run), packed on one thread a run
    assert all(r["threads"] == 1 and r["config"]["agents"] == 1 for r in one)


def test_records_say_which_engine_learned_them(tmp_path):
    from helpers import quiet

    from tmaze import batch

    spec = tmp_path / "s.toml"
    spec.write_text(
        'output = "r.jsonl"\n[mazes]\nfiles = ["' + str(DATA / "maze7x7.txt") + '"]\n'
        "[config]\nepisodes = 30\ntime_limit_s = [0, 30]\n"
    )
    assert batch.run_sweep(batch.load_spec(spec), progress=quiet()).failed == 0
    import json

    records = [json.loads(x) for x in (tmp_path / "r.jsonl").read_text().splitlines()]
    engines = {r["config"]["time_limit_s"]: r["engine"] for r in records}
    # only a learning time limit takes the asynchronous engine
    assert engines == {0.0: "packed", 30.0: "async"}
