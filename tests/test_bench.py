"""tmaze bench: size parsing, planning, a tiny real sweep (tables, records, plot), interruption,
the numpy reference (and its converged Q against BFS); tmaze.records.report's tables, rows and
plots."""

import importlib.util
import io
import json
import re
import sys
import time

import numpy as np
import pytest
from helpers import DATA, ROOT

from tmaze.batch import experiment_runs as pipeline
from tmaze.batch import run_payload
from tmaze.cli import main
from tmaze.cli.bench_command import run_bench
from tmaze.core.errors import TmazeError
from tmaze.core.maze import load
from tmaze.core.metrics import bfs_distances
from tmaze.experiments import numpy_reference as ref
from tmaze.experiments import paper as bench
from tmaze.records import record as rec
from tmaze.records import report

# ---------------------------------------------------------------------------------- sizes


@pytest.mark.parametrize(
    "text, sizes",
    [
        ("7:9", [7, 8, 9]),
        ("10:55:5", list(range(10, 56, 5))),
        ("7:77:10", [7, 17, 27, 37, 47, 57, 67, 77]),
        ("7,11,21", [7, 11, 21]),
        (" 21 ", [21]),
        ("9:9", [9]),
    ],
)
def test_parse_sizes(text, sizes):
    assert bench.parse_sizes(text) == sizes


@pytest.mark.parametrize(
    "text, message",
    [
        ("10:", "bad sizes '10:': expected A:B, A:B:STEP or a list"),
        ("55:10", "the range is empty"),
        ("a:b", "bad sizes 'a:b'"),
        ("0:5", r"mazes are at least 5x5 \(got 0\)"),
        ("5:10:0", "STEP must be >= 1"),
        ("7,,9", "bad sizes"),
        ("1:2:3:4", "bad sizes"),
        ("", "bad sizes"),
    ],
)
def test_parse_sizes_errors(text, message):
    with pytest.raises(TmazeError, match=message):
        bench.parse_sizes(text)


def test_cli_bad_sizes_exit_2(capsys):
    assert main(["bench", "--sizes", "55:10", "-q"]) == 2
    assert "tmaze: error: sizes '55:10'" in capsys.readouterr().err


# ---------------------------------------------------------------------------------- plan


def test_plan_paper_sizes_and_order():
    specs = bench.plan(("heuristics", "init"), repeats=5)
    heur = [s for s in specs if s.experiment == "heuristics"]
    init = [s for s in specs if s.experiment == "init"]
    assert sorted({s.size for s in heur}) == [7, 17, 27, 37, 47, 57, 67, 77]
    assert sorted({s.size for s in init}) == list(range(10, 56, 5))
    assert len(heur) == 8 * 5 * 4 and len(init) == 10 * 5 * 2
    # Table I vs Table II, first-index ties as the paper's code
    assert {s.config.episodes for s in heur} == {10000} and {s.config.episodes for s in init} == {
        5000
    }
    assert {s.config.tie_break for s in specs} == {"first"}
    assert {s.config.heuristic for s in heur} == set(
        bench.EXPERIMENTS["heuristics"].variants[i].name for i in range(4)
    )
    assert {s.config.start for s in init} == {"fixed", "varied"}
    # the variants of one (size, repeat) follow each other and share the maze and the learning seed
    first = heur[:4]
    assert len({(s.size, s.repeat, s.maze_seed, s.config.seed) for s in first}) == 1


def test_plan_seeds_are_deterministic_and_distinct():
    a = bench.plan(("init",), sizes=[10, 11], repeats=3, seed=4)
    b = bench.plan(("init",), sizes=[10, 11], repeats=3, seed=4)
    c = bench.plan(("init",), sizes=[10, 11], repeats=3, seed=5)
    assert [(s.maze_seed, s.config.seed) for s in a] == [(s.maze_seed, s.config.seed) for s in b]
    assert len({s.maze_seed for s in a}) == 6  # one maze per size and repeat
    assert {s.maze_seed for s in a}.isdisjoint({s.maze_seed for s in c})
    # a known value pins the derivation (the same mazes on every machine)
    assert bench.maze_seed(0, 21, 0) == bench.derive_seed("tmaze-bench-maze", 0, 21, 0)
    assert 0 <= bench.maze_seed(0, 21, 0) < 2**31


