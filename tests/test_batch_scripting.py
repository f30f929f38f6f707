"""tmaze batch as users script it: job ids free of the host, refusals before anything runs,
nohup's ignored hang-up, a heartbeat during long jobs, --status, --shard, --retries, timeout_s,
--detach, report --where. The SSH end-to-end test is in test_batch_over_ssh.py; a closed stderr
and signals in test_batch_cli.py."""

import io
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from helpers import (
    JOBS,
    SLOW_JOBS,
    SPEC,
    TINY,
    fake_ok,
    headless,
    kill_group,
    make_spec,
    quiet,
    recorded,
    write_spec,
)

from tmaze import batch
from tmaze.cli import main
from tmaze.core.config import AUTO_AGENTS
from tmaze.core.errors import TmazeError
from tmaze.core.progress import ProgressLine

WALLED = "#####\n#S#.#\n###.#\n#..G#\n#####\n"
"""A maze whose start cannot reach its goal."""


# --------------------------------------------------------------------------------------------------
# F: a job means the same on every host


def test_job_ids_and_agents_do_not_depend_on_the_host(tmp_path, monkeypatch):
    spec = batch.load_spec(write_spec(tmp_path, SPEC.replace("agents = 2\n", "")))
    assert {j.config.agents for j in spec.jobs} == {AUTO_AGENTS}
    monkeypatch.setattr(os, "cpu_count", lambda: 64)
    again = batch.load_spec(write_spec(tmp_path, SPEC.replace("agents = 2\n", "")))
    assert [j.job_id for j in again.jobs] == [j.job_id for j in spec.jobs]
    assert {j.config.agents for j in again.jobs} == {AUTO_AGENTS}


def test_threads_are_not_part_of_a_jobs_identity(tmp_path):
    one = batch.load_spec(write_spec(tmp_path, SPEC + "threads = 1\n"))
    two = batch.load_spec(write_spec(tmp_path, SPEC + "threads = 2\n"))
    assert [j.job_id for j in one.jobs] == [j.job_id for j in two.jobs]
    # ... and the executor's choice of threads leaves the job's payload identity alone
    job = one.jobs[0]
    assert job.payload(threads=4)["job_id"] == job.job_id


# --------------------------------------------------------------------------------------------------
# G, H, J: refused before anything is written


