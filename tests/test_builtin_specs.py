"""Built-in specs: a spec naming an experiment (`experiment = "heuristics"`) expands into the jobs
`tmaze bench` runs, `tmaze bench --print-spec` writes that spec, and `tmaze batch` of it writes the
records `tmaze bench --json` writes, field by field, timings and the host aside."""

import json
import shutil

import pytest
from helpers import MAZE7, read_jsonl, run

from tmaze import batch
from tmaze.batch import builtin
from tmaze.experiments import paper
from tmaze.experiments.maze_prep import made

APART = ("learning_time_s", "compile_time_s", "moves_per_s", "time", "machine")


def by_job(records) -> dict:
    out = {}
    for r in records:
        assert r["status"] == "ok", r.get("error")
        out[r["job_id"]] = {k: v for k, v in r.items() if k not in APART}
    return out


def bench_jobs(**plan_args) -> list:
    """The jobs `tmaze bench` plans for these arguments (as tmaze.batch.experiment_runs)."""
    specs = paper.plan(**plan_args)
    firsts = list({s.maze_key(): s for s in specs}.values())
    mazes = {s.maze_key(): m for s, m in zip(firsts, made(firsts), strict=True)}
    return builtin.make_jobs(specs, mazes)


@pytest.mark.parametrize(
    "bench_args",
    [
        ["--experiment", "heuristics", "--sizes", "7,9", "--repeats", "1"],
        ["--experiment", "init", "--sizes", "10", "--repeats", "2", "--same-maze", "--agents", "2"],
    ],
)
def test_batch_of_the_printed_spec_writes_the_records_bench_writes(tmp_path, capsys, bench_args):
    code, text, err = run(["bench", *bench_args, "--print-spec"], capsys)
    assert code == 0, err
    spec = tmp_path / "bench.toml"
    spec.write_text(text)
    code, _, err = run(["batch", spec, "-o", tmp_path / "batch.jsonl"], capsys)
    assert code == 0, err
    code, _, err = run(["bench", *bench_args, "-q", "--json", tmp_path / "bench.json"], capsys)
    assert code == 0, err
    from_batch = by_job(read_jsonl(tmp_path / "batch.jsonl"))
    from_bench = by_job(json.loads((tmp_path / "bench.json").read_text()))
    assert from_batch == from_bench
    assert {r["experiment"] for r in from_batch.values()} == {bench_args[1]}
    # a second run resumes: every job is recorded, nothing runs again
    before = (tmp_path / "batch.jsonl").read_text()
    code, _, err = run(["batch", spec, "-o", tmp_path / "batch.jsonl"], capsys)
    assert code == 0 and "0 to run" in err
    assert (tmp_path / "batch.jsonl").read_text() == before
    # and the report draws bench's tables from either file
    _, batch_report, _ = run(["report", tmp_path / "batch.jsonl"], capsys)
    _, bench_report, _ = run(["report", tmp_path / "bench.json"], capsys)
    assert batch_report.splitlines()[:3] == bench_report.splitlines()[:3]


def test_an_experiment_spec_expands_into_the_jobs_bench_plans(tmp_path):
    spec = tmp_path / "all.toml"
    spec.write_text(
        'experiment = "all"\nsizes = [7, 10]\nrepeats = 2\nseed = 3\n'
        "[config]\ngamma = 0.95\nagents = 0\n"
    )
    jobs = batch.load_spec(spec).jobs
    expected = bench_jobs(
        experiments=paper.PAPER_EXPERIMENTS,
        sizes=[7, 10],
        repeats=2,
        seed=3,
        overrides=dict(gamma=0.95, agents=0),
    )
    assert [j.job_id for j in jobs] == [j.job_id for j in expected]
    assert len(jobs) == 2 * 2 * (4 + 2)
    assert {j.config.gamma for j in jobs} == {0.95}
    assert {j.config.agents for j in jobs} == {8}  # agents 0 is AUTO_AGENTS in every job's id
    assert {j.record_labels()["experiment"] for j in jobs} == {"heuristics", "init"}


def test_print_spec_keeps_the_folder_of_maze_files_wherever_the_spec_goes(tmp_path, capsys):
    folder = tmp_path / "mine"
    folder.mkdir()
    shutil.copy(MAZE7, folder / "a.txt")
    shutil.copy(MAZE7, folder / "b.txt")
    code, text, err = run(
        ["bench", "--experiment", "init", "--mazes", folder, "--repeats", "1", "--print-spec"],
        capsys,
    )
    assert code == 0, err
    elsewhere = tmp_path / "specs"
    elsewhere.mkdir()
    (elsewhere / "s.toml").write_text(text)
    jobs = batch.load_spec(elsewhere / "s.toml").jobs
    assert sorted({j.record_labels()["row"] for j in jobs}) == ["a.txt", "b.txt"]
    assert len(jobs) == 2 * 2


@pytest.mark.parametrize(
    "body, named",
    [
        ('experiment = "figure3"', "experiment: must be one of heuristics, init, scale, all"),
        ('experiment = "init"\nrepeats = 0', "repeats: must be an integer >= 1"),
        ('experiment = "init"\nseed = -1', "seed: must be an integer >= 0"),
        ('experiment = "init"\nsizes = "3:4"', "mazes are at least 5x5"),
        ('experiment = "init"\nkind = "braid"', "kind: must be one of perfect, paper"),
        ('experiment = "init"\nsame_maze = 1', "same_maze: must be true or false"),
        ('experiment = "init"\nseeds = [1]', "seeds: unknown key"),
        ('experiment = "init"\n[mazes]\nfiles = ["x"]', "mazes: unknown key"),
        ('experiment = "init"\n[config]\ngamma = [0.9, 0.8]', "config.gamma: an experiment takes"),
        ('experiment = "init"\n[config]\ngama = 0.9', "config.gama: unknown key"),
        ('experiment = "init"\nmaze_folder = "nowhere"', "nowhere: not a folder of maze files"),
        ('experiment = "init"\nsizes = [7]\nmaze_folder = "m"', "give sizes or maze_folder"),
        ('experiment = "init"\nrepeats = 100000000', "more than"),
        (  # one preset for both figures: Figure 3's default run is Figure 4's fixed start
            'experiment = "all"\nsizes = [7]\n[config]\npreset = "table2"',
            "config: heuristics/default at 7 repeat 0 and init/fixed at 7 repeat 0 are one job",
        ),
    ],
)
def test_a_bad_experiment_spec_is_one_line_naming_the_key(tmp_path, capsys, body, named):
    spec = tmp_path / "bad.toml"
    spec.write_text(body + "\n")
    code, out, err = run(["batch", spec, "--dry-run"], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and named in err and "Traceback" not in err
    assert err.startswith(f"tmaze: error: {spec}: ")