def test_plan_overrides_and_variants():
    specs = bench.plan(
        ("heuristics", "init"),
        sizes=[9],
        repeats=1,
        overrides=dict(episodes=7, agents=3, heuristic="deadend", start="varied"),
    )
    assert {s.config.episodes for s in specs} == {7} and {s.config.agents for s in specs} == {3}
    heur = {s.variant: s.config for s in specs if s.experiment == "heuristics"}
    assert heur["greedy"].heuristic == "greedy" and heur["greedy"].start == "fixed"  # variant wins
    init = {s.variant: s.config for s in specs if s.experiment == "init"}
    assert init["fixed"].heuristic == "deadend" and init["fixed"].start == "fixed"
    with pytest.raises(TmazeError, match="unknown experiment"):
        bench.plan(("figure9",))


def test_plan_mazes_dir(tmp_path):
    for name in ("maze7x7.txt", "maze11x11.txt"):
        (tmp_path / name).write_bytes((DATA / name).read_bytes())
    specs = bench.plan(("init",), repeats=2, mazes_dir=tmp_path)
    assert [s.row for s in specs[:4]] == ["maze11x11.txt"] * 4
    assert {s.size for s in specs} == {7, 11} and {s.path is not None for s in specs} == {True}
    (tmp_path / "bad.txt").write_text("0 1 x\n")
    with pytest.raises(TmazeError, match="bad.txt"):
        bench.plan(("init",), mazes_dir=tmp_path)


# ---------------------------------------------------------------------------------- tiny sweep


TINY = [
    "bench",
    "--sizes",
    "7:9",
    "--repeats",
    "1",
    "--episodes",
    "30",
    "--max-moves",
    "2000",
    "--agents",
    "2",
    "-q",
]


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    """One real sweep (both experiments, sizes 7..9, one repeat, 30 episodes) through the CLI."""
    folder = tmp_path_factory.mktemp("tiny")
    out = io.StringIO()
    import contextlib

    with contextlib.redirect_stdout(out):
        code = main(TINY + ["--json", str(folder / "runs.json"), "--csv", str(folder / "runs.csv")])
    return code, out.getvalue(), folder


def test_tiny_sweep_table_shape(tiny_sweep):
    code, text, _ = tiny_sweep
    assert code == 0
    assert "Figure 3: heuristics" in text and "Figure 4: fixed vs varied start" in text
    header = next(
        line for line in text.splitlines() if line.startswith("size |") and "default" in line
    )
    assert [c.strip() for c in header.split("|")] == [
        "size",
        "default",
        "greedy",
        "deadend",
        "greedy-deadend",
    ]
    # learning-time table of Figure 3: three rows 7, 8, 9, each with four numeric cells
    lines = text.splitlines()
    start = lines.index(header) + 2
    rows = lines[start : start + 3]
    assert [r.split("|")[0].strip() for r in rows] == ["7", "8", "9"]
    for r in rows:
        cells = [c.strip() for c in r.split("|")[1:]]
        assert len(cells) == 4 and all(float(c) >= 0 for c in cells)
    assert "coverage [%" in text
    assert "18 of 18 runs" in text  # 3 sizes x 4 heuristics + 3 sizes x 2 starts


