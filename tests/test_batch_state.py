"""What `tmaze batch` says about a sweep is so: --status derived from counts and the writer's
liveness (a spec that gained jobs, a sweep ended by an error, a damaged status file, a reused
pid), retried jobs, `--shard ''`, the --detach hand-over (two at once, a pidfile that cannot be
written, a quick normal end, the hint), and closed standard streams."""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

import pytest
from helpers import (
    JOBS,
    SPEC,
    fake_ok,
    kill_group,
    make_spec,
    quiet,
    recorded,
    tmaze_command,
    write_spec,
)

from tmaze import batch
from tmaze.batch.process import start_token
from tmaze.batch.results import beside
from tmaze.cli import main
from tmaze.core.errors import EnvironmentFailure


def status_of(path, capsys, *extra) -> dict:
    assert main(["batch", str(path), "--status", "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def assert_no_traceback(err: str) -> None:
    assert "Traceback" not in err and "Exception ignored" not in err, err


# --------------------------------------------------------------------------------------------------
# --status: derived, not trusted


def test_a_spec_that_gained_a_size_is_not_finished(tmp_path, capsys):
    path = write_spec(tmp_path, SPEC)
    batch.run_sweep(batch.load_spec(path), run_job=fake_ok, progress=quiet())
    assert status_of(path, capsys)["state"] == "finished"
    path.write_text(SPEC.replace("sizes = [9, 11]", "sizes = [9, 11, 13]"))  # 4 more jobs
    status = status_of(path, capsys)
    assert (status["state"], status["todo"], status["done"]) == ("stopped", 4, 12)
    assert "without 4 of these jobs" in status["reason"]
    assert main(["batch", str(path), "--status"]) == 0
    text = capsys.readouterr().out
    assert "finished" not in text and "stopped" in text and "4 to do" in text


def test_a_sweep_ended_by_an_error_is_stopped_with_the_error(tmp_path, capsys, monkeypatch):
    """The writer's `finally` used to write "finished" whatever ended the sweep."""

    def unreachable(jobs, stop, scheduler, **kw):
        raise EnvironmentFailure(f"cannot reach the Dask scheduler at {scheduler}: refused")
        yield  # a generator, as run_dask is

    monkeypatch.setattr(batch.executors, "run_dask", unreachable)
    monkeypatch.setattr(batch.executors, "check_scheduler", lambda address: None)
    path = write_spec(tmp_path, SPEC)
    assert main(["batch", str(path), "--scheduler", "tcp://127.0.0.1:9", "-q"]) == 1
    err = capsys.readouterr().err
    assert "tmaze: error: cannot reach the Dask scheduler" in err and err.count("\n") == 1
    status = status_of(path, capsys)
    assert (status["state"], status["todo"]) == ("stopped", 12)
    assert status["reason"].startswith("ended by an error: cannot reach the Dask scheduler")


def test_a_stopped_sweep_says_which_signal_stopped_it(tmp_path, capsys):
    path = write_spec(tmp_path, SPEC)
    stop = batch.Stop()

    def stop_after_one(payload, should_stop=None):
        stop.set(signal.SIGTERM)
        return fake_ok(payload)

    batch.run_sweep(batch.load_spec(path), run_job=stop_after_one, stop=stop, progress=quiet())
    status = status_of(path, capsys)
    assert (status["state"], status["done"]) == ("stopped", 1)
    assert status["reason"] == "stopped by SIGTERM"


DAMAGED = [
    '{"state": "running", "pid": "12", "host": 5, "running": "x", "eta_s": "soon"}',
    '{"state": "running", "pid": 1e400, "updated": 1e400, "eta_s": 1e400}',
    '{"state": "running", "pid": %(pid)d, "token": %(token)s, "host": %(host)s, "updated": '
    '1e400, "eta_s": 1e400, "running": [{"job_id": "a", "fraction": 1e400, "running_s": 1e400},'
    ' {"job_id": 7}, 3, {"job_id": "b", "job": ["x"], "fraction": -1, "running_s": true}]}',
    '{"state": "running", "pid": 99999999999999999999999, "host": null}',
    '{"state": ["running"], "pid": true, "running": {"job_id": "a"}}',
    '["running"]',
    '{"state": "running"',
    "",
    '{"state": "finished", "reason": 12}',
]


@pytest.mark.parametrize("text", DAMAGED, ids=[f"damaged-{i}" for i in range(len(DAMAGED))])
def test_a_damaged_status_file_gives_a_status_not_a_traceback(tmp_path, capsys, text):
    import socket

    path = write_spec(tmp_path, SPEC)
    spec = batch.load_spec(path)
    batch.run_sweep(batch.shard(spec, 1, 2), run_job=fake_ok, progress=quiet())
    fill = dict(pid=os.getpid(), token=json.dumps(start_token(os.getpid())))
    fill["host"] = json.dumps(socket.gethostname())
    with open(beside(spec.output, ".status.json"), "w") as f:
        f.write(text % fill if "%(" in text else text)
    status = status_of(path, capsys)
    assert status["done"] + status["todo"] == 12
    assert status["state"] in ("running", "stopped", "died")
    assert status["eta_s"] is None
    for job in status["running"]:  # only what has its type is shown
        assert isinstance(job["job_id"], str) and isinstance(job["job"], str)
        assert job["fraction"] is None and job["running_s"] is None
    assert main(["batch", str(path), "--status"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith(f"{spec.output}: 12 jobs") and err == ""


def test_a_reused_pid_is_not_a_running_writer(tmp_path, capsys):
    """The status file names a pid that now belongs to another process (here: this one, alive,
    with another start token): the writer is gone."""
    path = write_spec(tmp_path, SPEC)
    spec = batch.load_spec(path)
    batch.run_sweep(batch.shard(spec, 1, 2), run_job=fake_ok, progress=quiet())
    status_path = beside(spec.output, ".status.json")
    written = json.loads(open(status_path).read())
    assert written["pid"] == os.getpid() and written["token"] == start_token(os.getpid())
    if written["token"] is None:
        pytest.skip("no /proc here: a pid's start time cannot be read")
    with open(status_path, "w") as f:
        json.dump(dict(written, state="running"), f)
    with batch.ResultsFile(spec.output) as lock:
        lock.take_lock()  # as the writer holds it while it runs
        assert status_of(path, capsys)["state"] == "running"  # the same process: alive
        boot, ticks = written["token"].rsplit(":", 1)
        with open(status_path, "w") as f:
            json.dump(dict(written, state="running", token=f"{boot}:{int(ticks) + 1}"), f)
        status = status_of(path, capsys)
        assert status["state"] == "died"
        main(["batch", str(path), "--status"])
        assert "is gone" in capsys.readouterr().out


def test_a_running_sweeps_time_left_is_never_an_estimate_run_out(tmp_path, capsys):
    """The writer said 100 s left: a minute later 40 s are left; once the 100 s have passed while
    it still runs, no time left is given rather than "about 0:00:00 left"."""
    path = write_spec(tmp_path, SPEC)
    spec = batch.load_spec(path)
    batch.run_sweep(batch.shard(spec, 1, 2), run_job=fake_ok, progress=quiet())
    status_path = beside(spec.output, ".status.json")
    written = json.loads(open(status_path).read())
    if written["token"] is None:
        pytest.skip("no /proc here: a pid's start time cannot be read")
    with batch.ResultsFile(spec.output) as lock:
        lock.take_lock()  # as the writer holds it while it runs
        for ago, left in ((60, 40), (130, None)):
            with open(status_path, "w") as f:
                json.dump(dict(written, state="running", eta_s=100, updated=time.time() - ago), f)
            status = status_of(path, capsys)
            assert status["state"] == "running"
            assert status["eta_s"] == (pytest.approx(left, abs=5) if left else None)
            main(["batch", str(path), "--status"])
            assert ("left" in capsys.readouterr().out) == bool(left)


def test_a_writer_on_another_host_is_a_claim_not_a_running_sweep(tmp_path, capsys):
    """Another host's process cannot be checked from here: its old claim of running is given as
    a claim with its age, never as running, and the counts say finished once all is recorded."""
    path = write_spec(tmp_path, SPEC)
    spec = batch.load_spec(path)
    batch.run_sweep(batch.shard(spec, 1, 2), run_job=fake_ok, progress=quiet())
    claim = {"state": "running", "pid": 4242, "host": "lab9", "updated": time.time() - 3600 * 50}
    claim["running"] = [{"job_id": "a", "job": "m7.txt default"}]
    status_file = beside(spec.output, ".status.json")
    with open(status_file, "w") as f:
        json.dump(claim, f)
    status = status_of(path, capsys)
    assert status["state"] == "unknown" and status["todo"] > 0 and status["running"] == []
    assert status["reason"].startswith("the sweep on lab9 said it was running, last heard")
    assert "50:00:0" in status["reason"] and "may have stopped" in status["reason"]
    assert main(["batch", str(path), "--status"]) == 0
    text = capsys.readouterr().out
    assert "state unknown: the sweep on lab9" in text and "running:" not in text
    batch.run_sweep(spec, run_job=fake_ok, progress=quiet())  # the rest, here
    with open(status_file, "w") as f:
        json.dump(claim, f)
    status = status_of(path, capsys)
    assert (status["state"], status["todo"], status["host"]) == ("finished", 0, "lab9")


def test_a_live_pid_without_the_results_lock_is_not_a_running_writer(tmp_path, capsys):
    """A status file without a start token (hand-made, or an older tmaze's) naming a live
    process: no process holds the results file's lock, so no sweep writes it."""
    from tmaze.batch.results import lock_held

    path = write_spec(tmp_path, SPEC)
    spec = batch.load_spec(path)
    batch.run_sweep(batch.shard(spec, 1, 2), run_job=fake_ok, progress=quiet())
    if lock_held(spec.output) is None:
        pytest.skip("no /proc/locks here: a held lock cannot be seen without taking it")
    import socket

    with open(beside(spec.output, ".status.json"), "w") as f:
        json.dump({"state": "running", "pid": os.getppid(), "host": socket.gethostname()}, f)
    assert status_of(path, capsys)["state"] == "died"
    with batch.ResultsFile(spec.output) as lock:
        lock.take_lock()
        assert lock_held(spec.output) is True
        assert status_of(path, capsys)["state"] == "running"
    assert lock_held(spec.output) is False


# --------------------------------------------------------------------------------------------------
# Retries


@pytest.mark.slow
def test_a_retried_job_is_not_running_beside_its_retry_and_its_time_counts_anew(tmp_path):
    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    two = replace(spec, jobs=spec.jobs[:2])
    flaky, steady = two.jobs
    attempts, seen = {}, {}

    def run_job(payload, should_stop, on_progress):
        jid = payload["job_id"]
        attempts[jid] = attempts.get(jid, 0) + 1
        on_progress(0.1)  # running now
        if jid == flaky.job_id and attempts[jid] == 1:
            time.sleep(1.0)
            raise RuntimeError("first attempt fails")
        time.sleep(2.2)  # the status file is rewritten meanwhile
        on_progress(0.5)
        seen[(jid, attempts[jid])] = batch.sweep_status(two)
        return fake_ok(payload)

    batch.run_sweep(two, run_job=run_job, retries=1, progress=quiet())
    assert attempts == {flaky.job_id: 2, steady.job_id: 1}
    during_steady = [r["job_id"] for r in seen[(steady.job_id, 1)]["running"]]
    assert during_steady == [steady.job_id]  # the failed attempt is not "running"
    retry = seen[(flaky.job_id, 2)]["running"]
    assert [r["job_id"] for r in retry] == [flaky.job_id]  # once
    assert retry[0]["running_s"] < 2.2 + 1.5  # from the retry's start, not the first attempt's


# --------------------------------------------------------------------------------------------------
# --shard ''


@pytest.mark.parametrize("text", ["", " ", "1", "/"])
def test_an_empty_or_malformed_shard_is_refused(tmp_path, capsys, text):
    path = write_spec(tmp_path, SPEC)
    assert main(["batch", str(path), "--shard", text, "--dry-run"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("tmaze: error: --shard") and err.count("\n") == 1


# --------------------------------------------------------------------------------------------------
# --detach: the lock held across the hand-over


def tmaze_run(args, timeout=90, **kw):
    return subprocess.run(
        tmaze_command() + [str(a) for a in args],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=timeout,
        start_new_session=True,
        **kw,
    )


def wait_until(predicate, timeout=90, what="it"):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_two_detach_of_one_spec_at_once_start_one_sweep(tmp_path):
    spec = make_spec(tmp_path)
    results, pidfile = tmp_path / "results.jsonl", tmp_path / "results.pid"
    procs = [
        subprocess.Popen(
            tmaze_command() + ["batch", str(spec), "--detach"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=90) for p in procs]
    codes = sorted(p.returncode for p in procs)
    errs = [err for _, err in outs]
    assert codes == [0, 2], errs
    winner = errs[[p.returncode for p in procs].index(0)]
    loser = errs[[p.returncode for p in procs].index(2)]
    assert "another tmaze batch is writing it" in loser and loser.count("\n") == 1
    pid = int(winner.split("started pid ")[1].split()[0])
    try:
        assert int(pidfile.read_text()) == pid and pid_alive(pid)  # the real writer, kept
        wait_until(lambda: not pidfile.exists(), what="the sweep to end")
    finally:
        if pid_alive(pid):
            os.kill(pid, signal.SIGKILL)
    assert sorted(recorded(results)) == sorted(j.job_id for j in batch.load_spec(spec).jobs)


@pytest.mark.timeout(120)
def test_a_pidfile_that_cannot_be_written_starts_nothing(tmp_path):
    spec = make_spec(tmp_path)
    (tmp_path / "results.pid").mkdir()
    r = tmaze_run(["batch", spec, "--detach"])
    assert r.returncode == 2
    assert r.stderr.startswith("tmaze: error: ") and "results.pid" in r.stderr
    assert r.stderr.count("\n") == 1 and "started" not in r.stderr
    time.sleep(1.5)  # a child that ran anyway would have written by now
    assert not (tmp_path / "results.jsonl").exists()
    assert (
        not (tmp_path / "results.log").exists()
        or "job" not in (tmp_path / "results.log").read_text()
    )


@pytest.mark.timeout(120)
def test_a_quick_normal_end_with_failed_jobs_is_a_start_not_a_failure(tmp_path):
    """Everything recorded already, one job failed: the detached sweep ends at once with exit 1
    (some job failed), which is a normal end, not "stopped at once"."""
    spec = make_spec(tmp_path)
    jobs = batch.load_spec(spec).jobs
    with open(tmp_path / "results.jsonl", "w") as f:
        for i, job in enumerate(jobs):
            status = "failed" if i == 0 else "ok"
            f.write(json.dumps({"job_id": job.job_id, "status": status, "error": "x"}) + "\n")
    r = tmaze_run(["batch", spec, "--detach"])
    assert r.returncode == 0, r.stderr
    assert r.stderr.startswith("tmaze batch: started pid ") and r.stderr.count("\n") == 1
    wait_until(lambda: not (tmp_path / "results.pid").exists(), what="the sweep to end")
    assert f"{JOBS} already recorded, 1 failed" in (tmp_path / "results.log").read_text()


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_the_detach_hint_names_the_same_results_file(tmp_path):
    spec = make_spec(tmp_path)
    out = tmp_path / "elsewhere.jsonl"
    r = tmaze_run(["batch", spec, "--detach", "--shard", "1/2", "-o", out])
    assert r.returncode == 0, r.stderr
    hint = r.stderr.split("see `")[1].split("`")[0]
    assert hint == f"tmaze batch {spec} -o {out} --shard 1/2 --status"
    try:
        status = tmaze_run([*hint.split()[1:], "--json"])
        assert json.loads(status.stdout)["output"] == str(out)
    finally:
        wait_until(lambda: not (tmp_path / "elsewhere.pid").exists(), what="the sweep to end")
    assert len(recorded(out)) == len(batch.shard(batch.load_spec(spec), 1, 2).jobs)


# --------------------------------------------------------------------------------------------------
# Closed standard streams


def closing(*fds):
    def close():
        for fd in fds:
            os.close(fd)

    return close


FAST = '[mazes]\nfiles = ["m7.txt"]\n[config]\nepisodes = 20\nagents = [1, 2]\nthreads = 1\n'


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    "fds",
    [
        pytest.param((2,), id="2>&-", marks=pytest.mark.slow),
        pytest.param((1,), id=">&-", marks=pytest.mark.slow),
        pytest.param((1, 2), id=">&- 2>&-"),
    ],
)
def test_a_sweep_with_closed_streams_runs_and_exits_0(tmp_path, fds):
    spec = make_spec(tmp_path, FAST)
    r = tmaze_run(["batch", spec], preexec_fn=closing(*fds))
    assert r.returncode == 0, r.stderr
    assert_no_traceback(r.stderr)
    assert len(recorded(tmp_path / "sweep.jsonl")) == 2
    assert not (tmp_path / ".sweep.jsonl.lock").read_text()  # nothing written into the lock


@pytest.mark.timeout(60)
def test_status_json_into_a_closed_stdout_is_one_line_exit_1(tmp_path):
    spec = make_spec(tmp_path, FAST)
    r = tmaze_run(["batch", spec, "--status", "--json"], preexec_fn=closing(1))
    assert r.returncode == 1
    assert r.stderr == "tmaze: error: stdout: cannot write: it was closed\n"


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_detach_with_closed_streams_starts_the_sweep_and_exits_0(tmp_path):
    spec = make_spec(tmp_path)
    proc = subprocess.Popen(
        tmaze_command() + ["batch", str(spec), "--detach"],
        stdin=subprocess.DEVNULL,
        start_new_session=True,
        preexec_fn=closing(1, 2),
    )
    try:
        assert proc.wait(timeout=90) == 0
    finally:
        kill_group(proc)
    wait_until(lambda: (tmp_path / "results.pid").exists() or recorded(tmp_path / "results.jsonl"))
    wait_until(lambda: not (tmp_path / "results.pid").exists(), what="the sweep to end")
    assert len(recorded(tmp_path / "results.jsonl")) == JOBS
    assert "tmaze: error" not in (tmp_path / "results.log").read_text()


def test_stdout_and_stderr_closed_at_start_are_pointed_at_dev_null():
    code = (
        "import os, sys\n"
        "from tmaze.cli.streams import ensure_std_streams\n"
        "closed = ensure_std_streams()\n"
        "f = open(os.devnull)\n"  # a file opened now must not get descriptor 1 or 2
        "print(sorted(closed), f.fileno() > 2, file=sys.stderr)\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, preexec_fn=closing(1)
    )
    assert r.returncode == 0 and r.stderr == "[1] True\n"


# --------------------------------------------------------------------------------------------------
# Files beside the results that are not what they should be: never a hang


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "folder", "huge"])
def test_a_status_file_that_is_not_a_small_regular_file_is_ignored(tmp_path, capsys, kind):
    path = write_spec(tmp_path, SPEC)
    spec = batch.load_spec(path)
    status_path = beside(spec.output, ".status.json")
    if kind == "fifo":
        os.mkfifo(status_path)
    elif kind == "dev-zero":
        os.symlink("/dev/zero", status_path)
    elif kind == "folder":
        os.mkdir(status_path)
    else:
        with open(status_path, "w") as f:
            f.write('{"state": "running", "pad": "' + "x" * (2 << 20) + '"}')
    status = status_of(path, capsys)
    assert (status["state"], status["todo"]) == ("not started", 12)
    if kind == "fifo":  # the sweep itself does not block on it either
        summary = batch.run_sweep(batch.shard(spec, 1, 4), run_job=fake_ok, progress=quiet())
        assert summary.exit_status == 0


@pytest.mark.timeout(60)
@pytest.mark.parametrize("name", [".results.jsonl.lock", ".results.jsonl.torn", "results.log"])
def test_a_fifo_or_folder_beside_the_results_is_refused_not_waited_on(tmp_path, name):
    spec = make_spec(tmp_path, FAST.replace("[mazes]", 'output = "results.jsonl"\n[mazes]'))
    if name.endswith(".torn"):
        (tmp_path / "results.jsonl").write_text('{"job_id": "01')  # a torn tail to keep
    for make in (os.mkfifo, os.mkdir):
        make(tmp_path / name)
        argv = ["batch", spec, "-q"] + (["--detach"] if name.endswith(".log") else [])
        r = tmaze_run(argv, timeout=30)
        assert r.returncode == 2
        assert r.stderr.startswith("tmaze: error: ") and r.stderr.count("\n") == 1
        assert f"{name}: is " in r.stderr  # "is not a regular file", "is a FIFO", ...
        if make is os.mkdir:
            os.rmdir(tmp_path / name)
        else:
            os.unlink(tmp_path / name)


@pytest.mark.timeout(30)
def test_a_fifo_as_the_pidfile_or_log_is_not_waited_on_at_the_end(tmp_path, monkeypatch):
    from tmaze.batch import detach

    pidfile, log = tmp_path / "results.pid", tmp_path / "results.log"
    os.mkfifo(pidfile)
    os.mkfifo(log)
    monkeypatch.setenv("TMAZE_PIDFILE", str(pidfile))
    with detach.pidfile_of_this_process():
        pass
    assert pidfile.exists()  # not the sweep's pid: left as it is, and nothing blocked
    assert detach._tail(log) == ""
    log.unlink()
    log.write_text("one\ntwo\n" + "x" * 10_000 + "\nthree\nfour\n")
    assert detach._tail(log, 2) == "three / four"
