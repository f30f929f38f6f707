"""tmaze batch in-process: spec validation and job lists, the results file, executors, report.

Subprocess tests (signals, SIGKILL, no TTY, Dask) are in test_batch_cli.py."""

import io
import json
import os
import shutil
import time

import pytest
from helpers import (
    MAZE7,
    ROOT,
    SPEC,
    TINY,
    fake_ok,
    flaky_run_job,
    quiet,
    read_jsonl,
    recorded,
    write_spec,
)

from tmaze import batch
from tmaze.batch.results import read_contents
from tmaze.cli import main
from tmaze.core.errors import TmazeError
from tmaze.core.progress import ProgressLine
from tmaze.records.record import validate_record

# --------------------------------------------------------------------------------------------------
# Specs and jobs


def test_jobs_are_mazes_times_config_cross_times_seeds(tmp_path):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    assert len(spec.jobs) == 3 * 2 * 2
    assert spec.output == str(tmp_path / "out" / "results.jsonl")
    got = {(j.maze.height, j.config.heuristic, j.config.seed) for j in spec.jobs}
    assert got == {
        (h, heur, s) for h in (7, 9, 11) for heur in ("default", "deadend") for s in (0, 1)
    }
    assert all(j.config.episodes == 30 and j.config.agents == 2 for j in spec.jobs)
    assert len({j.job_id for j in spec.jobs}) == len(spec.jobs)
    # Same spec, same names; the file name of a maze is not part of its job's name.
    again = batch.load_spec(write_spec(tmp_path, SPEC))
    assert [j.job_id for j in again.jobs] == [j.job_id for j in spec.jobs]
    assert spec.jobs[0].varied == {"heuristic": "default"} and spec.jobs[0].repeat == 0


def test_job_id_follows_maze_content_and_config_not_file_name(tmp_path):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    shutil.copy(tmp_path / "mazes" / "m7.txt", tmp_path / "mazes" / "copy.txt")
    renamed = batch.load_spec(write_spec(tmp_path, SPEC.replace("m7.txt", "copy.txt")))
    assert [j.job_id for j in renamed.jobs] == [j.job_id for j in spec.jobs]
    # Both files (same maze) listed: one set of jobs, not two.
    both = batch.load_spec(write_spec(tmp_path, SPEC.replace('"mazes/m7.txt"', '"mazes/*.txt"')))
    assert len(both.jobs) == len(spec.jobs)
    # Another config value or seed is another job.
    other = batch.load_spec(write_spec(tmp_path, SPEC.replace("episodes = 30", "episodes = 31")))
    assert not {j.job_id for j in other.jobs} & {j.job_id for j in spec.jobs}


def test_seeds_preset_globs_and_generated_maze_seed(tmp_path):
    text = """
seeds = [5, 9]
[mazes]
files = "mazes/*.txt"
generate = { sizes = "9:13:2", kind = "perfect", seed = [0, 1] }
[config]
preset = ["table1", "table2"]
episodes = 20
"""
    spec = batch.load_spec(write_spec(tmp_path, text))
    assert spec.output == str(tmp_path / "sweep.jsonl")  # no output key: beside the spec
    assert len(spec.jobs) == (1 + 3 * 2) * 2 * 2
    assert {j.config.seed for j in spec.jobs} == {5, 9}
    assert {j.config.decay for j in spec.jobs} == {0.0005, 0.001}  # the presets, crossed
    assert {j.config.episodes for j in spec.jobs} == {20}  # an override beats the preset
    generated = [j.maze_meta for j in spec.jobs if "generator" in j.maze_meta]
    assert {(m["height"], m["seed"]) for m in generated} == {
        (s, k) for s in (9, 11, 13) for k in (0, 1)
    }
    # The maze does not depend on the learner seed or config: all configs see the same mazes.
    digests = {}
    for j in spec.jobs:
        key = (j.maze.height, j.maze_meta.get("seed"), j.maze_meta.get("path"))
        digests.setdefault(key, set()).add(j.maze_meta["digest"])
    assert all(len(d) == 1 for d in digests.values())