def test_tiny_sweep_records_validate(tiny_sweep):
    _, _, folder = tiny_sweep
    records = rec.read_records(folder / "runs.json")  # validates every record
    assert len(records) == 3 * 4 + 3 * 2
    for r in records:
        rec.validate_record(r)
        assert r["config"]["episodes"] == 30 and r["config"]["agents"] == 2
        assert r["maze"]["generator"] == "paper" and r["maze"]["height"] == r["size"]
        assert r["impl"] == "tmaze" and r["experiment"] in ("heuristics", "init")
        assert r["episodes"] <= 30
    greedy = [r for r in records if r["variant"] == "greedy"]
    assert all(r["episodes"] < 30 or not r["solved"] for r in greedy)  # greedy stops early
    # the same maze for every variant of a size
    by_size = {}
    for r in records:
        by_size.setdefault((r["experiment"], r["size"]), set()).add(r["maze"]["digest"])
    assert all(len(d) == 1 for d in by_size.values())
    csv_lines = (folder / "runs.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + len(records) and "config.heuristic" in csv_lines[0]


def test_tiny_sweep_plot(tiny_sweep):
    _, text, folder = tiny_sweep
    assert "Figure 3 (heuristics): learning time vs size" in text
    assert "Figure 4 (init): coverage vs size" in text
    for legend in ("D default", "G greedy", "X deadend", "+ greedy-deadend", "F fixed", "V varied"):
        assert legend in text
    # report redraws the same tables and plots from the file alone
    records = rec.read_records(folder / "runs.json")
    assert report.render_tables(records) in text
    assert report.render_plots(records) in text


def test_bench_plots_are_coloured_on_a_terminal_unless_no_color(capsys, monkeypatch):
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True, raising=False)  # capsys' stdout
    argv = ["bench", "--experiment", "init", "--sizes", "7,9", "--repeats", "1"]
    argv += ["--episodes", "20", "--max-moves", "300", "-q"]
    monkeypatch.delenv("NO_COLOR", raising=False)
    assert main(argv) == 0
    assert "\x1b[" in capsys.readouterr().out
    monkeypatch.setenv("NO_COLOR", "1")
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "coverage vs size" in out and "\x1b[" not in out


def test_a_packed_sweep_reports_its_launch_and_compile_time_once():
    specs = bench.plan(("heuristics",), sizes=[7, 9], repeats=1, overrides=dict(episodes=40))
    t = time.perf_counter()
    records, summary = pipeline.run_specs(specs)
    wall = time.perf_counter() - t
    assert len(records) == 8 and summary.ran == 8 and not summary.signum
    assert 0 < summary.launch_time_s < wall and 0 < summary.compile_time_s < wall
    assert all(r["compile_time_s"] == 0 for r in records)


def test_interrupted_sweep_keeps_finished_runs(tmp_path, capsys):
    calls = []

    def run_job(payload, should_stop, on_progress):
        calls.append(payload)
        if len(calls) == 4:
            raise KeyboardInterrupt
        return run_payload(payload, should_stop, on_progress)

    out = io.StringIO()
    code = run_bench(
        ("heuristics",),
        sizes=[7, 9],
        repeats=1,
        quiet=True,
        overrides=dict(episodes=20, max_moves=1000, agents=1),
        json_path=tmp_path / "runs.jsonl",
        csv_path=tmp_path / "runs.csv",
        out=out,
        run_job=run_job,
    )
    assert code == 130
    records = rec.read_records(tmp_path / "runs.jsonl")
    assert [r["variant"] for r in records] == ["default", "greedy", "deadend"]
    assert "interrupted: kept 3 of 8 runs" in capsys.readouterr().err
    text = out.getvalue()
    assert (
        "learning time" in text
        and "greedy-deadend" not in text.split("learning time")[1].split("\n")[1]
    )


def test_reference_side_by_side_marks_capped_rows():
    out = io.StringIO()
    code = run_bench(
        ("heuristics",),
        sizes=[7],
        repeats=1,
        quiet=True,
        plot=False,
        overrides=dict(episodes=50, max_moves=5000, agents=1),
        reference_cap=300,
        out=out,
    )
    text = out.getvalue()
    assert code == 0
    assert "numpy reference" in text
    ref_line = text.split("numpy reference")[1].splitlines()[3]
    assert ref_line.split("|")[0].strip() == "7"
    cells = [c.strip() for c in ref_line.split("|")[1:]]
    assert len(cells) == 4 and all(" x" in c for c in cells)
    assert any(c.startswith(">") for c in cells)  # 300 moves cannot finish 50 default episodes
    assert "capped reference runs" in text


# ---------------------------------------------------------------------------------- plot


