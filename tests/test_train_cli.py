"""`tmaze train` and `tmaze solve`: the summary, --json (DESIGN's names and nothing else on stdout),
--save then solve, refused input (exit 2 with one line), and Ctrl-C (exit 130, partial summary).

Most tests call main(argv) in-process; the stdout-purity and Ctrl-C tests run the real console
script in a subprocess."""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from helpers import DATA, DESIGN_RECORD_KEYS, run

from tmaze.cli import main
from tmaze.core import metrics
from tmaze.core.generate import generate
from tmaze.core.maze import load, save
from tmaze.learning.learner import LearnConfig

MAZE11 = str(DATA / "maze11x11.txt")
MAZE7 = str(DATA / "maze7x7.txt")
TMAZE = Path(sys.executable).with_name("tmaze")


def one_error_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# --------------------------------------------------------------------------------------------------
# train


def test_train_prints_a_human_summary(capsys):
    code, out, err = run(["train", MAZE11, "--seed", "3", "-q"], capsys)
    assert code == 0
    assert err == ""
    rows = dict(line.split(":", 1) for line in out.strip().splitlines())
    assert list(rows) == ["maze", "config", "stopped", "moves", "greedy path", "coverage", "pruned"]
    assert MAZE11 in rows["maze"] and "11 x 11" in rows["maze"]
    assert "default heuristic" in rows["config"] and "fixed start" in rows["config"]
    assert "seed 3" in rows["config"]
    assert "budget after 10000 of 10000 episodes" in rows["stopped"]
    assert "24 moves (shortest 24): optimal" in rows["greedy path"]
    assert "0 actions" in rows["pruned"]


def test_train_progress_goes_to_stderr(capsys):
    code, out, err = run(["train", MAZE7, "--episodes", "300"], capsys)
    assert code == 0
    assert "learning:" in err and "100.0%" in err
    assert "learning" not in out


def test_train_json_has_designs_names_and_nothing_else(capsys):
    code, out, err = run(
        [
            "train",
            MAZE11,
            "--json",
            "--heuristic",
            "deadend",
            "--seed",
            "4",
            "--episodes",
            "3000",
            "--start",
            "varied",
        ],
        capsys,
    )
    assert code == 0
    record = json.loads(out)  # the whole of stdout is one JSON object
    assert out.count("\n") == 1
    assert DESIGN_RECORD_KEYS <= set(record)
    assert set(record["config"]) == {f.name for f in fields(LearnConfig)}
    assert record["config"]["heuristic"] == "deadend" and record["config"]["start"] == "varied"
    assert record["seed"] == record["config"]["seed"] == 4
    assert record["episodes"] == 3000 and record["stop_reason"] == "budget"
    assert record["shortest_path_length"] == 24 and record["path_length"] == 24
    assert record["optimal"] is True and record["solved"] is True
    assert record["coverage_pct"] == 100.0
    assert record["pruned_actions"] > 0
    assert record["moves"] > 0 and record["learning_time_s"] > 0
    assert record["moves_per_s"] == pytest.approx(record["moves"] / record["learning_time_s"])
    maze = load(MAZE11)
    assert record["maze"]["digest"] == maze.digest()
    assert (record["maze"]["height"], record["maze"]["width"]) == (11, 11)
    assert isinstance(record["schema"], int) and isinstance(record["tmaze_version"], str)