def test_json_spec_and_output_override(tmp_path):
    data = {
        "repeats": 1,
        "mazes": {"files": ["mazes/m7.txt"]},
        "config": {"episodes": 10, "heuristic": ["greedy", "deadend"]},
    }
    path = write_spec(tmp_path, json.dumps(data), name="s.json")
    spec = batch.load_spec(path, output=str(tmp_path / "elsewhere.jsonl"))
    assert spec.output == str(tmp_path / "elsewhere.jsonl")
    assert [j.config.heuristic for j in spec.jobs] == ["greedy", "deadend"]


BAD_SPECS = [
    # (spec text, what the message must name)
    ('colour = "red"\n[mazes]\nfiles = ["mazes/m7.txt"]', "colour"),
    ('[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\ngama = 0.5', "config.gama"),
    ('[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\ngamma = 1.5', "config.gamma"),
    ('[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\ngamma = [0.9, 2.0]', "config.gamma"),
    ('[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\nheuristic = "fast"', "config.heuristic"),
    ('[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\nepisodes = "many"', "config.episodes"),
    ('[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\nepisodes = 1.5', "config.episodes"),
    ('[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\nagents = []', "config.agents"),
    ('[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\nseed = 3', "config.seed"),
    ('[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\npreset = "table9"', "config.preset"),
    (
        '[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\nheuristic = "greedy"\nstart = "varied"',
        "config",
    ),
    ('repeats = 0\n[mazes]\nfiles = ["mazes/m7.txt"]', "repeats"),
    ('repeats = 2\nseeds = [1]\n[mazes]\nfiles = ["mazes/m7.txt"]', "seeds"),
    ('seeds = [1, -2]\n[mazes]\nfiles = ["mazes/m7.txt"]', "seeds"),
    ('seeds = [18446744073709551616]\n[mazes]\nfiles = ["mazes/m7.txt"]', "seeds"),  # 2**64
    ('output = 3\n[mazes]\nfiles = ["mazes/m7.txt"]', "output"),
    ("repeats = 1", "mazes"),
    ('[mazes]\nfile = ["mazes/m7.txt"]', "mazes.file"),
    ('[mazes]\nfiles = ["mazes/nothing*.txt"]', "mazes.files"),
    ('[mazes]\nfiles = ["mazes/absent.txt"]', "mazes.files"),
    ('[mazes]\ngenerate = { sizes = "9:5" }', "mazes.generate.sizes"),
    ("[mazes]\ngenerate = { sizes = [3] }", "mazes.generate.sizes"),
    ('[mazes]\ngenerate = { kind = "paper" }', "mazes.generate.sizes"),
    ('[mazes]\ngenerate = { sizes = [9], kind = "prim" }', "mazes.generate.kind"),
    ("[mazes]\ngenerate = { sizes = [9], seed = -1 }", "mazes.generate.seed"),
    ("[mazes]\ngenerate = { sizes = [9], seed = 18446744073709551616 }", "mazes.generate.seed"),
    ("[mazes]\ngenerate = { sizes = [9], braid = 2 }", "mazes.generate.braid"),
    ("[mazes]\ngenerate = { sizes = [9], size = 3 }", "mazes.generate.size"),
    ('[[mazes.generate]]\nsizes = [9]\n[[mazes.generate]]\nsizes = "x"', "mazes.generate[1].sizes"),
]


@pytest.mark.parametrize("text, key", BAD_SPECS)
def test_bad_spec_is_refused_naming_the_key(tmp_path, text, key):
    path = write_spec(tmp_path, text)
    with pytest.raises(TmazeError) as e:
        batch.load_spec(path)
    message = str(e.value)
    assert message.startswith(f"{path}: {key}:"), message
    assert "\n" not in message