def test_text_plot_draws_series_legend_and_sizes():
    text = report.text_plot(
        [("a", [10, 20, 30], [0.0, 1.0, 2.0]), ("b", [10, 30], [2.0, 2.0])],
        "the title",
        "t [s]",
        markers={"a": "A"},
        width=50,
        height=14,
    )
    lines = text.splitlines()
    assert "the title" in lines[0]
    assert "A a" in text and "A b" not in text  # b gets a spare marker of its own
    marker_b = re.search(r"│ (\S) b ", text).group(1)  # its legend entry
    canvas = "\n".join(lines[1:-2])
    assert canvas.count("A") > 3 and canvas.count(marker_b) > 3
    ticks = lines[-2].split()
    assert ticks == ["10", "20", "30"]  # the sizes, as the x ticks
    assert "t [s]" in lines[-1] and "maze size" in lines[-1]
    assert report.text_plot([], "t", "y") == ""
    # a log axis drops what it cannot draw (zero) and keeps the rest
    log = report.text_plot([("a", [10, 20], [0.0, 1.0]), ("z", [10], [0.0])], "t", "y", log=True)
    assert "a" in log and " z" not in log


def test_table_rows_aggregate_each_cell(maze7):
    records = _hand_built_records(maze7)
    rows = report.table_rows(records)
    assert [(r["variant"], r["runs"]) for r in rows] == [("fixed", 3), ("varied", 3)]
    fixed = rows[0]
    assert fixed["experiment"] == "init" and fixed["size"] == 7 and fixed["impl"] == "tmaze"
    assert fixed["learning_time_s_median"] == 1.0
    assert (fixed["learning_time_s_min"], fixed["learning_time_s_max"]) == (0.5, 1.5)
    assert fixed["coverage_pct_median"] == 81.0
    assert fixed["coverage_pct_mean"] == pytest.approx(84.333, abs=1e-3)
    assert (fixed["solved"], fixed["optimal"], fixed["capped"]) == (3, 2, False)
    json.dumps(rows)  # plain data


def _hand_built_records(maze7):
    from tmaze.learning.learner import RunStats, make_config

    records = []
    for variant, t in (("fixed", 0.5), ("varied", 0.25)):
        for repeat, scale in enumerate((1.0, 2.0, 3.0)):
            config = make_config("table2", start=variant)
            result = RunStats(
                episodes=5000,
                moves=1000,
                learning_time_s=t * scale,
                compile_time_s=0.1,
                moves_per_s=2000.0,
                solved=True,
                path_length=12,
                shortest_path_length=12,
                optimal=repeat != 2,
                coverage_pct=(80.0, 81.0, 92.0)[repeat],
                pruned_actions=0,
                stop_reason="budget",
                config=config,
                threads=1,
            )
            records.append(
                rec.make_record(
                    maze7,
                    result,
                    experiment="init",
                    variant=variant,
                    size=7,
                    row="7",
                    repeat=repeat,
                    impl="tmaze",
                )
            )
    return records


def test_render_from_hand_built_records(maze7):
    records = _hand_built_records(maze7)
    text = report.render_tables(records)
    assert "1.00 ±0.50" in text and "0.500 ±0.250" in text  # median ±half range
    assert "81.0 (84.3)" in text  # median (mean) coverage
    assert "5000 / 2k / 3/3 / 2/3" in text
    assert "coverage vs size" in report.render_plots(records)


# ---------------------------------------------------------------------------------- numpy reference


@pytest.mark.parametrize("name", ["maze7x7.txt", "maze11x11.txt", "maze15x15MultiSol.txt"])
def test_reference_converges_to_bfs_values(name):
    from tmaze.learning.learner import make_config

    maze = load(DATA / name)
    out = ref.learn(
        maze, make_config("table2", start="varied", episodes=1500, max_moves=2000, seed=1)
    )
    d = bfs_distances(maze.grid, maze.goal)
    q, mask = out["q"], out["mask"]
    for a, (dr, dc) in enumerate(zip(ref.DR, ref.DC, strict=False)):
        for r, c in np.argwhere(mask[..., a]):
            if (r, c) == tuple(maze.goal):
                continue  # the agent never acts from the goal
            assert q[r, c, a] == pytest.approx(100 * 0.9 ** d[r + dr, c + dc], rel=1e-12)
    assert out["coverage_pct"] == 100.0 and out["solved"] and not out["capped"]
    assert out["path_length"] == d[maze.start]


