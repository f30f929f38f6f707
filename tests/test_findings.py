"""The paper's protocol by default in `tmaze bench`, the "reproduced?" block of the paper's findings
(bench, report, JSON) and the figures' default axes, on a fixed seed set."""

import contextlib
import io
import json

import numpy as np
import pytest

from tmaze.cli import main
from tmaze.experiments import findings
from tmaze.experiments import paper as bench
from tmaze.learning.learner import RunStats, make_config
from tmaze.records import record as rec

SIZES = "10,15,30"
"""With 3 repeats and seed 0, every finding holds on these sizes (both experiments run each)."""


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """`tmaze bench` with the default protocol on a fixed seed set: stdout, records, figures."""
    folder = tmp_path_factory.mktemp("findings")
    out = io.StringIO()
    argv = ["bench", "--sizes", SIZES, "--repeats", "3", "--seed", "0", "-q", "--no-plot"]
    argv += ["--json", str(folder / "runs.json"), "--figures", str(folder / "figs")]
    with contextlib.redirect_stdout(out):
        code = main(argv)
    assert code == 0
    return out.getvalue(), rec.read_records(folder / "runs.json"), folder


def _medians(records, experiment, metric="moves", reduce=np.median):
    """{(variant, size): reduce(metric)} of one experiment, computed here, not by
    tmaze.records.report."""
    cells = {}
    for r in records:
        if r["experiment"] == experiment:
            cells.setdefault((r["variant"], r["size"]), []).append(r[metric])
    return {k: float(reduce(v)) for k, v in cells.items()}


@pytest.mark.slow
def test_the_default_bench_runs_one_agent_per_run_with_first_index_ties(sweep):
    text, records, _ = sweep
    assert len(records) == 3 * 3 * (4 + 2)
    assert {r["config"]["agents"] for r in records} == {1}
    assert {r["config"]["tie_break"] for r in records} == {"first"}
    assert {r["config"]["episodes"] for r in records if r["experiment"] == "heuristics"} == {10000}
    assert {r["config"]["episodes"] for r in records if r["experiment"] == "init"} == {5000}
    # every table says which protocol made it
    headings = [line for line in text.splitlines() if line.startswith("Figure ")]
    assert len(headings) == 2
    assert all(
        h.endswith("1 agent, 3 repeats per cell, a maze per size and repeat") for h in headings
    )


def test_the_scale_experiment_and_agents_n_keep_their_own_settings():
    scale = bench.plan(("scale",), sizes=[101], repeats=1)
    assert {s.config.agents for s in scale} == {0} and {s.config.tie_break for s in scale} == {
        "random"
    }
    many = bench.plan(("heuristics", "init"), sizes=[7], repeats=1, overrides=dict(agents=8))
    assert {s.config.agents for s in many} == {8}


def test_the_block_ends_the_output_and_every_finding_holds_on_this_seed_set(sweep):
    text, records, _ = sweep
    block = text[text.index("reproduced?") :]
    lines = block.splitlines()
    assert "1 agent, 3 repeats per cell, a maze per size and repeat" in lines[0]
    marks = [line.split()[0] for line in lines[1:7]]
    assert marks == ["\u2714"] * 6
    assert lines[7].strip() == "6 of 6 reproduced"
    assert lines[8].startswith("54 of 54 runs") and len(lines) == 9  # then the status


def test_the_block_says_what_the_records_say(sweep):
    """Each verdict and number, recomputed from the records without tmaze.records.report."""
    text, records, _ = sweep
    by_id = {f["id"]: f for f in findings.paper_findings(records)["findings"]}
    work = _medians(records, "heuristics")
    order = [work[(v, 30)] for v in ("default", "deadend", "greedy", "greedy-deadend")]
    assert order == sorted(order, reverse=True) and len(set(order)) == 4
    assert by_id["fig3-order"]["moves"]["default"] == order[0]
    chain = " > ".join(f"{m / 1e6:.2f} M" for m in order)
    assert f"order at 30: default > deadend > greedy > greedy-deadend: {chain} moves" in text
    ratio = work[("default", 30)] / work[("greedy", 30)]
    assert by_id["fig3-greedy-speedup"]["ratio"] == pytest.approx(ratio) and ratio >= 3
    assert f"{ratio:.2f}x" in text
    init = _medians(records, "init")
    assert all(init[("varied", s)] < init[("fixed", s)] for s in (10, 15, 30))
    assert "varied start faster than fixed, every size: at 3 of 3 sizes" in text
    cover = _medians(records, "init", "coverage_pct", np.mean)
    assert all(cover[("varied", s)] >= cover[("fixed", s)] for s in (10, 15, 30))
    low = min(cover[(v, s)] for v in ("fixed", "varied") for s in (15, 30))
    assert low >= 98.5 and f"lowest {low:.1f} %" in text
    for variant in ("default", "greedy", "deadend", "greedy-deadend"):
        assert work[(variant, 10)] < work[(variant, 15)] < work[(variant, 30)]


