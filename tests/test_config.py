"""LearnConfig is the one source of every knob: CLI flags, spec keys and record keys share names."""

import math
from dataclasses import fields

import pytest

from tmaze.cli import build_parser, main
from tmaze.cli.common import config_from_args, option_name
from tmaze.core.config import (
    INT_RANGES,
    LearnConfig,
    check_memory,
    config_fields,
    field_docs,
    make_config,
    memory_needed,
)
from tmaze.core.errors import TmazeError, did_you_mean


def test_every_field_has_a_docstring_and_a_flag_with_that_help():
    docs = field_docs()
    assert set(docs) == set(config_fields()) == {f.name for f in fields(LearnConfig)}
    train = build_parser()._subparsers._group_actions[0].choices["train"]
    helps = {a.dest: a.help for a in train._actions}
    for name in config_fields():
        assert docs[name].strip(), name
        assert helps[name].startswith(docs[name].replace("%", "%%")), name
        assert option_name(name) in train._option_string_actions


def test_flags_map_one_to_one_onto_fields():
    values = {
        "episodes": "7",
        "max_moves": "9",
        "gamma": "0.5",
        "eps_max": "0.9",
        "eps_min": "0.1",
        "decay": "0.01",
        "alpha": "1",
        "reward": "5",
        "heuristic": "deadend",
        "start": "varied",
        "agents": "3",
        "threads": "1",
        "seed": "11",
        "tie_break": "first",
        "until": "solved",
        "time_limit_s": "2.5",
        "replay": "trail",
        "trail_length": "64",
    }
    assert set(values) == set(config_fields())  # a new field must be added here too
    argv = ["train", "m.txt"] + [x for k, v in values.items() for x in (option_name(k), v)]
    config = config_from_args(build_parser().parse_args(argv))
    for name, text in values.items():
        kind = type(getattr(LearnConfig(), name))
        assert getattr(config, name) == kind(text), name


def test_old_time_limit_flag_is_an_alias():
    args = build_parser().parse_args(["train", "m.txt", "--time-limit", "3"])
    assert config_from_args(args).time_limit_s == 3.0


@pytest.mark.parametrize(
    "overrides, message",
    [
        (dict(epsiodes=3), "unknown learning option 'epsiodes' (did you mean 'episodes'?)"),
        (dict(time_limit=3), "did you mean 'time_limit_s'?"),
        (dict(heuristic="dedend"), "did you mean 'deadend'?"),
        (dict(reward=math.inf), "reward must be a finite number"),
        (dict(decay=math.inf), "decay must be a finite number"),
        (dict(gamma=math.nan), "gamma must be a finite number"),
        (dict(seed=2**64), "seed must be in 0..18446744073709551615"),
        (dict(seed=-1), "seed must be in"),
        (dict(episodes=2**70), "episodes must be in"),
        (dict(agents=2**31), "agents must be in"),
        (dict(trail_length=10**12), "trail-length must be in"),
        (dict(episodes="10"), "episodes must be int, not '10'"),
        (dict(episodes=1.5), "episodes must be int"),
        (dict(agents=True), "agents must be int, not True"),
        (dict(gamma="0.5"), "gamma must be float"),
        (dict(heuristic=3), "heuristic must be str"),
    ],
)
def test_bad_values_name_the_knob(overrides, message):
    with pytest.raises(TmazeError) as e:
        make_config(**overrides)
    assert message in str(e.value)


def test_ints_are_accepted_for_floats_and_bounds_are_inclusive():
    c = make_config(reward=5, seed=2**64 - 1, episodes=INT_RANGES["episodes"][1])
    assert c.reward == 5.0 and type(c.reward) is float and c.seed == 2**64 - 1


def test_memory_check_refuses_what_cannot_be_allocated():
    big = make_config(agents=2**31 - 1, replay="trail", trail_length=2**31 - 1)
    assert memory_needed(big, 100) > 2**60
    with pytest.raises(TmazeError, match="GiB"):
        check_memory(big, 100)
    check_memory(make_config(agents=8), 10_000)  # a normal run passes


def test_the_memory_estimate_counts_the_frontier_and_the_bfs():
    cells = 10**6
    fixed, frontier = make_config(start="fixed"), make_config(start="frontier")
    # a frontier run holds a state byte and a 4-byte buffer slot a cell on top
    assert memory_needed(frontier, cells) - memory_needed(fixed, cells) == 5 * cells
    # the grid, 16-byte exact values, two masks, start list and path, the BFS's bits beside them
    assert memory_needed(fixed, cells) >= 28 * cells
    # float mode: 32-byte values, and coverage read through numpy copies of them
    assert memory_needed(make_config(start="fixed", alpha=0.5), cells) >= 130 * cells


def test_did_you_mean():
    assert did_you_mean("epsiodes", ["episodes", "seed"]) == " (did you mean 'episodes'?)"
    assert did_you_mean("zzz", ["episodes"]) == ""


@pytest.mark.parametrize(
    "argv, hint",
    [
        (["train", "m.txt", "--epsiodes", "5"], "(did you mean '--episodes'?)"),
        (["train", "m.txt", "--time-limt=4"], "(did you mean '--time-limit'?)"),
        (["info", "m.txt", "--jsn"], "(did you mean '--json'?)"),
        (["trian", "m.txt"], "(did you mean 'train'?)"),
        (["train", "m.txt", "--tie-break", "frist"], "(did you mean 'first'?)"),
    ],
)
def test_unknown_options_suggest_the_closest(capsys, argv, hint):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert hint in err and "Traceback" not in err


@pytest.mark.parametrize("value", ["inf", "-inf", "nan", "1e999"])
def test_cli_refuses_non_finite_numbers(capsys, value):
    with pytest.raises(SystemExit):
        main(["train", "m.txt", f"--reward={value}"])
    assert "expected a finite number" in capsys.readouterr().err


def test_every_learning_path_checks_memory_before_allocating():
    # bench and batch build Learners and Sweeps directly: the check lives there, not only in the CLI
    from tmaze.core.generate import generate
    from tmaze.learning.learner import Learner
    from tmaze.learning.many_runs import PackedRuns, RunRequest

    maze = generate(7, 7)
    huge = make_config(agents=10**9)
    with pytest.raises(TmazeError, match="GiB"):
        Learner(maze, huge)
    with pytest.raises(TmazeError, match="GiB"):
        PackedRuns([RunRequest(maze, huge)])


def test_bench_refuses_agents_beyond_memory_with_one_line(capsys):
    from tmaze.cli import main

    argv = ["bench", "--sizes", "7", "--repeats", "1", "--experiment", "init", "-q"]
    assert main([*argv, "--agents", str(10**9)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tmaze: error:") and "GiB" in err[0]


@pytest.mark.parametrize("cores", [1, 2, 64])
def test_automatic_agents_are_one_fixed_number_on_any_host(monkeypatch, cores):
    # agents = 0 must name the same run everywhere: train and tui (resolve), bench and batch
    # (resolve_agents in a job's config), the packed engine (packed_config)
    from tmaze.core import config as config_module
    from tmaze.learning.many_runs import packed_config

    monkeypatch.setattr(config_module.os, "cpu_count", lambda: cores)
    auto = make_config()
    assert auto.agents == 0
    assert config_module.resolve(auto).agents == config_module.AUTO_AGENTS
    assert config_module.resolve(auto).threads == cores
    assert config_module.resolve_agents(auto).agents == config_module.AUTO_AGENTS
    assert packed_config(auto).agents == config_module.AUTO_AGENTS
    assert config_module.resolve(make_config(agents=3)).agents == 3
