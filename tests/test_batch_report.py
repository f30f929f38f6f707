"""`tmaze report` says what its records hold: records of different configs where they would
share a column (a spec edited between runs into one results file) get a column each and one
warning line; headings and labels give only values the records have; files it cannot read are
refused in one line without a hint of options report does not have."""

import json
import re
import sys

import pytest
from helpers import MAZE7, quiet

from tmaze import batch
from tmaze.cli import main

SPEC = """
repeats = 2
output = "results.jsonl"
[mazes]
files = ["m7.txt"]
[config]
heuristic = ["default", "deadend"]
episodes = EPISODES
max_moves = 200
agents = 2
"""


@pytest.fixture
def edited_sweep(tmp_path):
    """One results file of a spec run with 30 episodes, edited to 40 and run again."""
    (tmp_path / "m7.txt").write_text(MAZE7.read_text())
    path = tmp_path / "sweep.toml"
    for episodes in (30, 40):
        path.write_text(SPEC.replace("EPISODES", str(episodes)))
        batch.run_sweep(batch.load_spec(path), progress=quiet())
    return tmp_path / "results.jsonl"


def test_records_of_different_configs_get_columns_of_their_own(edited_sweep, capsys):
    assert main(["report", str(edited_sweep), "--no-plot"]) == 0
    out, err = capsys.readouterr()
    assert err == (
        "tmaze: warning: sweep: records of different configs (episodes: 30, 40) are kept in "
        "separate columns\n"
    )
    heading = out.splitlines()[0]
    assert "30 or 40 episodes" in heading and "2 repeats per cell" in heading
    header = next(line for line in out.splitlines() if line.lstrip().startswith("size"))
    columns = [c.strip() for c in header.split("|")[1:]]
    assert columns == [  # the columns of one variant side by side
        "default episodes=30",
        "default episodes=40",
        "deadend episodes=30",
        "deadend episodes=40",
    ]
    assert main(["report", str(edited_sweep), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["cells"]
    assert len(rows) == 4 and all(r["runs"] == 2 for r in rows)
    for r in rows:  # each column's episodes are its label's, never a median of both
        assert r["episodes_median"] == int(r["variant"].split("episodes=")[1])


def test_one_config_keeps_plain_columns_and_no_warning(tmp_path, capsys):
    (tmp_path / "m7.txt").write_text(MAZE7.read_text())
    path = tmp_path / "sweep.toml"
    path.write_text(SPEC.replace("EPISODES", "30"))
    batch.run_sweep(batch.load_spec(path), progress=quiet())
    assert main(["report", str(tmp_path / "results.jsonl"), "--no-plot"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    assert "30 episodes" in out and "2 repeats per cell" in out and "episodes=" not in out


def test_the_heading_names_the_maze_files_learned(tmp_path, capsys):
    """A sweep of one maze file: the heading names the file, one repeat or two, never "a maze per
    size and repeat" (the records have no generator)."""
    (tmp_path / "m7.txt").write_text(MAZE7.read_text())
    path = tmp_path / "sweep.toml"
    for repeats in (1, 2):
        path.write_text(
            SPEC.replace("EPISODES", "30").replace("repeats = 2", f"repeats = {repeats}")
        )
        (tmp_path / "results.jsonl").unlink(missing_ok=True)
        batch.run_sweep(batch.load_spec(path), progress=quiet())
        assert main(["report", str(tmp_path / "results.jsonl"), "--no-plot"]) == 0
        heading = capsys.readouterr().out.splitlines()[0]
        plural = "s" * (repeats > 1)
        assert heading.endswith(f"; 2 agents, {repeats} repeat{plural} per cell, maze m7.txt")


@pytest.mark.parametrize(
    "pattern, new, problem",
    [
        (r'"moves": \d+', '"moves": ' + "9" * 400, "moves must fit in 64 bits"),
        (
            '"status": "ok"',
            '"status": "maybe"',
            "status must be ok or failed, not 'maybe'",  # the results file's own check
        ),
    ],
)
def test_a_record_report_cannot_take_is_one_line(tmp_path, capsys, pattern, new, problem):
    """A number too big for a float, or a status that is neither a run's nor a failure's: every
    output refuses the record in one line naming the file and line, exit 2."""
    (tmp_path / "m7.txt").write_text(MAZE7.read_text())
    path = tmp_path / "sweep.toml"
    path.write_text(SPEC.replace("EPISODES", "30"))
    batch.run_sweep(batch.load_spec(path), progress=quiet())
    results = tmp_path / "results.jsonl"
    lines = results.read_text().splitlines(keepends=True)
    lines[1], replaced = re.subn(pattern, new, lines[1])
    assert replaced == 1
    results.write_text("".join(lines))
    for output in (["--json"], ["--csv"], ["--no-plot"]):
        assert main(["report", str(results), *output]) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1
        assert err.startswith(f"tmaze: error: {results}:2: {problem}")


def test_plots_are_coloured_on_a_terminal_unless_no_color(tmp_path, capsys, monkeypatch):
    (tmp_path / "m7.txt").write_text(MAZE7.read_text())
    path = tmp_path / "sweep.toml"
    path.write_text(SPEC.replace("EPISODES", "30"))
    batch.run_sweep(batch.load_spec(path), progress=quiet())
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True, raising=False)  # capsys' stdout
    monkeypatch.delenv("NO_COLOR", raising=False)
    assert main(["report", str(tmp_path / "results.jsonl")]) == 0
    assert "\x1b[" in capsys.readouterr().out
    monkeypatch.setenv("NO_COLOR", "1")
    assert main(["report", str(tmp_path / "results.jsonl")]) == 0
    out = capsys.readouterr().out
    assert "learning time vs size" in out and "\x1b[" not in out


def test_a_label_frozen_in_a_record_that_its_config_denies_is_not_shown(edited_sweep, capsys):
    records = [json.loads(x) for x in edited_sweep.read_text().splitlines()]
    for r in records:  # as if the labels had been frozen by another spec
        r["variant"] = "greedy"
        r["varied"] = {"heuristic": "greedy"}
    edited_sweep.write_text("".join(json.dumps(r) + "\n" for r in records))
    assert main(["report", str(edited_sweep), "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "greedy" not in out and "default episodes=30" in out


def test_report_of_a_folder_is_one_line(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"tmaze: error: {tmp_path}: is a directory") and err.count("\n") == 1


def test_report_of_a_non_results_file_names_no_option_report_lacks(tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("hello\n")
    assert main(["report", str(notes)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"tmaze: error: {notes}: not a tmaze results file") and " -o " not in err
    assert err.count("\n") == 1
    # tmaze batch, which has -o, still says to give another
    spec = tmp_path / "s.toml"
    (tmp_path / "m7.txt").write_text(MAZE7.read_text())
    spec.write_text(SPEC.replace("EPISODES", "30"))
    for detach in ([], ["--detach"]):  # refused at once, by the starting command too
        assert main(["batch", str(spec), "-o", str(notes), *detach]) == 2
        err = capsys.readouterr().err
        assert "give another -o FILE" in err and err.count("\n") == 1
    assert notes.read_text() == "hello\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m7.txt", "notes.txt", "s.toml"]
