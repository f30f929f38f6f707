"""The result record: built from a RunStats, validated, written and read back (no taichi needed)."""

import json
import re
from dataclasses import asdict, fields

import numpy as np
import pytest
from helpers import DESIGN_RECORD_KEYS

from tmaze.core.errors import TmazeError
from tmaze.core.maze import from_grid
from tmaze.learning.learner import LearnConfig, RunStats, make_config
from tmaze.records import record as rec

GRID = np.array(
    [
        [0, 0, 0, 0, 0],
        [0, 1, 1, 1, 0],
        [0, 1, 0, 1, 0],
        [0, 1, 1, 1, 0],
        [0, 0, 0, 0, 0],
    ]
)


def make_result(**over) -> RunStats:
    config = make_config("table1", heuristic="deadend", seed=3)
    values = dict(
        episodes=12,
        moves=345,
        learning_time_s=0.5,
        compile_time_s=0.25,
        moves_per_s=690.0,
        solved=True,
        path_length=4,
        shortest_path_length=4,
        optimal=True,
        coverage_pct=100.0,
        pruned_actions=0,
        stop_reason="budget",
        config=config,
        threads=2,
    )
    values.update(over)
    return RunStats(**values)


@pytest.fixture
def maze():
    return from_grid(GRID, source="test-grid")


def test_record_has_design_names_and_config(maze):
    r = rec.make_record(
        maze, make_result(), experiment="heuristics", variant="deadend", size=5, repeat=0
    )
    rec.validate_record(r)
    for key in DESIGN_RECORD_KEYS | {"machine"}:
        assert key in r, key
    assert r["schema"] == rec.SCHEMA
    assert set(r["config"]) == {f.name for f in fields(LearnConfig)}
    assert r["config"]["heuristic"] == "deadend" and r["seed"] == 3
    assert r["maze"]["height"] == 5 and r["maze"]["free_cells"] == 8
    assert r["maze"]["digest"] == maze.digest()
    assert r["experiment"] == "heuristics" and r["repeat"] == 0
    assert r["stop_reason"] == "budget" and r["threads"] == 2
    json.dumps(r)  # plain JSON


def test_maze_info_generator(maze):
    info = rec.maze_info(maze, generator="paper", seed=42)
    assert info["generator"] == "paper" and info["seed"] == 42
    assert info["start"] == [1, 1] and info["goal"] == [3, 3]


def test_record_from_dict_with_numpy_values(maze):
    config = make_config("table2", start="varied")
    d = asdict(make_result(config=config))
    d["config"] = config
    d["moves"] = np.int64(345)
    d["coverage_pct"] = np.float64(87.5)
    r = rec.make_record(maze, d)
    rec.validate_record(r)
    assert type(r["moves"]) is int and r["config"]["start"] == "varied"


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda r: r.pop("moves"), "missing key 'moves'"),
        (lambda r: r.update(solved=1), "solved must be bool"),
        (lambda r: r.update(episodes=True), "episodes must be int"),
        (lambda r: r.update(episodes=-1), "episodes must be >= 0"),
        (lambda r: r.update(path_length="4"), "path_length must be int or null"),
        (lambda r: r.update(coverage_pct=101.0), "coverage_pct must be in 0..100"),
        (lambda r: r.update(schema=99), "schema is 99"),
        (lambda r: r["config"].pop("gamma"), "config lacks 'gamma'"),
        (lambda r: r["config"].update(agents="8"), "config.agents must be int"),
        (lambda r: r["maze"].pop("digest"), "maze.digest must be str"),
        (lambda r: r.pop("machine"), "machine must be an object"),
        (
            lambda r: r.update(moves=10**400),
            "moves must fit in 64 bits, not an integer of 1329 bits",
        ),
        (lambda r: r.update(moves=2**63), f"moves must be at most {2**63 - 1}"),
        (lambda r: r.update(learning_time_s=10**400), "learning_time_s must fit in 64 bits"),
        (lambda r: r.update(learning_time_s=float("inf")), "learning_time_s must be a finite"),
        (lambda r: r.update(moves_per_s=float("nan")), "moves_per_s must be a finite number"),
        (lambda r: r["config"].update(gamma=float("inf")), "config.gamma must be a finite"),
        (lambda r: r["config"].update(agents=-(2**70)), "config.agents must fit in 64 bits"),
        (lambda r: r["maze"].update(height=2**64), "maze.height must fit in 64 bits"),
        (lambda r: r.update(size=10**30), "size must fit in 64 bits"),
        (lambda r: r.update(status="maybe"), "status of a run's record must be 'ok', not 'maybe'"),
        (lambda r: r.update(status="failed"), "status of a run's record must be 'ok'"),
    ],
)
def test_validate_rejects(maze, change, message):
    r = rec.make_record(maze, make_result())
    change(r)
    with pytest.raises(rec.RecordError, match=message.replace("(", r"\(")):
        rec.validate_record(r)