def test_report_prints_the_same_block_and_its_json_carries_it(sweep, capsys):
    text, records, folder = sweep
    assert main(["report", str(folder / "runs.json"), "--no-plot"]) == 0
    printed = capsys.readouterr().out
    in_bench = text[text.index("reproduced?") : text.index("54 of 54 runs")]
    assert printed[printed.index("reproduced?") :] == in_bench
    assert main(["report", str(folder / "runs.json"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    block = data["reproduced"]
    assert block["reproduced"] == block["of"] == 6
    assert [f["id"] for f in block["findings"]] == [
        "fig3-order",
        "fig3-greedy-speedup",
        "growth",
        "fig4-varied-faster",
        "fig4-coverage-varied",
        "fig4-coverage-99",
    ]
    assert all(f["reproduced"] is True and f["numbers"] for f in block["findings"])
    assert block["protocol"] == {
        "heuristics": "1 agent, 3 repeats per cell, a maze per size and repeat",
        "init": "1 agent, 3 repeats per cell, a maze per size and repeat",
    }
    assert {c["experiment"] for c in data["cells"]} == {"heuristics", "init"}


def test_figures_plot_moves_by_default_with_a_caption(sweep):
    _, _, folder = sweep
    svg = (folder / "figs" / "figure3-heuristics.svg").read_text()
    assert "learning work [million moves]" in svg and "learning time [s]" not in svg
    assert "maze size (width = height)" in svg
    assert "Learning work in agent moves" in svg
    assert "1 agent per run, a maze per size and repeat" in svg
    assert "5.5 µs" in svg and "greedy-deadend (paper)" in svg
    fig4 = (folder / "figs" / "figure4-init.svg").read_text()
    assert "learning work [million moves]" in fig4 and "Coverage: the mean of the runs" in fig4


@pytest.mark.slow
def test_figures_time_plots_seconds(sweep, tmp_path, capsys):
    _, _, folder = sweep
    argv = ["report", str(folder / "runs.json"), "--no-plot", "--figures", str(tmp_path)]
    assert main(argv + ["--figures-time"]) == 0
    svg = (tmp_path / "figure3-heuristics.svg").read_text()
    assert "learning time [s]" in svg and "million moves" not in svg
    assert "Learning time in seconds" in svg


def test_figures_time_without_figures_is_refused(sweep, capsys):
    _, _, folder = sweep
    assert main(["report", str(folder / "runs.json"), "--figures-time"]) == 2
    assert "--figures-time needs --figures" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------
# Hand-built records: failed findings, other protocols, streams without the marks


def _record(maze, experiment, variant, size, repeat, moves, coverage=100.0, agents=1):
    override = dict(heuristic=variant) if experiment == "heuristics" else dict(start=variant)
    preset = "table1" if experiment == "heuristics" else "table2"
    config = make_config(preset, agents=agents, **override)
    result = RunStats(
        episodes=100,
        moves=moves,
        learning_time_s=moves / 1e7,
        compile_time_s=0.0,
        moves_per_s=1e7,
        solved=True,
        path_length=12,
        shortest_path_length=12,
        optimal=True,
        coverage_pct=coverage,
        pruned_actions=0,
        stop_reason="budget",
        config=config,
        threads=1,
    )
    return rec.make_record(
        maze,
        result,
        experiment=experiment,
        variant=variant,
        size=size,
        row=str(size),
        repeat=repeat,
        impl="tmaze",
    )


def _heuristics(maze, work, agents=1):
    """work: {variant: [moves at size 7, moves at size 9]}, two repeats each."""
    return [
        _record(maze, "heuristics", v, size, rep, moves, agents=agents)
        for v, values in work.items()
        for size, moves in zip((7, 9), values, strict=True)
        for rep in range(2)
    ]


def test_a_broken_order_and_a_small_speedup_are_crossed_with_their_numbers(maze7):
    work = {
        "default": [100, 5_000_000],
        "greedy": [10, 2_000_000],
        "deadend": [90, 5_100_000],  # more work than default: the paper's order breaks
        "greedy-deadend": [5, 1_000_000],
    }
    block = findings.paper_findings(_heuristics(maze7, work, agents=8))
    by_id = {f["id"]: f for f in block["findings"]}
    assert not by_id["fig3-order"]["reproduced"]
    assert by_id["fig3-order"]["numbers"].startswith("5.00 M < 5.10 M > 2.00 M > 1.00 M moves")
    assert not by_id["fig3-greedy-speedup"]["reproduced"]
    assert by_id["fig3-greedy-speedup"]["numbers"].startswith("2.50x")
    assert by_id["growth"]["reproduced"]  # every curve rises from 7 to 9
    # one maze file stands for every size here: the protocol names it
    made = f"8 agents, 2 repeats per cell, maze {maze7.source}"
    assert block["protocol"] == {"heuristics": made}
    text = findings.render_findings(block)
    assert f"({made})" in text.splitlines()[0]
    assert "\u2718 Fig. 3: order at 9" in text and "1 of 3 reproduced; bench/README.md" in text


def test_a_curve_that_falls_with_size_is_crossed(maze7):
    work = {
        "default": [5_000_000, 100],
        "greedy": [10, 20],
        "deadend": [90, 95],
        "greedy-deadend": [5, 6],
    }
    by_id = {f["id"]: f for f in findings.paper_findings(_heuristics(maze7, work))["findings"]}
    assert not by_id["growth"]["reproduced"]
    assert "lowest -1.00 (default); falls at 1 of 4 steps" in by_id["growth"]["numbers"]


def test_rank_correlation():
    assert findings.rank_correlation([1, 2, 3, 4], [1, 5, 6, 100]) == pytest.approx(1.0)
    assert findings.rank_correlation([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)
    assert findings.rank_correlation([1, 2, 3, 4], [1, 3, 2, 4]) == pytest.approx(0.8)
    assert np.isnan(findings.rank_correlation([1, 2, 3], [5, 5, 5]))


def test_a_stream_that_cannot_encode_the_marks_gets_ascii(maze7, tmp_path, monkeypatch):
    work = {
        "default": [100, 5_000_000],
        "greedy": [10, 1_000_000],
        "deadend": [90, 4_000_000],
        "greedy-deadend": [5, 900_000],
    }
    path = tmp_path / "runs.json"
    rec.write_records(path, _heuristics(maze7, work))
    raw = io.BytesIO()
    stream = io.TextIOWrapper(raw, encoding="ascii", errors="replace")  # the tables have a ±
    monkeypatch.setattr("sys.stdout", stream)
    assert main(["report", str(path), "--no-plot"]) == 0
    stream.flush()
    text = raw.getvalue().decode("ascii")
    lines = text[text.index("reproduced?") :].splitlines()
    assert [line.split()[0] for line in lines[1:-1]] == ["ok", "ok", "ok"]
    assert findings.can_encode(io.StringIO(), "\u2714")
    assert not findings.can_encode(stream, "\u2714")


def test_runs_of_other_experiments_have_no_block(maze7):
    records = [_record(maze7, "heuristics", "default", 7, 0, 100)]
    records[0]["experiment"] = "my sweep"
    assert findings.paper_findings(records)["findings"] == []
    assert findings.render_findings(findings.paper_findings(records)) == ""


def test_same_maze_says_so(capsys):
    argv = ["bench", "--experiment", "init", "--same-maze", "--sizes", "7", "--repeats", "2"]
    assert main(argv + ["--episodes", "20", "--max-moves", "300", "-q", "--no-plot"]) == 0
    heading = capsys.readouterr().out.splitlines()[0]
    assert heading.endswith("1 agent, 2 repeats per cell, one maze per size, learned every repeat")


@pytest.mark.slow
def test_the_default_bench_reproduces_what_bench_readme_says(capsys):
    """`tmaze bench` as it comes: the verdicts bench/README.md explains, with its numbers."""
    assert main(["bench", "-q", "--no-plot"]) == 0
    text = capsys.readouterr().out
    lines = text[text.index("reproduced?") :].splitlines()
    assert len(lines) == 1 + 6 + 2  # heading, findings, count, status
    order, speedup, growth, faster, cover, cover99 = lines[1:7]
    assert order.startswith("  \u2714") and "5.61 M > 4.76 M > 1.91 M > 1.08 M" in order
    assert speedup.startswith("  \u2718") and "2.94x (5.61 M / 1.91 M moves" in speedup
    assert growth.startswith("  \u2714")
    assert faster.startswith("  \u2714") and "at 10 of 10 sizes" in faster
    assert cover.startswith("  \u2714") and "at 10 of 10 sizes" in cover
    assert cover99.startswith("  \u2718") and "lowest 94.9 % (fixed start, size 55)" in cover99
    assert lines[7].startswith("  4 of 6 reproduced")


def test_a_greedy_run_of_no_moves_keeps_the_block_valid_json(maze7):
    work = {
        "default": [100, 5_000_000],
        "greedy": [10, 0],
        "deadend": [90, 4_000_000],
        "greedy-deadend": [5, 0],
    }
    block = findings.paper_findings(_heuristics(maze7, work))
    speedup = next(f for f in block["findings"] if f["id"] == "fig3-greedy-speedup")
    assert speedup["reproduced"] and speedup["ratio"] is None
    assert "reproduced" in rec.dumps(block)  # strict JSON: no Infinity
