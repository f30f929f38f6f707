"""Faults of the environment, through the installed `tmaze`: a full disk, closed pipes, FIFOs,
symlinks, read-only files and signals during writes. Each ends in one line (or, for a closed pipe,
quietly) with the right exit status, never a traceback or a hang, and nothing of the user's lost."""

import contextlib
import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import DATA

from tmaze.cli import main

M7 = str(DATA / "maze7x7.txt")
M31 = str(DATA / "maze31x31.txt")
TMAZE = [sys.executable, "-m", "tmaze.cli"]


def tmaze(*argv, timeout=60, **kwargs):
    """Run the CLI in a subprocess (a regression that hangs fails on the timeout, not forever)."""
    if "stdout" not in kwargs and "stderr" not in kwargs:
        kwargs["capture_output"] = True
    return subprocess.run([*TMAZE, *map(str, argv)], text=True, timeout=timeout, **kwargs)


def assert_one_error_line(err: str, *words):
    assert "Traceback" not in err and "Exception ignored" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tmaze: error: "), err
    for word in words:
        assert word in lines[0], err


@pytest.fixture
def tiny_disk(tmp_path):
    """A 64 KiB tmpfs (root only); else the test is skipped (the ENOSPC writer tests still run)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    ok = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)], capture_output=True
    )
    if ok.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], capture_output=True)


# -- a full disk -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["info", M7],
        ["info", M7, "--json"],
        ["generate", "301"],
        ["generate", "9", "--format", "ascii"],
        ["--help"],
        ["train", "--help"],
    ],
)
def test_stdout_on_a_full_disk_exits_1_with_one_line(argv):
    with open("/dev/full", "w") as full:
        r = tmaze(*argv, stdout=full, stderr=subprocess.PIPE)
    assert r.returncode == 1
    assert_one_error_line(r.stderr, "No space left on device")


def test_output_file_on_a_full_disk_leaves_the_old_file_and_no_temporary(tiny_disk):
    out = tiny_disk / "m.txt"
    out.write_text("old\n")
    r = tmaze("generate", "301", "-o", out)  # 180 KB into 64 KiB
    assert r.returncode == 1
    assert_one_error_line(r.stderr, str(out), "No space left on device")
    assert out.read_text() == "old\n" and os.listdir(tiny_disk) == ["m.txt"]


def test_a_writer_raising_enospc_gives_exit_1(monkeypatch, tmp_path, capsys):
    """Where no tmpfs can be mounted: the fsync of the atomic write fails as on a full disk."""

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    out = tmp_path / "m.txt"
    assert main(["generate", "9", "-o", str(out)]) == 1
    assert_one_error_line(capsys.readouterr().err, str(out), "No space left on device")
    assert os.listdir(tmp_path) == []


def test_an_error_line_into_a_full_stderr_keeps_its_exit_status():
    with open("/dev/full", "w") as full:
        r = tmaze("info", str(DATA / "missing.txt"), stdout=subprocess.PIPE, stderr=full)
    assert r.returncode == 2 and r.stdout == ""  # the error line could not be written: no crash


# -- closed pipes ----------------------------------------------------------------------------------


@pytest.mark.parametrize("argv", [["info", M7, "--json"], ["generate", "101"]])
def test_a_closed_pipe_exits_quietly(argv):
    p = subprocess.Popen([*TMAZE, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before the first write
    try:
        err = p.stderr.read().decode()
        status = p.wait(timeout=60)
    finally:
        p.kill()
        p.stderr.close()
    assert status == 1 and err == ""


# -- FIFOs, devices, folders ----------------------------------------------------------------------


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "fifo"
    os.mkfifo(path)
    return path


@pytest.mark.parametrize(
    "make_argv, words",
    [
        (lambda f: ["info", f], ["is a FIFO"]),
        (lambda f: ["info", "/dev/zero"], ["/dev/zero: is a character device"]),
        (lambda f: ["solve", M7, "--policy", f], ["is a FIFO, not a policy file"]),
        (lambda f: ["solve", M7, "--policy", "/dev/zero"], ["is a character device"]),
        (lambda f: ["generate", "9", "-o", f], ["is a FIFO; refusing to replace it"]),
        (lambda f: ["generate", "9", "-o", "/dev/null"], ["is a character device; refusing"]),
        (lambda f: ["train", M7, "--save", f], ["is a FIFO; refusing"]),
    ],
)
def test_special_files_are_refused_at_once(fifo, make_argv, words):
    r = tmaze(*make_argv(fifo), timeout=30)
    assert r.returncode == 2
    assert_one_error_line(r.stderr, *words)
    assert fifo.exists() and not fifo.is_file()  # still a FIFO


# -- symlinks and read-only files ------------------------------------------------------------------


def test_output_through_a_symlink_replaces_the_target_and_keeps_the_link(tmp_path):
    target = tmp_path / "real.txt"
    target.write_text("old")
    target.chmod(0o600)
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    r = tmaze("generate", "9", "-o", link)
    assert r.returncode == 0, r.stderr
    assert link.is_symlink() and target.read_text().startswith("0\t0")
    assert target.stat().st_mode & 0o777 == 0o600
    assert sorted(os.listdir(tmp_path)) == ["link.txt", "real.txt"]


def test_a_read_only_output_is_refused_and_kept(tmp_path):
    out = tmp_path / "ro.txt"
    out.write_text("mine")
    out.chmod(0o444)
    r = tmaze("generate", "9", "-o", out)
    assert r.returncode == 2
    assert_one_error_line(r.stderr, "read-only")
    assert out.read_text() == "mine" and out.stat().st_mode & 0o777 == 0o444


@pytest.mark.parametrize(
    "save, words", [("", ["empty --save file name"]), ("no/such/dir/p.npz", ["does not exist"])]
)
def test_bad_save_paths_are_refused_before_learning(tmp_path, save, words):
    r = tmaze("train", M7, "-q", "--save", save, cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == ""  # no summary: it never learned
    assert_one_error_line(r.stderr, *words)


# -- signals during writes -------------------------------------------------------------------------

SIGTERM_DURING_WRITE = """
import os, signal, sys
from tmaze.core import io
from tmaze.cli import _raise_on_sigterm
from tmaze.core.errors import Terminated
_raise_on_sigterm(True)  # what main() installs: SIGTERM raises Terminated
try:
    with io.atomic_open(os.environ["OUT"], "w") as f:
        f.write("half of the new")
        os.kill(os.getpid(), signal.SIGTERM)
        f.write(" content")