def test_train_json_stdout_is_pure_in_a_real_process(tmp_path):
    """Taichi's banner and init messages must not reach stdout (fd 1, not just sys.stdout)."""
    proc = subprocess.run(
        [str(TMAZE), "train", MAZE7, "--json", "--episodes", "200"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    record = json.loads(proc.stdout)
    assert record["episodes"] == 200
    assert "Traceback" not in proc.stderr


def test_train_until_without_episodes_is_unbounded_and_bare_replay_is_respawn(capsys):
    code, out, _ = run(
        ["train", MAZE11, "--until", "optimal", "--replay", "--start", "varied", "--json", "-q"],
        capsys,
    )
    assert code == 0
    record = json.loads(out)
    assert record["stop_reason"] == "optimal" and record["optimal"]
    assert record["config"]["replay"] == "respawn"
    assert record["config"]["episodes"] > 10**9 > record["episodes"]


def test_train_preset_and_overrides(capsys):
    code, out, _ = run(
        ["train", MAZE7, "--preset", "table2", "--episodes", "100", "--json", "-q"], capsys
    )
    assert code == 0
    config = json.loads(out)["config"]
    assert (config["episodes"], config["max_moves"], config["decay"]) == (100, 50000, 0.001)


def test_train_greedy_stops_early(capsys):
    code, out, _ = run(["train", MAZE11, "--heuristic", "greedy", "--json", "-q"], capsys)
    assert code == 0
    record = json.loads(out)
    assert record["stop_reason"] == "greedy" and record["episodes"] < 10000 and record["solved"]


def test_greedy_with_a_varied_start_is_refused(capsys):
    for heuristic in ("greedy", "greedy-deadend"):
        code, out, err = run(
            ["train", MAZE11, "--heuristic", heuristic, "--start", "varied"], capsys
        )
        assert code == 2 and out == ""
        line = one_error_line(err)
        assert line.startswith("tmaze: error:") and "fixed start" in line


@pytest.mark.parametrize(
    "options",
    [
        ["--episodes", "-1"],
        ["--max-moves", "0"],
        ["--gamma", "1.5"],
        ["--gamma", "0"],
        ["--alpha", "0"],
        ["--alpha", "1.2"],
        ["--eps-min", "0.9", "--eps-max", "0.5"],
        ["--eps-max", "2"],
        ["--decay", "-1"],
        ["--reward", "0"],
        ["--seed", "-1"],
        ["--threads", "-1"],
        ["--alpha", "0.5", "--replay", "trail"],
    ],
    ids=lambda o: " ".join(o),
)
def test_impossible_option_values_exit_2_with_one_line(capsys, options):
    code, out, err = run(["train", MAZE7, *options], capsys)
    assert code == 2 and out == ""
    assert one_error_line(err).startswith("tmaze: error:")


@pytest.mark.parametrize(
    "options",
    [
        ["--agents", "-1"],
        ["--agents", "x"],
        ["--episodes", "many"],
        ["--heuristic", "clever"],
        ["--start", "random"],
        ["--tie-break", "last"],
        ["--until", "never"],
        ["--time-limit", "-1"],
        ["--replay", "sometimes"],
        ["--trail-length", "0"],
        ["--preset", "table9"],
        ["--start-cell", "1"],
    ],
    ids=lambda o: " ".join(o),
)
def test_malformed_option_values_are_usage_errors(capsys, options):
    code, out, err = run(["train", MAZE7, *options], capsys)
    assert code == 2 and out == ""
    assert "Traceback" not in err and "error:" in err


def test_train_refuses_a_missing_maze_and_an_unreachable_goal(capsys, tmp_path):
    code, out, err = run(["train", tmp_path / "none.txt"], capsys)
    assert code == 2 and out == "" and "none.txt" in one_error_line(err)
    grid = np.zeros((5, 7), np.uint8)
    grid[1, 1:3] = 1
    grid[1, 4:6] = 1
    grid[3, 1:6] = 1
    path = tmp_path / "split.txt"
    path.write_text("\n".join("\t".join(map(str, row)) for row in grid))
    code, out, err = run(["train", path, "--goal-cell", "1,5"], capsys)
    assert code == 2 and out == ""
    assert "cannot reach the goal" in one_error_line(err)


# --------------------------------------------------------------------------------------------------
# --save, then solve


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory):
    """A policy learned with varied starts on the 11x11 maze (every cell knows the way)."""
    path = tmp_path_factory.mktemp("policy") / "p11.npz"
    code = main(
        ["train", MAZE11, "--start", "varied", "--episodes", "3000", "-q", "--save", str(path)]
    )
    assert code == 0
    return path


def test_train_save_reports_the_file(capsys, tmp_path):
    path = tmp_path / "p.npz"
    code, out, _ = run(["train", MAZE7, "--episodes", "500", "-q", "--save", path], capsys)
    assert code == 0 and path.exists()
    assert f"saved to {path}" in out
    assert os.listdir(tmp_path) == ["p.npz"]


def test_solve_draws_the_path(policy_file, capsys):
    code, out, err = run(["solve", MAZE11, "--policy", policy_file, "--color", "never"], capsys)
    assert code == 0 and err == ""
    lines = out.rstrip("\n").splitlines()
    maze = load(MAZE11)
    drawing = lines[: maze.height]
    assert all(len(row) == maze.width for row in drawing)
    assert drawing[1][1] == "S" and drawing[9][9] == "G"
    assert sum(row.count("*") for row in drawing) == 24 - 1  # moves minus the goal, start drawn S
    for r, row in enumerate(drawing):
        for c, ch in enumerate(row):
            assert (ch == "#") == (maze.grid[r, c] == 0)
    assert lines[-1].startswith("path: 24 moves from 1,1 to the goal (shortest 24): optimal")
    assert "\x1b[" not in out
    code, out, _ = run(["solve", MAZE11, "--policy", policy_file, "--color", "always"], capsys)
    assert code == 0 and "\x1b[" in out


def test_solve_colours_a_terminal_unless_no_color(policy_file, capsys, monkeypatch):
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True, raising=False)  # capsys' stdout
    monkeypatch.delenv("NO_COLOR", raising=False)
    code, out, _ = run(["solve", MAZE11, "--policy", policy_file], capsys)
    assert code == 0 and "\x1b[" in out
    for value in ("1", ""):  # present is enough, as the TUI reads it
        monkeypatch.setenv("NO_COLOR", value)
        code, out, _ = run(["solve", MAZE11, "--policy", policy_file], capsys)
        assert code == 0 and "\x1b[" not in out and "path: 24 moves" in out
    code, out, _ = run(["solve", MAZE11, "--policy", policy_file, "--color", "always"], capsys)
    assert code == 0 and "\x1b[" in out  # asked for: NO_COLOR names only the default