def test_syntax_errors_name_file_and_line(tmp_path):
    path = write_spec(tmp_path, 'repeats = 1\n[mazes]\nfiles = ["a" "b"]\n')
    with pytest.raises(TmazeError, match=rf"^{path}:3: not valid TOML"):
        batch.load_spec(path)
    path = write_spec(tmp_path, '{"repeats": 1,\n "mazes": }', name="s.json")
    with pytest.raises(TmazeError, match=rf"^{path}:2: not valid JSON"):
        batch.load_spec(path)


@pytest.mark.parametrize(
    "name, text",
    [
        ("s.json", '{"a": ' * 100_000 + "1" + "}" * 100_000),  # past the parser's recursion
        ("s.json", '{"mazes": {"files": ["mazes/m7.txt"]}, "x": ' + "[" * 70 + "]" * 70 + "}"),
        ("s.toml", "x = " + "[" * 100_000 + "]" * 100_000),
        (
            "s.toml",
            '[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\nepisodes = ' + "[" * 70 + "]" * 70,
        ),
    ],
    ids=["json-past-recursion", "json-70", "toml-past-recursion", "toml-70"],
)
def test_deep_nesting_is_refused_naming_the_file(tmp_path, name, text):
    path = write_spec(tmp_path, text, name=name)
    with pytest.raises(TmazeError) as e:
        batch.load_spec(path)
    assert str(e.value) == f"{path}: nested deeper than 64 levels"


@pytest.mark.parametrize(
    "name, text",
    [
        ("s.toml", 'repeats = 2\n[mazes]\nfiles = ["mazes/m7.txt"]\n'),
        ("s.json", '{"repeats": 2, "mazes": {"files": ["mazes/m7.txt"]}}'),
    ],
    ids=["toml", "json"],
)
def test_a_utf8_byte_order_mark_is_skipped_as_in_maze_files(tmp_path, name, text):
    path = write_spec(tmp_path, "", name=name)
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert [job.config.seed for job in batch.load_spec(path).jobs] == [0, 1]


@pytest.mark.parametrize(
    "text, key",
    [
        ('{"repeats": 1, "mazes": {"files": ["mazes/m7.txt"]}, "repeats": 2}', "repeats"),
        ('{"mazes": {"files": ["mazes/m7.txt"]}, "config": {"gamma": 0.9, "gamma": 0.5}}', "gamma"),
    ],
    ids=["top", "nested"],
)
def test_a_key_given_twice_in_a_json_spec_is_refused_as_in_toml(tmp_path, text, key):
    path = write_spec(tmp_path, text, name="s.json")
    with pytest.raises(TmazeError) as e:
        batch.load_spec(path)
    assert str(e.value) == f"{path}: key {key!r} given twice in one object"


LONG = "9" * 5000  # more digits than int() reads (sys.get_int_max_str_digits, 4300 by default)


@pytest.mark.parametrize(
    "name, text, line",
    [
        ("s.toml", f'[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\nepisodes = {LONG}\n', 4),
        ("s.json", f'{{"mazes": {{"files": ["mazes/m7.txt"]}},\n"repeats": {LONG}}}', 2),
        ("s.toml", f'name = "x"\nseeds = [1,\n  -{LONG}]\n', 3),
    ],
    ids=["toml", "json", "toml-in-a-list"],
)
def test_an_integer_too_long_to_read_is_refused_naming_its_line(tmp_path, name, text, line):
    path = write_spec(tmp_path, text, name=name)
    with pytest.raises(TmazeError) as e:
        batch.load_spec(path)
    assert str(e.value) == f"{path}:{line}: a number of 5000 digits (integers have at most 4300)"