except Terminated:
    sys.exit(143)
"""


def test_sigterm_inside_an_atomic_write_keeps_the_old_file_and_no_temporary(tmp_path):
    out = tmp_path / "f.txt"
    out.write_text("old")
    r = subprocess.run(
        [sys.executable, "-c", SIGTERM_DURING_WRITE],
        env={**os.environ, "OUT": str(out)},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 143, r.stderr
    assert out.read_text() == "old" and os.listdir(tmp_path) == ["f.txt"]


@pytest.mark.slow
@pytest.mark.parametrize(
    "sig, status, message",
    [(signal.SIGINT, 130, "warning: interrupted"), (signal.SIGTERM, 143, "warning: interrupted")],
)
def test_a_signalled_train_never_replaces_an_existing_policy(tmp_path, sig, status, message):
    policy = tmp_path / "p.npz"
    first = tmaze("train", M7, "-q", "--save", policy, timeout=120)
    assert first.returncode == 0, first.stderr
    before = policy.read_bytes()
    p = subprocess.Popen(
        [
            *TMAZE,
            "train",
            M31,
            "-q",
            "--agents",
            "1",
            "--threads",
            "1",
            "--episodes",
            "1000000000",
            "--max-moves",
            "1000000",
            "--save",
            str(policy),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(5)  # importing Taichi and compiling take a few seconds
        p.send_signal(sig)
        out, err = p.communicate(timeout=120)
    finally:
        with contextlib.suppress(ProcessLookupError):
            p.kill()
    assert p.returncode == status, err
    assert message in err and "Traceback" not in err
    assert policy.read_bytes() == before
    assert sorted(Path(tmp_path).iterdir()) == [policy]


# -- a full disk during a batch sweep --------------------------------------------------------------

SWEEP = '[mazes]\nfiles = ["m7.txt"]\n[config]\nepisodes = 20\nagents = 1\n'


def fill(folder: Path, leave_pages: int = 0) -> Path:
    """Fill the disk of `folder` to the last byte, then free `leave_pages` pages of 4 KiB."""
    filler = folder / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT)
    try:
        for size in (65536, 4096, 1):
            with contextlib.suppress(OSError):
                while True:
                    os.write(fd, b"x" * size)
        os.ftruncate(fd, max(0, os.fstat(fd).st_size - 4096 * leave_pages))
    finally:
        os.close(fd)
    return filler


def sweep_on(disk: Path, repeats: int) -> Path:
    (disk / "m7.txt").write_text(Path(M7).read_text())
    spec = disk / "s.toml"
    spec.write_text(f"repeats = {repeats}\noutput = 'r.jsonl'\n" + SWEEP)
    return spec


def whole_records(path: Path) -> list[str]:
    data = path.read_bytes() if path.exists() else b""
    assert data == b"" or data.endswith(b"\n"), data[-80:]  # no torn tail left behind
    return [json.loads(line)["job_id"] for line in data.splitlines()]


@pytest.mark.timeout(180)
def test_a_full_disk_during_batch_names_the_file_keeps_whole_records_and_resumes(tiny_disk):
    spec = sweep_on(tiny_disk, repeats=12)  # far more records than the free pages hold
    results = tiny_disk / "r.jsonl"
    filler = fill(tiny_disk, leave_pages=2)
    r = tmaze("batch", spec, "-q")
    assert r.returncode == 1, r.stderr
    assert_one_error_line(r.stderr, str(results), "cannot write a record", "No space left")
    first = whole_records(results)
    assert len(first) < 12 and not (tiny_disk / ".r.jsonl.torn").exists()
    state = json.loads(tmaze("batch", spec, "--status", "--json").stdout)
    assert state["state"] == "stopped" and "No space left" in state["reason"]
    # a resume on a disk still full: exit 1 again (a machine failure), nothing lost or left
    r = tmaze("batch", spec, "-q")
    assert r.returncode == 1
    assert_one_error_line(r.stderr, "No space left")
    assert whole_records(results)[: len(first)] == first
    assert not (tiny_disk / ".r.jsonl.torn").exists()
    filler.unlink()
    r = tmaze("batch", spec, "-q")
    assert r.returncode == 0, r.stderr
    got = whole_records(results)
    assert got[: len(first)] == first and len(got) == len(set(got)) == 12


@pytest.mark.timeout(120)
def test_a_torn_tail_on_a_full_disk_is_one_line_exit_1_and_no_empty_torn_file(tiny_disk):
    spec = sweep_on(tiny_disk, repeats=2)
    results = tiny_disk / "r.jsonl"
    results.write_text('{"job_id": "0123456789abcdef", "status": "failed"}\n{"job_id": "01')
    before = results.read_bytes()
    filler = fill(tiny_disk)
    r = tmaze("batch", spec, "-q")
    assert r.returncode == 1
    assert_one_error_line(r.stderr, ".r.jsonl.torn", "No space left")
    assert results.read_bytes() == before  # repaired only once its tail can be kept
    assert not (tiny_disk / ".r.jsonl.torn").exists()
    filler.unlink()
    r = tmaze("batch", spec, "-q")
    assert r.returncode == 0, r.stderr
    assert (tiny_disk / ".r.jsonl.torn").read_text() == '{"job_id": "01\n'


def test_a_short_write_then_enospc_is_cut_off_at_once(tmp_path, monkeypatch):
    """Where no tmpfs can be mounted: the disk fills in the middle of a record's line."""
    from tmaze.batch.results import ResultsFile
    from tmaze.core.errors import EnvironmentFailure

    path = tmp_path / "r.jsonl"
    results = ResultsFile(path)
    results.open()
    results.append({"job_id": "a" * 16, "status": "ok"})
    before = path.read_bytes()
    real_write = os.write
    calls = []

    def filling(fd, data):
        calls.append(len(data))
        if len(calls) == 1:
            return real_write(fd, bytes(data[:10]))  # what fitted
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "write", filling)
    with pytest.raises(EnvironmentFailure, match=f"{path}: cannot write a record: No space"):
        results.append({"job_id": "b" * 16, "status": "ok"})
    monkeypatch.undo()
    assert len(calls) == 2 and path.read_bytes() == before  # cut back at once, not next open
    results.close()