def test_null_path_length_is_valid(maze):
    r = rec.make_record(maze, make_result(solved=False, path_length=None, optimal=False))
    rec.validate_record(r)


def test_a_seed_of_64_bits_and_status_ok_are_valid(maze):
    r = rec.make_record(maze, make_result(), status="ok")
    r["seed"] = r["config"]["seed"] = 2**64 - 1  # the generators' seeds are u64
    rec.validate_record(r)


def test_read_records_refuses_numbers_a_float_cannot_hold(tmp_path, maze):
    """JSON has no bound on numbers: an integer of 400 digits, or 1e400 (read as inf), is one
    line naming the file, the line and the key."""
    good = json.dumps(rec.make_record(maze, make_result()))
    path = tmp_path / "runs.jsonl"
    for text, message in [
        ('"moves": ' + "9" * 400, "runs.jsonl:2: moves must fit in 64 bits"),
        ('"learning_time_s": 1e400', "runs.jsonl:2: learning_time_s must be a finite number"),
    ]:
        key = text.split(":")[0]
        bad = re.sub(key + r": [^,]+", text, good)
        assert bad != good
        path.write_text(good + "\n" + bad + "\n")
        with pytest.raises(TmazeError, match=message):
            rec.read_records(path)


@pytest.mark.parametrize("name", ["runs.json", "runs.jsonl"])
def test_write_and_read_records(tmp_path, maze, name):
    records = [
        rec.make_record(maze, make_result(moves=m), repeat=i) for i, m in enumerate((1, 2, 3))
    ]
    path = tmp_path / name
    rec.write_records(path, records)
    text = path.read_text()
    if name.endswith(".jsonl"):
        assert len(text.splitlines()) == 3
    else:
        assert isinstance(json.loads(text), list)
    back = rec.read_records(path)
    assert [r["moves"] for r in back] == [1, 2, 3]
    assert not list(tmp_path.glob(".*tmp"))


def test_read_records_names_the_bad_line(tmp_path, maze):
    good = json.dumps(rec.make_record(maze, make_result()))
    bad = rec.make_record(maze, make_result())
    del bad["episodes"]
    path = tmp_path / "runs.jsonl"
    path.write_text(good + "\n" + json.dumps(bad) + "\n")
    with pytest.raises(TmazeError, match=r"runs.jsonl:2: missing key 'episodes'"):
        rec.read_records(path)
    path.write_text(good + "\n{oops\n")
    with pytest.raises(TmazeError, match=r"runs.jsonl:2: not valid JSON"):
        rec.read_records(path)


def test_csv_flattens_nested_keys(maze):
    text = rec.dumps_csv([rec.make_record(maze, make_result(), variant="deadend")])
    header, row = text.splitlines()
    assert "config.gamma" in header.split(",") and "maze.digest" in header.split(",")
    assert "deadend" in row