def test_solve_json(policy_file, capsys):
    code, out, _ = run(
        ["solve", MAZE11, "--policy", policy_file, "--json", "--from", "5,5"], capsys
    )
    assert code == 0
    record = json.loads(out)
    maze = load(MAZE11)
    d = int(metrics.bfs_distances(maze.grid, maze.goal)[5, 5])
    assert record["from"] == [5, 5] and record["goal"] == [9, 9]
    assert record["reached"] is True and record["optimal"] is True
    assert record["path_length"] == record["shortest_path_length"] == d
    assert record["path"][0] == [5, 5] and record["path"][-1] == [9, 9]
    assert len(record["path"]) == d + 1


def test_solve_exits_1_when_the_policy_does_not_reach_the_goal(capsys, tmp_path):
    path = tmp_path / "empty.npz"
    assert main(["train", MAZE7, "--episodes", "0", "-q", "--save", str(path)]) == 0
    capsys.readouterr()
    code, out, _ = run(["solve", MAZE7, "--policy", path, "--color", "never"], capsys)
    assert code == 1
    assert "without reaching the goal" in out
    code, out, _ = run(["solve", MAZE7, "--policy", path, "--json"], capsys)
    assert code == 1 and json.loads(out)["reached"] is False


def test_solve_refuses_a_policy_for_another_maze(policy_file, capsys, tmp_path):
    other = tmp_path / "other.txt"
    save(generate(11, 11, seed=5), other)
    code, out, err = run(["solve", other, "--policy", policy_file], capsys)
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert line.startswith("tmaze: error:") and "another maze" in line


