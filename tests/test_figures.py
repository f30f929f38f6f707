"""Figure files: Figures 3 and 4 and the scale experiment as PNG and SVG, in the paper's layout with
the paper's numbers beside tmaze's; `--figures` on bench and report; the one-line error without
matplotlib."""

import sys

import pytest

from tmaze.cli import main
from tmaze.experiments import figures
from tmaze.experiments.paper_curves import FIGURE3_SIZES, PAPER, PAPER_SECONDS_PER_MOVE
from tmaze.learning.learner import RunStats, make_config
from tmaze.records import record as rec
from tmaze.records import report

matplotlib = pytest.importorskip("matplotlib", reason='the "plot" extra (matplotlib) is absent')


def _records(maze, experiment, preset, variants, sizes=(7, 9), repeats=2):
    """Hand-built records: time grows with size and variant index, coverage below 100."""
    records = []
    for size in sizes:
        for k, variant in enumerate(variants):
            for repeat in range(repeats):
                override = dict(heuristic=variant) if experiment == "heuristics" else {}
                if experiment == "init":
                    override = dict(start=variant)
                config = make_config(preset, **override)
                result = RunStats(
                    episodes=100,
                    moves=1000 * size,
                    learning_time_s=0.01 * size * (k + 1 + repeat),
                    compile_time_s=0.1,
                    moves_per_s=1e6,
                    solved=True,
                    path_length=12,
                    shortest_path_length=12,
                    optimal=True,
                    coverage_pct=90.0 + k + repeat,
                    pruned_actions=0,
                    stop_reason="budget",
                    config=config,
                    threads=1,
                )
                records.append(
                    rec.make_record(
                        maze,
                        result,
                        experiment=experiment,
                        variant=variant,
                        size=size,
                        row=str(size),
                        repeat=repeat,
                        impl="tmaze",
                    )
                )
    return records


HEURISTICS = ("default", "greedy", "deadend", "greedy-deadend")


def _group(records, exp):
    return report.group_records(records)[exp]


def test_figure3_draws_each_heuristic_and_the_papers_curve_in_moves(maze7):
    records = _records(maze7, "heuristics", "table1", HEURISTICS)
    fig = figures._figure3(_group(records, "heuristics"), log=False)
    (ax,) = fig.axes
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels == [x for v in HEURISTICS for x in (v, f"{v} (paper)")]
    ours = ax.get_lines()[0]
    assert list(ours.get_xdata()) == [7, 9]
    assert list(ours.get_ydata()) == pytest.approx([7000e-6, 9000e-6])  # millions of moves
    paper = ax.get_lines()[1]
    assert tuple(paper.get_xdata()) == FIGURE3_SIZES
    seconds = PAPER["heuristics"]["learning_time_s"]["default"]
    assert list(paper.get_ydata()) == pytest.approx(
        [t / PAPER_SECONDS_PER_MOVE * 1e-6 for t in seconds]
    )
    assert paper.get_ydata()[-1] == pytest.approx(5.8)  # 77 x 77 default: 5.8 M moves
    assert paper.get_linestyle() == "--" and paper.get_color() == ours.get_color()
    assert ax.get_yscale() == "linear" and ax.get_ylabel() == "learning work [million moves]"
    log = figures._figure3(_group(records, "heuristics"), log=True)
    assert log.axes[0].get_yscale() == "log"


def test_figure3_in_seconds_draws_the_papers_times(maze7):
    records = _records(maze7, "heuristics", "table1", HEURISTICS)
    fig = figures._figure3(_group(records, "heuristics"), log=False, measure="time")
    (ax,) = fig.axes
    assert ax.get_ylabel() == "learning time [s]"
    assert list(ax.get_lines()[0].get_ydata()) == pytest.approx([0.07 * 1.5, 0.09 * 1.5])
    paper = ax.get_lines()[1].get_ydata()
    assert tuple(paper) == PAPER["heuristics"]["learning_time_s"]["default"]