def test_reference_deadend_prunes_branches_and_caps():
    from tmaze.learning.learner import make_config

    maze = load(DATA / "maze7x7.txt")
    out = ref.learn(maze, make_config("table1", heuristic="deadend", episodes=200, seed=2))
    assert out["pruned_actions"] > 0 and out["solved"]
    capped = ref.learn(maze, make_config("table1", episodes=200, seed=2), move_cap=25)
    assert capped["capped"] and capped["moves"] == 25
    json.dumps({k: v for k, v in capped.items() if k not in ("q", "mask")})


# ---------------------------------------------------------------------------------- bench/ scripts


def _script(name):
    import sys

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(ROOT / "bench"))


def _record(moves, learning_s, optimal=True, stop="covered"):
    """The fields of a `tmaze train --json` record frontier_scale's table reads."""
    return dict(
        maze=dict(free_cells=100),
        moves=moves,
        learning_time_s=learning_s,
        moves_per_s=moves / learning_s,
        coverage_pct=100.0,
        optimal=optimal,
        stop_reason=stop,
    )


def test_frontier_scale_row_gives_medians_of_the_repeats():
    scale = _script("frontier_scale")
    done = [(_record(900, 2.0), 3.0, 50.0), (_record(700, 1.0), 2.0, 70.0)]
    done.append((_record(800, 4.0, optimal=False), 5.0, 60.0))
    cells = [c.strip() for c in scale.row(21, "frontier", done).strip("|").split("|")]
    # size, free cells, variant, coverage, optimal; learning, wall, ratio; moves, a cell, rate, RSS
    assert cells[:5] == ["21", "100", "frontier", "100.0", "2 of 3"]
    assert cells[5:8] == ["2.0", "3.0", "1.50 (1.25-2.00)"]  # ratios 1.5, 2.0, 1.25
    assert cells[8:] == ["800", "8.0", "0.0", "60"]
    one = scale.row(21, "frontier", done[:1])
    assert "| 1.50 |" in one and "| yes |" in one  # one run: no range


@pytest.mark.slow
def test_frontier_scale_runs_each_size_the_repeats_asked(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "frontier_scale.py")]
        + ["--sizes", "21", "--only", "frontier", "--repeats", "2"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    (row,) = [x for x in proc.stdout.splitlines() if x.startswith("| 21 ")]
    assert "| frontier | 100.0 | yes |" in row
    assert re.search(r"\| \d+\.\d\d \(\d+\.\d\d-\d+\.\d\d\) \|", row)  # a ratio's range
    assert proc.stderr.count("21 frontier: wall") == 2  # a progress line a run


def test_cold_memory_reads_the_balloons_free_page_reporting(tmp_path):
    cold = _script("cold_memory")
    assert cold.free_page_reporting(tmp_path / "none") == "unknown"
    (tmp_path / "virtio0").mkdir()
    (tmp_path / "virtio0" / "device").write_text("0x0001\n")  # a network card
    (tmp_path / "virtio0" / "features").write_text("1" * 64 + "\n")
    assert cold.free_page_reporting(tmp_path) == "no"
    balloon = tmp_path / "virtio1"
    balloon.mkdir()
    (balloon / "device").write_text("0x0005\n")
    (balloon / "features").write_text("0110010" + "0" * 57 + "\n")  # bit 5: free page reporting
    assert cold.free_page_reporting(tmp_path) == "yes"
    (balloon / "features").write_text("0110000" + "0" * 57 + "\n")
    assert cold.free_page_reporting(tmp_path) == "no"


def test_c_reference_says_when_missing(tmp_path, monkeypatch):
    cref = _script("c_reference")
    monkeypatch.setenv("TMAZE_SHARED", str(tmp_path))
    monkeypatch.setenv("TMAZE_CACHE", str(tmp_path / "cache"))
    with pytest.raises(cref.CReferenceMissing, match="C reference not found: .* lacks qref.c"):
        cref.build("qref")
    assert "TMAZE_SHARED" in cref.available()


def test_c_reference_runs_and_agrees_with_bfs(tmp_path):
    cref = _script("c_reference")
    if cref.available():
        pytest.skip(f"C reference unavailable: {cref.available()}")
    from tmaze.learning.learner import make_config

    maze = load(DATA / "maze11x11.txt")
    spl = int(bfs_distances(maze.grid, maze.goal)[maze.start])
    out = cref.run_qref(DATA / "maze11x11.txt", make_config("table1", episodes=2000, seed=3))
    assert out["episodes"] == 2000 and out["moves"] > 0 and out["shortest_path_length"] == spl
    assert out["solved"] and out["optimal"] and out["path_length"] == spl
    par = cref.run_qref(
        DATA / "maze11x11.txt", make_config("table1", episodes=2000), threads=2, agents=4
    )
    assert par["threads"] == 2 and par["agents"] == 4 and par["episodes"] == 2000


def test_engine_speed_worker_runs_a_job(tmp_path):
    import subprocess
    import sys

    job = [
        dict(
            id="w|tmaze t1 a1",
            maze=str(DATA / "maze7x7.txt"),
            config=dict(heuristic="deadend", episodes=50, threads=1, agents=1, seed=0),
        )
    ]
    path = tmp_path / "jobs.json"
    path.write_text(json.dumps(job))
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "engine_speed.py"), "--worker", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    (line,) = [x for x in proc.stdout.splitlines() if x.startswith("{")]
    r = json.loads(line)
    assert (
        r["id"] == "w|tmaze t1 a1" and r["episodes"] == 50 and r["moves"] > 0 and r["threads"] == 1
    )