def test_an_unreachable_goal_is_refused_at_spec_time_like_train(tmp_path, capsys):
    (tmp_path / "mazes").mkdir()
    (tmp_path / "mazes" / "walled.txt").write_text(WALLED)
    spec = tmp_path / "s.toml"
    spec.write_text(f'[mazes]\nfiles = ["mazes/walled.txt"]\n[config]\n{TINY}')
    assert main(["batch", str(spec)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tmaze: error: ") and "cannot reach the goal" in err
    assert "mazes/walled.txt" in err and err.count("\n") == 1
    assert not (tmp_path / "s.jsonl").exists()
    assert main(["train", str(tmp_path / "mazes" / "walled.txt")]) == 2  # train agrees
    assert "cannot reach the goal" in capsys.readouterr().err
    # A varied start learns from the cells that can reach the goal: allowed.
    spec.write_text(spec.read_text() + 'start = "varied"\n')
    assert len(batch.load_spec(spec).jobs) == 1


def test_an_output_folder_that_does_not_exist_is_refused(tmp_path, capsys):
    path = write_spec(tmp_path, SPEC.replace('"out/results.jsonl"', '"nonexistent/dir/r.jsonl"'))
    assert main(["batch", str(path)]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and "nonexistent" in err
    assert not (tmp_path / "nonexistent").exists()
    assert main(["batch", str(path), "-o", str(tmp_path / "nope" / "r.jsonl")]) == 2
    assert not (tmp_path / "nope").exists()


def test_scheduler_without_dask_is_refused_before_anything_is_written(tmp_path, capsys):
    path = write_spec(tmp_path, SPEC)
    code = (
        "import sys; sys.modules['distributed'] = None\n"
        "from tmaze.cli import main\n"
        f"sys.exit(main(['batch', {str(path)!r}, '--scheduler', 'tcp://127.0.0.1:1']))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip().startswith("tmaze: error: --scheduler needs Dask")
    assert out.stderr.count("\n") == 1
    assert list((tmp_path / "out").iterdir()) == []  # no results file, no lock


@pytest.mark.parametrize("address", ["foo", "tcp://", "tcp://[::1", "", "tcp://127.0.0.1:99999"])
def test_a_malformed_scheduler_address_is_refused_before_anything_is_written(
    tmp_path, capsys, address
):
    """Not checked at once, Dask's Client raises ValueError once the sweep runs (a traceback,
    exit 1), and its half-made client hangs the exit for 20 s."""
    pytest.importorskip("distributed", reason="the cluster extra is not installed")
    path = write_spec(tmp_path, SPEC)
    assert main(["batch", str(path), "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"tmaze: error: --scheduler {address!r}: not a Dask scheduler address")
    assert err.count("\n") == 1
    assert list((tmp_path / "out").iterdir()) == []  # no results file, no lock


def test_threads_past_the_cap_are_refused_before_any_job_runs(tmp_path, capsys):
    """Not refused at once, every job fails on them and is recorded as failed."""
    path = write_spec(tmp_path, SPEC)
    assert main(["batch", str(path), "--threads", "99999"]) == 2
    assert capsys.readouterr().err == "tmaze: error: --threads must be in 1..1024, not 99999\n"
    assert list((tmp_path / "out").iterdir()) == []  # no results file, no lock
    spec = batch.load_spec(path)  # the Python API alike: a ValueError, nothing written
    with pytest.raises(ValueError, match="threads must be in 1..1024, not 99999"):
        batch.run_sweep(spec, threads=99999, progress=quiet())
    assert list((tmp_path / "out").iterdir()) == []


def test_a_spec_crossing_too_many_jobs_is_refused_before_expanding(tmp_path):
    with pytest.raises(TmazeError, match="repeats: 1000000000 repeats is more than 100000 jobs"):
        batch.load_spec(write_spec(tmp_path, SPEC.replace("repeats = 2", "repeats = 1000000000")))


# --------------------------------------------------------------------------------------------------
# B: nohup's ignored SIGHUP stays ignored


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_an_ignored_sighup_stays_ignored_as_under_nohup(tmp_path):
    spec = make_spec(tmp_path)
    results = tmp_path / "results.jsonl"

    def as_nohup():
        signal.signal(signal.SIGHUP, signal.SIG_IGN)

    proc = headless(["batch", spec, "-q"], preexec_fn=as_nohup)
    try:
        deadline = time.monotonic() + 60
        while not recorded(results):
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGHUP)  # the terminal or SSH session hung up
        proc.wait(timeout=90)
    finally:
        kill_group(proc)
    assert proc.returncode == 0
    assert len(recorded(results)) == JOBS


# --------------------------------------------------------------------------------------------------
# K: a heartbeat while a job runs


def test_a_long_job_keeps_the_log_talking_and_the_bar_moving(tmp_path):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    spec = batch.shard(spec, 1, len(spec.jobs))  # fewer jobs
    job = spec.jobs[0]

    def slow(payload, should_stop, on_progress):
        for i in range(1, 5):
            on_progress(i / 4)
        return fake_ok(payload)

    log = io.StringIO()
    line = ProgressLine("tmaze batch", stream=log, tty=False, log_every_s=0)
    batch.run_sweep(spec, run_job=slow, progress=batch.SweepProgress(line))
    beats = [x for x in log.getvalue().splitlines() if "running" in x]
    assert len(beats) >= 4 and f"running {job.job_id}" in beats[0]
    assert " 25%" in beats[0] and " 100%" in beats[-1]
    term = io.StringIO()
    line = ProgressLine("tmaze batch", stream=term, tty=True, tty_every_s=0)
    batch.run_sweep(spec, run_job=slow, progress=batch.SweepProgress(line), retry_failed=True)
    assert "\r" in term.getvalue()


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_a_log_hears_from_a_running_job_at_least_every_5_s(tmp_path):
    """A real job of about 12 s in a subprocess whose stderr is a log file: lines at most 5 s
    apart while it runs (K), from the learner's own progress (serial and in a pool worker)."""
    text = SLOW_JOBS.replace(f"repeats = {JOBS}", "repeats = 1").replace(
        "time_limit_s = 0.3", "time_limit_s = 12.0"
    )
    spec = make_spec(tmp_path, text)
    for workers in ("1", "2"):
        log = tmp_path / f"log{workers}"
        with open(log, "wb") as f:
            proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "tmaze.cli",
                    "batch",
                    str(spec),
                    "--workers",
                    workers,
                    "-o",
                    str(tmp_path / f"r{workers}.jsonl"),
                ],
                stdin=subprocess.DEVNULL,
                stdout=f,
                stderr=subprocess.STDOUT,
            )
            stamps = []
            seen = 0
            while proc.poll() is None:
                n = log.read_text().count("running ")
                if n > seen:
                    stamps.append(time.monotonic())
                    seen = n
                time.sleep(0.1)
        assert proc.returncode == 0, log.read_text()
        assert len(stamps) >= 2, log.read_text()
        gaps = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
        assert max(gaps) < 5.0 + 1.0, gaps  # 5 s, and some slack for a loaded machine
        assert "%" in log.read_text().split("running ")[-1]  # the job's own fraction


# --------------------------------------------------------------------------------------------------
# --retries, timeout_s


def test_retries_run_a_failed_job_again_and_record_only_its_last_attempt(tmp_path, monkeypatch):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    calls = {}

    def flaky_once(payload, should_stop=None):
        n = calls[payload["job_id"]] = calls.get(payload["job_id"], 0) + 1
        if payload["config"]["seed"] == 1 and n == 1:
            raise RuntimeError("first try fails")
        return fake_ok(payload)

    summary = batch.run_sweep(spec, run_job=flaky_once, retries=2, progress=quiet())
    assert summary.failed == 0 and summary.retried == len(spec.jobs) // 2
    records = [json.loads(x) for x in open(spec.output)]
    assert sorted(r["job_id"] for r in records) == sorted(j.job_id for j in spec.jobs)
    assert {r["attempts"] for r in records if r["seed"] == 1} == {2}
    (tmp_path / "out" / "results.jsonl").unlink()

    def always_fails(payload, should_stop=None):
        raise RuntimeError("never works")

    summary = batch.run_sweep(spec, run_job=always_fails, retries=1, progress=quiet())
    records = [json.loads(x) for x in open(spec.output)]
    assert summary.failed == len(spec.jobs) == len(records)
    assert {r["attempts"] for r in records} == {2} and summary.exit_status == 1


@pytest.mark.parametrize("value", ["-1", '"ten"', "nan", "true"])
def test_timeout_s_must_be_a_number_of_seconds(tmp_path, value):
    with pytest.raises(TmazeError, match="timeout_s: must be a number of seconds"):
        batch.load_spec(write_spec(tmp_path, f"timeout_s = {value}\n" + SPEC))


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_a_job_past_its_timeout_is_recorded_as_failed_and_the_sweep_goes_on(tmp_path):
    text = SLOW_JOBS.replace(f"repeats = {JOBS}", "repeats = 2").replace(
        "time_limit_s = 0.3", "time_limit_s = 60.0"
    )
    spec = batch.load_spec(make_spec(tmp_path, "timeout_s = 1.5\n" + text))
    t0 = time.monotonic()
    summary = batch.run_sweep(spec, progress=quiet())
    assert time.monotonic() - t0 < 40  # not 2 x 60 s
    records = [json.loads(x) for x in open(spec.output)]
    assert summary.failed == 2 and len(records) == 2
    assert all("timed out" in r["error"] and "timeout_s" in r["error"] for r in records)


# --------------------------------------------------------------------------------------------------
# --shard, --status, report --where


def test_shards_are_disjoint_cover_the_spec_and_merge_in_report(tmp_path, capsys):
    path = write_spec(tmp_path, SPEC)
    spec = batch.load_spec(path)
    parts = [batch.shard(spec, k, 3) for k in (1, 2, 3)]
    ids = [j.job_id for p in parts for j in p.jobs]
    assert sorted(ids) == sorted(j.job_id for j in spec.jobs) and len(set(ids)) == len(ids)
    for k in (1, 2, 3):
        assert main(["batch", str(path), "--shard", f"{k}/3", "-q"]) == 0
    files = [str(tmp_path / "out" / f"results.{k}-of-3.jsonl") for k in (1, 2, 3)]
    assert sorted(sum((recorded(f) for f in files), [])) == sorted(ids)
    capsys.readouterr()
    assert main(["report", *files, "--no-plot"]) == 0
    merged = capsys.readouterr()
    assert "duplicate" not in merged.err and "learning time" in merged.out
    assert main(["report", *files, files[0], "--no-plot"]) == 0
    assert "duplicate" in capsys.readouterr().err
    for bad in ("0/3", "4/3", "x", "1/0"):
        assert main(["batch", str(path), "--shard", bad]) == 2


def test_status_counts_jobs_and_says_whether_a_sweep_runs(tmp_path, capsys):
    path = write_spec(tmp_path, SPEC)
    assert main(["batch", str(path), "--status", "--json"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["jobs"] == 12 and status["todo"] == 12 and status["state"] == "not started"
    spec = batch.load_spec(path)

    def half_fail(payload, should_stop=None):
        if payload["config"]["seed"] == 1:
            raise RuntimeError("x")
        return fake_ok(payload)

    batch.run_sweep(batch.shard(spec, 1, 2), run_job=half_fail, progress=quiet())
    assert main(["batch", str(path), "--status", "--json"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["done"] + status["failed"] == len(batch.shard(spec, 1, 2).jobs)
    assert status["done"] + status["failed"] + status["todo"] == 12
    # the half that ran finished, the spec did not: jobs are left, so it is not "finished"
    assert status["state"] == "stopped" and status["pid"] == os.getpid()
    assert f"without {status['todo']} of these jobs" in status["reason"]
    assert main(["batch", str(path), "--status"]) == 0
    text = capsys.readouterr().out
    assert f"12 jobs, {status['done']} done, {status['failed']} failed" in text


@pytest.mark.slow
def test_status_while_running_names_the_job_pid_and_host(tmp_path):
    import socket

    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    seen = []

    def watch(payload, should_stop, on_progress):
        on_progress(0.5)
        time.sleep(2.1)  # let the status file be rewritten with this job running
        on_progress(0.6)
        seen.append(batch.sweep_status(spec))
        return fake_ok(payload)

    batch.run_sweep(batch.shard(spec, 1, len(spec.jobs)), run_job=watch, progress=quiet())
    status = seen[0]
    assert status["state"] == "running" and status["pid"] == os.getpid()
    assert status["host"] == socket.gethostname()
    assert [r["job_id"] for r in status["running"]] == [batch.shard(spec, 1, 12).jobs[0].job_id]
    assert status["running"][0]["fraction"] == pytest.approx(0.6)
    assert "running: pid" in batch.format_status(status)


def test_status_of_a_writer_that_died_says_so(tmp_path):
    from tmaze.batch.results import beside

    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    batch.run_sweep(batch.shard(spec, 1, 2), run_job=fake_ok, progress=quiet())  # jobs left
    status_path = beside(spec.output, ".status.json")
    data = json.loads(open(status_path).read())
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    ).stdout.strip()
    with open(status_path, "w") as f:
        json.dump(dict(data, state="running", pid=int(dead)), f)
    assert batch.sweep_status(spec)["state"] == "died"


def test_report_where_filters_records(tmp_path, capsys):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    batch.run_sweep(spec, progress=quiet())
    assert main(["report", spec.output, "--no-plot", "--where", "config.heuristic=deadend"]) == 0
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if line.strip().startswith("size"))
    assert "deadend" in header and "default" not in header
    assert main(["report", spec.output, "--where", "config.heuristic=nope"]) == 2
    assert "no finished runs matching config.heuristic=nope" in capsys.readouterr().err
    assert main(["report", spec.output, "--where", "oops"]) == 2
    assert "expected KEY=VALUE" in capsys.readouterr().err


@pytest.mark.parametrize(
    "sizes, problem",
    [
        ('"5:1000000000"', "names more than 100000 sizes"),
        ("[100000]", "100000x100000 is more than"),
    ],
)
def test_generated_sizes_are_bounded_before_anything_is_generated(tmp_path, sizes, problem):
    text = f"[mazes]\ngenerate = {{ sizes = {sizes} }}\n[config]\n{TINY}"
    with pytest.raises(TmazeError, match=problem):
        batch.load_spec(write_spec(tmp_path, text))


def test_report_json_and_csv_give_the_aggregated_table_data(tmp_path, capsys):
    import csv

    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    batch.run_sweep(spec, progress=quiet())
    assert main(["report", spec.output, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    rows = data["cells"]
    assert data["reproduced"]["findings"] == []  # not the paper's experiments
    assert {r["variant"] for r in rows} == {"default", "deadend"}
    assert sum(r["runs"] for r in rows) == len(spec.jobs)
    assert all(r["runs"] == 2 for r in rows)  # two repeats per cell
    assert main(["report", spec.output, "--csv", "--where", "config.heuristic=deadend"]) == 0
    table = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert {r["variant"] for r in table} == {"deadend"} and len(table) == len(rows) // 2
    assert main(["report", spec.output, spec.output, "--json"]) == 0
    again = capsys.readouterr()
    assert json.loads(again.out)["cells"] == rows and "duplicate" in again.err  # counted once


@pytest.mark.slow
def test_time_limit_s_ends_learning_at_the_limit_not_a_chunk_past_it(tmp_path):
    """time_limit_s = 1.5 ends learning at the limit: no chunk runs whole past it, and the stop
    rule sees the time of the chunk that crossed it, not one chunk late."""
    text = SLOW_JOBS.replace(f"repeats = {JOBS}", "repeats = 2").replace(
        "time_limit_s = 0.3", "time_limit_s = 1.5"
    )
    spec = batch.load_spec(make_spec(tmp_path, text))
    batch.run_sweep(spec, progress=quiet())
    records = [json.loads(x) for x in open(spec.output)]
    assert {r["stop_reason"] for r in records} == {"time_limit"}
    for r in records:  # at most a small part of one 0.25 s chunk past the limit
        assert 1.5 <= r["learning_time_s"] < 1.5 + 0.2, r["learning_time_s"]