def test_figure4_has_work_and_mean_coverage_side_by_side(maze7):
    records = _records(maze7, "init", "table2", ("fixed", "varied"))
    fig = figures._figure4(_group(records, "init"), log=True)
    work_ax, cov_ax = fig.axes
    assert work_ax.get_yscale() == "log" and cov_ax.get_yscale() == "linear"
    assert "moves" in work_ax.get_ylabel()
    assert [line.get_label() for line in cov_ax.get_lines()] == [
        "fixed",
        "fixed (paper)",
        "varied",
        "varied (paper)",
    ]
    assert max(cov_ax.get_lines()[1].get_ydata()) <= 100.0  # the paper's reach, as a percentage
    assert list(cov_ax.get_lines()[0].get_ydata()) == [90.5, 90.5]


def test_scale_figure_plots_seconds_and_moves_per_cell(maze7):
    records = _records(maze7, "scale", "table1", ("plain", "replay"))
    fig = figures._scale(_group(records, "scale"), log=False)
    time_ax, moves_ax = fig.axes
    assert "seconds" in time_ax.get_ylabel() and "per free cell" in moves_ax.get_ylabel()
    per_cell = moves_ax.get_lines()[0].get_ydata()
    assert list(per_cell) == pytest.approx([7000 / maze7.free_cells, 9000 / maze7.free_cells])


@pytest.mark.slow
def test_write_figures_writes_png_and_svg(tmp_path, maze7):
    records = (
        _records(maze7, "heuristics", "table1", HEURISTICS)
        + _records(maze7, "init", "table2", ("fixed", "varied"))
        + _records(maze7, "my sweep/1", "table1", ("default",))
    )
    paths = figures.write_figures(records, tmp_path / "figs")
    names = sorted(p.rsplit("/", 1)[1] for p in paths)
    assert names == [
        "figure3-heuristics.png",
        "figure3-heuristics.svg",
        "figure4-init.png",
        "figure4-init.svg",
        "my_sweep_1.png",
        "my_sweep_1.svg",
    ]
    for path in paths:
        data = open(path, "rb").read()
        if path.endswith(".png"):
            assert data.startswith(b"\x89PNG")
        else:
            assert b"<svg" in data and b"maze size" in data  # text kept as text
    assert b"greedy-deadend (paper)" in (tmp_path / "figs" / "figure3-heuristics.svg").read_bytes()
    assert not list((tmp_path / "figs").glob(".*"))  # no temporary file left


@pytest.mark.slow
def test_report_and_bench_write_figures(tmp_path, maze7, capsys):
    path = tmp_path / "runs.json"
    rec.write_records(path, _records(maze7, "init", "table2", ("fixed", "varied")))
    assert main(["report", str(path), "--figures", str(tmp_path / "a"), "--log-scale"]) == 0
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == [
        "figure4-init.png",
        "figure4-init.svg",
    ]
    assert "figures in" in capsys.readouterr().err
    code = main(
        [
            "bench",
            "--experiment",
            "heuristics",
            "--sizes",
            "7",
            "--repeats",
            "1",
            "--episodes",
            "10",
            "--max-moves",
            "500",
            "--agents",
            "1",
            "-q",
            "--no-plot",
            "--figures",
            str(tmp_path / "b"),
        ]
    )
    assert code == 0
    assert (tmp_path / "b" / "figure3-heuristics.svg").stat().st_size > 1000


def test_missing_matplotlib_is_one_line_exit_2(tmp_path, maze7, monkeypatch, capsys):
    path = tmp_path / "runs.json"
    rec.write_records(path, _records(maze7, "init", "table2", ("fixed",)))
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now raises
    assert main(["report", str(path), "--figures", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        'tmaze: error: figures need matplotlib, which is not installed: pip install "tmaze[plot]"'
    ]
    # bench refuses before it learns anything
    assert main(["bench", "--sizes", "7", "-q", "--figures", str(tmp_path / "g")]) == 2
    assert "tmaze[plot]" in capsys.readouterr().err and not (tmp_path / "g").exists()