def test_reference_script_prints_json():
    import subprocess
    import sys

    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "bench" / "reference_numpy.py"),
            str(DATA / "maze7x7.txt"),
            "--episodes",
            "50",
            "--seed",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["episodes"] == 50 and out["moves"] > 0 and out["solved"]


@pytest.mark.parametrize(
    "signum, status, verb", [(15, 143, "terminated"), (1, 129, "hung up")], ids=["TERM", "HUP"]
)
def test_sigterm_keeps_finished_runs_as_ctrl_c_does(tmp_path, capsys, signum, status, verb):
    from tmaze.core.errors import Terminated

    calls = []

    def run_job(payload, should_stop, on_progress):
        calls.append(payload)
        if len(calls) == 3:
            raise Terminated(signum)  # what the CLI's SIGTERM and SIGHUP handler raises
        return run_payload(payload, should_stop, on_progress)

    code = run_bench(
        ("heuristics",),
        sizes=[7],
        repeats=1,
        quiet=True,
        overrides=dict(episodes=20, max_moves=1000, agents=1),
        json_path=tmp_path / "runs.json",
        out=io.StringIO(),
        run_job=run_job,
    )
    assert code == status
    assert [r["variant"] for r in rec.read_records(tmp_path / "runs.json")] == ["default", "greedy"]
    assert f"tmaze: {verb}: kept 2 of 4 runs" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    "signame, status, verb", [("SIGTERM", 143, "terminated"), ("SIGHUP", 129, "hung up")]
)
def test_sigterm_during_bench_json_writes_the_finished_runs(tmp_path, signame, status, verb):
    import signal
    import subprocess
    import sys

    out = tmp_path / "runs.json"
    argv = [sys.executable, "-m", "tmaze.cli", "bench", "--experiment", "heuristics"]
    argv += ["--sizes", "7", "--repeats", "5", "--episodes", "100000000", "--max-moves", "50"]
    argv += ["--time-limit", "0.4", "--agents", "1", "--json", str(out), "--no-plot"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        while True:  # the batch progress lines "bench: job K of 20 ...", until two have ended
            line = proc.stderr.readline()
            assert line, "bench ended before two runs finished"
            m = re.search(r"job (\d+) of 20", line)
            if m and int(m.group(1)) >= 2:
                break
        proc.send_signal(getattr(signal, signame))
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == status, err
    records = rec.read_records(out)
    assert 2 <= len(records) < 20
    assert f"tmaze: {verb}: kept {len(records)} of 20 runs" in err
    assert "Traceback" not in err