def test_solve_refuses_broken_policy_files(policy_file, capsys, tmp_path):
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(policy_file.read_bytes()[:100])
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, weights=np.ones(4))
    npy = tmp_path / "bare.npy"
    np.save(npy, np.ones(4))
    for path in (truncated, foreign, npy, tmp_path / "missing.npz", tmp_path):
        code, out, err = run(["solve", MAZE11, "--policy", path], capsys)
        assert code == 2 and out == "", path
        line = one_error_line(err)
        assert line.startswith("tmaze: error:") and str(path) in line


def test_solve_refuses_a_start_that_is_not_a_free_cell(policy_file, capsys):
    for cell in ("0,0", "50,50", "-1,3"):
        code, out, err = run(["solve", MAZE11, "--policy", policy_file, f"--from={cell}"], capsys)
        assert code == 2 and out == ""
        assert one_error_line(err).startswith("tmaze: error:")


def test_solve_needs_a_policy(capsys):
    code, out, err = run(["solve", MAZE11], capsys)
    assert code == 2 and "--policy" in err


# --------------------------------------------------------------------------------------------------
# Ctrl-C


@pytest.fixture(scope="module")
def big_maze_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("big") / "perfect151.txt"
    save(generate(151, 151, seed=1), path)
    return path


def interrupt_train(maze_file, *options):
    """Start `tmaze train` with an endless budget, wait for its first progress line, let it learn
    about 1.5 s, send SIGINT; returns (status, stdout, stderr, seconds from SIGINT to exit)."""
    proc = subprocess.Popen(
        [
            str(TMAZE),
            "train",
            str(maze_file),
            "--episodes",
            str(10**9),
            "--max-moves",
            str(10**6),
            *options,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        first = proc.stderr.readline()  # progress lines start once learning does
        assert first.startswith("learning"), first
        time.sleep(1.5)
        assert proc.poll() is None
        t = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        return proc.returncode, out, first + err, time.monotonic() - t
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_with_a_partial_summary(big_maze_file, tmp_path):
    saved = tmp_path / "partial.npz"
    code, out, err, seconds = interrupt_train(big_maze_file, "--save", str(saved))
    assert code == 130
    assert "Traceback" not in err
    assert seconds < 10
    rows = dict(line.split(":", 1) for line in out.strip().splitlines())
    assert "cancelled after" in rows["stopped"]
    episodes = int(rows["stopped"].split("after")[1].split("of")[0])
    assert 0 < episodes < 10**9
    assert saved.exists()  # the partial policy is saved, and whole
    from tmaze.learning import policy as policies

    assert policies.load(saved, load(big_maze_file)).mask.shape == (151, 151)


@pytest.mark.slow
def test_ctrl_c_with_json_prints_the_partial_record(big_maze_file):
    code, out, err, _ = interrupt_train(big_maze_file, "--json")
    assert code == 130
    assert "Traceback" not in err
    record = json.loads(out)
    assert record["stop_reason"] == "cancelled"
    assert 0 < record["episodes"] < 10**9 and record["moves"] > 0


def test_train_refuses_a_frontier_run_that_would_not_fit_in_memory(monkeypatch, capsys):
    # the memory check counts the frontier's bytes: a machine with just enough memory for the
    # same run with fixed starts refuses the frontier one, in one line, before learning
    from tmaze.core import config

    path = str(DATA / "maze31x31.txt")
    cells = 31 * 31
    fixed = config.make_config(start="fixed", heuristic="deadend", replay="respawn")
    monkeypatch.setattr(config, "available_memory", lambda: config.memory_needed(fixed, cells))
    argv = ["train", path, "--heuristic", "deadend", "--replay", "--episodes", "20", "-q"]
    assert main([*argv, "--start", "frontier"]) == 2
    err = capsys.readouterr().err
    assert "GiB" in err and err.count("\n") == 1
    assert main([*argv, "--start", "fixed"]) == 0