def test_bad_spec_through_the_cli_exits_2_and_runs_nothing(tmp_path, capsys):
    path = write_spec(tmp_path, SPEC.replace("episodes = 30", "episodes = -1"))
    assert main(["batch", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tmaze: error: ") and "config.episodes" in err
    assert list((tmp_path / "out").iterdir()) == []  # nothing written


def test_dry_run_lists_jobs_on_stdout(tmp_path, capsys):
    path = write_spec(tmp_path, SPEC)
    (tmp_path / "out").mkdir(exist_ok=True)
    assert main(["batch", str(path), "--dry-run"]) == 0
    out, err = capsys.readouterr()
    rows = [line.split("\t") for line in out.splitlines()]
    spec = batch.load_spec(path)
    assert [r[0] for r in rows] == [j.job_id for j in spec.jobs]
    assert {r[1] for r in rows} == {"todo"}
    assert rows[0][2:] == ["mazes/m7.txt", "heuristic=default", "seed=0"]
    assert "12 jobs, 0 already in" in err
    assert not (tmp_path / "out" / "results.jsonl").exists()  # a dry run writes nothing


# --------------------------------------------------------------------------------------------------
# The results file


def test_torn_last_line_is_dropped_and_the_file_repaired(tmp_path):
    path = tmp_path / "r.jsonl"
    good = [json.dumps({"job_id": f"j{i}", "status": "ok"}) for i in range(3)]
    path.write_text("\n".join(good) + '\n{"job_id": "j3", "sta')
    contents = read_contents(path)
    assert contents.torn == b'{"job_id": "j3", "sta'
    assert [r["job_id"] for r in contents.records] == ["j0", "j1", "j2"]
    assert path.read_text().endswith('"sta')  # reading alone changes nothing
    with batch.ResultsFile(path) as results:
        assert [r["job_id"] for r in results.open()] == ["j0", "j1", "j2"]
        results.append({"job_id": "j4", "status": "ok"})
    assert recorded(path) == ["j0", "j1", "j2", "j4"]
    assert path.read_text().endswith("\n")


def test_zero_filled_tail_is_a_torn_line(tmp_path):
    path = tmp_path / "r.jsonl"
    path.write_bytes(b'{"job_id": "a"}\n' + b"\0" * 40 + b"\n" + b"\0" * 10)
    with batch.ResultsFile(path) as results:
        assert [r["job_id"] for r in results.open()] == ["a"]
    assert path.read_bytes() == b'{"job_id": "a"}\n'


@pytest.mark.parametrize(
    "content, problem",
    [
        ('{"job_id": "a"}\nnot json\n{"job_id": "b"}\n', ":2: not valid JSON"),
        ('{"job_id": "a"}\n{"schema": 1}\n{"job_id": "b"}\n', ":2: not a batch record"),
    ],
)
def test_a_bad_line_before_the_end_is_an_error(tmp_path, content, problem):
    path = tmp_path / "r.jsonl"
    path.write_text(content)
    with pytest.raises(TmazeError, match=problem):
        batch.ResultsFile(path).open()
    assert path.read_text() == content


def test_one_writer_at_a_time(tmp_path):
    path = tmp_path / "r.jsonl"
    with batch.ResultsFile(path) as first:
        first.open()
        with pytest.raises(TmazeError, match="another tmaze batch is writing it"):
            batch.ResultsFile(path).open()
    with batch.ResultsFile(path) as again:  # released on close
        assert again.open() == []


# --------------------------------------------------------------------------------------------------
# Running sweeps


def test_real_sweep_in_process_writes_valid_records_once(tmp_path):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    (tmp_path / "out").mkdir(exist_ok=True)
    summary = batch.run_sweep(spec, progress=quiet())
    assert (summary.ran, summary.failed, summary.exit_status) == (12, 0, 0)
    records = {r["job_id"]: r for r in read_jsonl(spec.output)}  # written as runs end, in any order
    assert sorted(recorded(spec.output)) == sorted(j.job_id for j in spec.jobs)
    for job in spec.jobs:
        r = records[job.job_id]
        validate_record(r)
        assert r["status"] == "ok"
        assert r["maze"]["digest"] == job.maze.digest() and r["seed"] == job.config.seed
        assert r["config"]["heuristic"] == job.config.heuristic and r["episodes"] == 30
        assert r["experiment"] == "sweep" and r["variant"] == job.config.heuristic
    again = batch.run_sweep(spec, progress=quiet())
    assert (again.ran, again.skipped) == (0, 12)
    assert len(read_jsonl(spec.output)) == 12


def test_failed_job_is_recorded_and_the_sweep_goes_on(tmp_path):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    (tmp_path / "out").mkdir(exist_ok=True)
    summary = batch.run_sweep(spec, run_job=flaky_run_job, progress=quiet())
    assert (summary.ran, summary.failed, summary.exit_status) == (12, 6, 1)
    records = read_jsonl(spec.output)
    failed = [r for r in records if r["status"] == "failed"]
    assert {r["seed"] for r in failed} == {1} and len(failed) == 6
    assert all("RuntimeError: boom for seed 1" == r["error"] for r in failed)
    assert all(r["job_id"] in {j.job_id for j in spec.jobs} for r in failed)
    for r in records:
        if r["status"] == "ok":
            validate_record(r)
    # Re-running skips them (recorded), and still says some failed.
    again = batch.run_sweep(spec, run_job=flaky_run_job, progress=quiet())
    assert (again.ran, again.failed, again.exit_status) == (0, 6, 1)
    # --retry-failed runs exactly those again, replacing their failed lines.
    fixed = batch.run_sweep(spec, retry_failed=True, run_job=fake_ok, progress=quiet())
    assert (fixed.ran, fixed.failed, fixed.exit_status) == (6, 0, 0)
    assert sorted(recorded(spec.output)) == sorted(j.job_id for j in spec.jobs)
    assert not [r for r in read_jsonl(spec.output) if r["status"] == "failed"]


def test_cli_exit_status_1_when_a_job_failed(tmp_path, capsys, monkeypatch):
    path = write_spec(tmp_path, SPEC)
    (tmp_path / "out").mkdir(exist_ok=True)
    real = batch.run_payload
    monkeypatch.setattr(
        batch.executors,
        "run_payload",
        lambda p, s=None: flaky_run_job(p, s) if p["config"]["seed"] else real(p, s),
    )
    assert main(["batch", str(path), "-q"]) == 1
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("FAILED: RuntimeError: boom for seed 1") == 6  # failures show even with -q
    assert "job 1 of" not in err
    assert "12 jobs run, 0 already recorded, 6 failed, of 12" in err


def test_stop_keeps_finished_jobs_and_resume_runs_the_rest_once(tmp_path):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    (tmp_path / "out").mkdir(exist_ok=True)
    stop = batch.Stop()
    calls = []

    def stop_in_third(payload, should_stop):
        calls.append(payload["job_id"])
        if len(calls) == 3:
            stop.set(15)  # as SIGTERM would, in the middle of the job
            assert should_stop()
            raise batch.Abandoned(payload["job_id"])
        return fake_ok(payload)

    summary = batch.run_sweep(spec, run_job=stop_in_third, stop=stop, progress=quiet())
    assert (summary.ran, summary.exit_status) == (2, 143)
    assert recorded(spec.output) == calls[:2]  # the abandoned third left nothing
    rest = batch.run_sweep(spec, run_job=fake_ok, progress=quiet())
    assert (rest.ran, rest.skipped, rest.exit_status) == (10, 2, 0)
    assert sorted(recorded(spec.output)) == sorted(j.job_id for j in spec.jobs)


def test_serial_stop_abandons_a_real_running_job(tmp_path):
    """A real learner polled between chunks: the stop cancels it and nothing is written."""
    text = (
        '[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\nepisodes = 100000000\n'
        "max_moves = 50\nagents = 2\ntime_limit_s = 30.0\n"
    )
    spec = batch.load_spec(write_spec(tmp_path, text))
    stop = batch.Stop()
    polls = []

    def should_stop_after_a_few_chunks():
        polls.append(1)
        if len(polls) >= 3:
            stop.set(2)
        return stop.is_set()

    with pytest.raises(batch.Abandoned):
        batch.run_payload(spec.jobs[0].payload(), should_stop_after_a_few_chunks)
    assert len(polls) == 3


@pytest.mark.slow
def test_pool_runs_real_jobs_in_processes_with_split_threads(tmp_path):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    (tmp_path / "out").mkdir(exist_ok=True)
    summary = batch.run_sweep(spec, workers=2, run_job=flaky_run_job, progress=quiet())
    assert (summary.ran, summary.failed, summary.exit_status) == (12, 6, 1)
    records = read_jsonl(spec.output)
    assert sorted(recorded(spec.output)) == sorted(j.job_id for j in spec.jobs)
    ok = [r for r in records if r["status"] == "ok"]
    assert len(ok) == 6 and {r["seed"] for r in ok} == {0}
    threads = batch.threads_per_worker(2)
    assert {r["threads"] for r in ok} == {threads}
    assert len({r["machine"]["host"] for r in ok}) == 1


def crashing_run_job(payload, should_stop=None):
    """Seed 1 kills its worker process outright (as an OOM kill or a segfault would)."""
    if payload["config"]["seed"] == 1:
        os._exit(3)
    time.sleep(0.2)
    return fake_ok(payload)


@pytest.mark.slow
def test_a_dying_worker_fails_its_jobs_and_the_pool_starts_again(tmp_path):
    text = f'seeds = [1, 0, 2, 3, 4, 5]\n[mazes]\nfiles = ["mazes/m7.txt"]\n[config]\n{TINY}'
    spec = batch.load_spec(write_spec(tmp_path, text))
    summary = batch.run_sweep(spec, workers=2, run_job=crashing_run_job, progress=quiet())
    assert summary.ran == 6 and summary.exit_status == 1
    records = read_jsonl(spec.output)
    assert sorted(recorded(spec.output)) == sorted(j.job_id for j in spec.jobs)
    by_seed = {r["seed"]: r for r in records}
    assert by_seed[1]["status"] == "failed" and "a worker process died" in by_seed[1]["error"]
    # Jobs running beside it when it died may fail with it (which ones depends on timing); the
    # others ran, in a new pool.
    failed = [r for r in records if r["status"] == "failed"]
    assert all("a worker process died" in r["error"] for r in failed)
    assert len(failed) <= 3 and by_seed[5]["status"] == "ok"


def test_threads_split_among_workers():
    assert batch.threads_per_worker(1, cores=8) == 8
    assert batch.threads_per_worker(3, cores=8) == 2
    assert batch.threads_per_worker(16, cores=8) == 1
    job = batch.Job("x", object(), {}, batch_config(threads=3), repeat=0)
    assert batch_payload_threads(job, 4) == 3  # the spec's own threads win
    assert batch_payload_threads(batch.Job("x", object(), {}, batch_config(), repeat=0), 4) == 4


def batch_config(**kw):
    from tmaze.learning.learner import make_config

    return make_config(**kw)


def batch_payload_threads(job, threads):
    from tmaze.core.maze import load

    job = batch.Job(job.job_id, load(MAZE7), {"digest": "d"}, job.config, repeat=0)
    return job.payload(threads)["config"]["threads"]


# --------------------------------------------------------------------------------------------------
# Progress


def test_the_time_left_counts_the_running_jobs_progress(tmp_path, monkeypatch):
    """Jobs that run side by side end together: with both at 90 % after 90 s, the first one's
    end leaves seconds, not the 90 s that jobs done alone would say."""
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    first, second = spec.jobs[:2]
    now = [1000.0]
    monkeypatch.setattr("tmaze.batch.runner.time.monotonic", lambda: now[0])
    r = batch.SweepProgress(ProgressLine("tmaze batch", stream=io.StringIO(), tty=False))
    r.start(2)
    assert r.eta_s() is None  # no progress yet
    now[0] += 60
    r.job_progress(first, 0.5)
    r.job_progress(second, 0.5)
    assert r.eta_s() == pytest.approx(60.0)  # half-way after 60 s
    now[0] += 30
    r.job_progress(second, 0.9)
    r.job_done(first, {"status": "ok", "learning_time_s": 90.0, "solved": True})
    assert r.eta_s() == pytest.approx(90 * 0.05 / 0.95)
    r.job_done(second, {"status": "ok", "learning_time_s": 90.0, "solved": True})
    assert r.eta_s() is None  # done


def test_progress_plain_lines_in_a_log_and_a_bar_on_a_terminal(tmp_path):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    job = spec.jobs[0]
    log = io.StringIO()
    r = batch.SweepProgress(ProgressLine("tmaze batch", stream=log, tty=False))
    r.start(2)
    r.job_done(job, {"status": "ok", "learning_time_s": 0.5, "solved": True})
    r.job_done(job, {"status": "failed", "error": "RuntimeError: x"})
    text = log.getvalue()
    assert "\r" not in text and "\033" not in text
    first, second = text.splitlines()
    assert first.startswith(f"tmaze batch: job 1 of 2 {job.job_id} mazes/m7.txt")
    assert "ok 0.50 s, solved" in first and "elapsed 0:00:00" in first and "left" in first
    assert "job 2 of 2" in second and "FAILED: RuntimeError: x" in second
    term = io.StringIO()
    r = batch.SweepProgress(ProgressLine("tmaze batch", stream=term, tty=True))
    r.start(2)
    r.job_done(job, {"status": "ok", "learning_time_s": 0.5, "solved": True})
    shown = term.getvalue()
    assert "\r" in shown and "1/2" in shown and "job 1 of" not in shown


# --------------------------------------------------------------------------------------------------
# tmaze report


def test_report_prints_bench_tables_from_a_results_file(tmp_path, capsys):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    (tmp_path / "out").mkdir(exist_ok=True)
    batch.run_sweep(spec, run_job=flaky_run_job, progress=quiet())
    with open(spec.output, "a") as f:
        f.write('{"job_id": "torn", "epis')  # a crash mid-write
    assert main(["report", spec.output]) == 0
    out, err = capsys.readouterr()
    assert "experiment sweep" in out and "learning time" in out
    header = next(line for line in out.splitlines() if line.strip().startswith("size"))
    assert "default" in header and "deadend" in header
    assert "m7.txt" in out and "time vs size" in out  # the rows, and a plot
    assert "6 failed jobs not shown" in err and "boom for seed 1" in err
    assert "torn last line" in err
    assert main(["report", spec.output, "--no-plot"]) == 0
    assert "time vs size" not in capsys.readouterr().out


def test_report_reads_bench_json_and_refuses_nothing_to_report(tmp_path, capsys):
    from tmaze.records.record import write_records

    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    (tmp_path / "out").mkdir(exist_ok=True)
    batch.run_sweep(spec, progress=quiet())
    records = read_jsonl(spec.output)
    write_records(tmp_path / "bench.json", records[:4])
    assert main(["report", str(tmp_path / "bench.json")]) == 0
    assert "learning time" in capsys.readouterr().out
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    assert main(["report", str(empty)]) == 2
    assert "no finished runs" in capsys.readouterr().err
    bad = tmp_path / "bad.jsonl"
    bad.write_text(json.dumps({"job_id": "x", "status": "ok"}) + "\n")
    assert main(["report", str(bad)]) == 2
    assert f"{bad}:1: " in capsys.readouterr().err


def test_nothing_in_tmaze_batch_imports_dask_until_asked():
    import subprocess
    import sys

    code = (
        "import sys, tmaze.batch, tmaze.cli; tmaze.cli.build_parser(); "
        "print(sorted(m for m in ('dask', 'distributed', 'taichi') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert out.stdout.strip() == "[]"


def test_the_example_spec_is_valid():
    spec = batch.load_spec(ROOT / "bench" / "sweep-example.toml")
    assert len(spec.jobs) == 8 * 4 * 5  # sizes 7..77 step 10, four heuristics, five repeats
    assert spec.output == str(ROOT / "bench" / "sweep-example.jsonl")
    assert {j.experiment for j in spec.jobs} == {"heuristics"}
    assert {j.variant for j in spec.jobs} == {"default", "greedy", "deadend", "greedy-deadend"}
