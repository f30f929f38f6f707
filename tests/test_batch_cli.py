"""tmaze batch for real, in subprocesses: signals, SIGKILL and resume, no TTY, a Dask cluster.

Every run has stdin closed and no controlling terminal (a new session), as under nohup, cron or
`ssh host cmd`. The Dask tests start `dask scheduler` and `dask worker` bound to 127.0.0.1."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tmaze import batch
from tmaze.core.errors import TmazeError
from tmaze.core.progress import ProgressLine
from tmaze.records.record import validate_record

TESTS = Path(__file__).resolve().parent
MAZE7 = TESTS / "data" / "maze7x7.txt"
JOBS = 6

SLOW_JOBS = f"""
repeats = {JOBS}
output = "results.jsonl"
[mazes]
files = ["m7.txt"]
[config]
# Each job learns for about 0.3 s (a time limit; the budget is never reached) so that a signal
# lands in the middle of the sweep.
episodes = 100000000
max_moves = 50
agents = 2
time_limit_s = 0.3
"""


def tmaze_command() -> list[str]:
    script = Path(sys.executable).parent / "tmaze"
    return [str(script)] if script.exists() else [sys.executable, "-m", "tmaze.cli"]


def headless(args, **kw):
    """Popen of `tmaze ARGS` with stdin closed and no controlling terminal (a new session)."""
    return subprocess.Popen(
        tmaze_command() + [str(a) for a in args],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        **kw,
    )


def run_headless(args, timeout=90, **kw):
    proc = headless(args, **kw)
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        kill_group(proc)
    return proc.returncode, out.decode(), err.decode()


def kill_group(proc) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)


def make_spec(folder: Path, text=SLOW_JOBS) -> Path:
    shutil.copy(MAZE7, folder / "m7.txt")
    path = folder / "sweep.toml"
    path.write_text(text)
    return path


def recorded(path: Path) -> list[str]:
    if not path.exists():
        return []
    return [json.loads(x)["job_id"] for x in path.read_text().splitlines() if x.strip()]


def wait_for_lines(path: Path, n: int, proc, timeout=60) -> None:
    deadline = time.monotonic() + timeout
    while len(recorded(path) if path.exists() and path.read_text().endswith("\n") else []) < n:
        if proc.poll() is not None:
            raise AssertionError(f"tmaze batch ended early: {proc.communicate()}")
        if time.monotonic() > deadline:
            raise AssertionError(f"no {n} results after {timeout} s")
        time.sleep(0.05)


def assert_every_job_once(spec_path: Path, results: Path) -> None:
    expected = [j.job_id for j in batch.load_spec(spec_path).jobs]
    got = recorded(results)
    assert sorted(got) == sorted(expected)  # all there, none twice
    for line in results.read_text().splitlines():
        record = json.loads(line)
        assert record["status"] == "ok"
        validate_record(record)


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    "sig, group, workers, status",
    [
        (signal.SIGINT, True, 2, 130),  # Ctrl-C reaches the whole process group, pool workers too
        (signal.SIGTERM, False, 1, 143),  # kill PID
        (signal.SIGHUP, True, 1, 129),  # the SSH connection dropped
    ],
    ids=["SIGINT-workers", "SIGTERM", "SIGHUP"],
)
def test_signal_stops_after_what_finished_and_rerun_completes(
    tmp_path, sig, group, workers, status
):
    spec = make_spec(tmp_path)
    results = tmp_path / "results.jsonl"
    proc = headless(["batch", spec, "--workers", workers])
    try:
        wait_for_lines(results, 2, proc)
        (os.killpg if group else os.kill)(proc.pid, sig)
        out, err = proc.communicate(timeout=60)
    finally:
        kill_group(proc)
    err = err.decode()
    assert proc.returncode == status, err
    assert out == b""  # stdout stays clean
    assert f"stopped by {signal.Signals(sig).name}" in err
    first = recorded(results)
    assert 2 <= len(first) < JOBS and len(set(first)) == len(first)
    assert results.read_text().endswith("\n")  # nothing half-written
    # Simply running the same command again finishes the sweep.
    code, out, err = run_headless(["batch", spec])
    assert code == 0, err
    assert f"{len(first)} already in" in err
    assert recorded(results)[: len(first)] == first
    assert_every_job_once(spec, results)


@pytest.mark.timeout(120)
def test_sigkill_mid_write_then_resume_runs_each_job_exactly_once(tmp_path):
    spec = make_spec(tmp_path)
    results = tmp_path / "results.jsonl"
    proc = headless(["batch", spec, "-o", results])
    try:
        wait_for_lines(results, 2, proc)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        kill_group(proc)
    assert proc.returncode == -signal.SIGKILL
    before = recorded(results)
    assert 2 <= len(before) < JOBS
    # As if the kill had cut a line in half.
    with open(results, "a") as f:
        f.write('{"job_id": "' + before[0][:8])
    code, out, err = run_headless(["batch", spec, "-o", results, "--resume"])
    assert code == 0, err
    assert out == ""
    assert "removed a torn last line" in err  # and the lock of the killed run did not linger
    torn = tmp_path / ".results.jsonl.torn"
    assert torn.read_text() == '{"job_id": "' + before[0][:8] + "\n"  # its bytes are kept
    assert_every_job_once(spec, results)


@pytest.mark.timeout(90)
@pytest.mark.parametrize("quiet", [False, True], ids=["progress", "quiet"])
def test_a_closed_stderr_neither_stops_the_sweep_nor_fails_its_exit(tmp_path, quiet):
    """`ssh host tmaze batch ...` whose connection dropped under nohup: stderr's
    reader is gone (EPIPE). The sweep goes on to the end and exits 0, not 129 or 120."""
    spec = make_spec(tmp_path)
    results = tmp_path / "results.jsonl"
    proc = headless(["batch", spec] + ["-q"] * quiet)
    try:
        if not quiet:
            while b"job 1 of" not in proc.stderr.readline():
                assert proc.poll() is None
        proc.stderr.close()  # the session is gone
        proc.wait(timeout=60)
    finally:
        kill_group(proc)
    assert proc.returncode == 0
    assert_every_job_once(spec, results)


@pytest.mark.timeout(90)
def test_headless_run_logs_plain_lines_and_keeps_stdout_clean(tmp_path):
    """stdin closed, no TTY, TERM=dumb: plain progress lines on stderr, nothing on stdout."""
    text = '[mazes]\nfiles = ["m7.txt"]\n[config]\nepisodes = 20\nagents = [1, 2]\nthreads = 1\n'
    spec = make_spec(tmp_path, text)
    code, out, err = run_headless(["batch", spec], env={**os.environ, "TERM": "dumb"})
    assert code == 0, err
    assert out == ""
    assert "\r" not in err and "\033" not in err
    assert "job 1 of 2" in err and "job 2 of 2" in err and "elapsed" in err
    assert_every_job_once(spec, tmp_path / "sweep.jsonl")


# --------------------------------------------------------------------------------------------------
# Dask


@pytest.fixture(scope="module")
def dask_scheduler(tmp_path_factory):
    """The address of a real scheduler with one worker (one thread), both on 127.0.0.1."""
    pytest.importorskip(
        "distributed", reason="the cluster extra (pip install 'tmaze[cluster]') is not installed"
    )
    folder = tmp_path_factory.mktemp("dask")
    info = folder / "scheduler.json"
    # The worker imports test_batch (the failing job runner the tests send it).
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(
            [str(TESTS)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
        ),
    }
    common = dict(
        stdin=subprocess.DEVNULL,
        stdout=open(folder / "log", "wb"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
        env=env,
        cwd=folder,
    )
    dask = [sys.executable, "-m", "dask"]
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                dask
                + [
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(info),
                ],
                **common,
            )
        )
        deadline = time.monotonic() + 60
        while not (info.exists() and info.stat().st_size):
            assert procs[0].poll() is None, (folder / "log").read_text()
            assert time.monotonic() < deadline, "the Dask scheduler did not start"
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written in one go, but be safe
        address = json.loads(info.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(
            subprocess.Popen(
                dask
                + [
                    "worker",
                    address,
                    "--host",
                    "127.0.0.1",
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--no-dashboard",
                ],
                **common,
            )
        )
        from distributed import Client

        with Client(address, timeout=30, set_as_default=False) as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in reversed(procs):
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)
        common["stdout"].close()


@pytest.mark.timeout(120)
def test_dask_runs_real_jobs_records_failures_and_writes_here(tmp_path, dask_scheduler):
    import test_batch

    spec = batch.load_spec(test_batch.write_spec(tmp_path, test_batch.SPEC))
    (tmp_path / "out").mkdir(exist_ok=True)
    summary = batch.run_sweep(
        spec,
        scheduler=dask_scheduler,
        run_job=test_batch.flaky_run_job,
        progress=test_batch.quiet(),
    )
    assert (summary.ran, summary.failed, summary.exit_status) == (12, 6, 1)
    records = [json.loads(x) for x in Path(spec.output).read_text().splitlines()]
    assert sorted(r["job_id"] for r in records) == sorted(j.job_id for j in spec.jobs)
    ok = [r for r in records if r["status"] == "ok"]
    failed = [r for r in records if r["status"] == "failed"]
    assert {r["seed"] for r in ok} == {0} and {r["seed"] for r in failed} == {1}
    assert all(r["error"] == "RuntimeError: boom for seed 1" for r in failed)
    for r in ok:
        validate_record(r)
        assert r["threads"] == 1  # the worker's --nthreads


@pytest.mark.timeout(120)
def test_dask_from_the_cli_resumes_a_sweep_started_locally(tmp_path, dask_scheduler):
    text = SLOW_JOBS.replace("time_limit_s = 0.3", "time_limit_s = 0.05")
    spec = make_spec(tmp_path, text)
    results = tmp_path / "results.jsonl"
    local = batch.load_spec(spec)
    stop = batch.Stop()

    class StopAfterThree(batch.SweepProgress):
        def job_done(self, job, record):
            super().job_done(job, record)
            if self.done == 3:
                stop.set(signal.SIGTERM)

    import io

    line = ProgressLine("tmaze batch", stream=io.StringIO(), tty=False)
    batch.run_sweep(local, stop=stop, progress=StopAfterThree(line))
    assert len(recorded(results)) == 3
    code, out, err = run_headless(["batch", spec, "--scheduler", dask_scheduler])
    assert code == 0, err
    assert out == ""
    assert "3 already in" in err and f"Dask at {dask_scheduler}" in err
    assert_every_job_once(spec, results)


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    pytest.importorskip("distributed", reason="the cluster extra is not installed")
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    spec = batch.load_spec(make_spec(tmp_path))
    with pytest.raises(TmazeError, match="cannot reach the Dask scheduler"):
        list(
            batch.run_dask(spec.jobs, batch.Stop(), f"tcp://127.0.0.1:{port}", connect_timeout_s=2)
        )
