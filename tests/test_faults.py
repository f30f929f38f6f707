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


# -- no output may be an input ---------------------------------------------------------------------


@pytest.mark.parametrize("how", ["same", "symlink", "hardlink"])
def test_an_output_that_is_an_input_is_refused_and_the_input_kept(tmp_path, how):
    maze = tmp_path / "m.txt"
    maze.write_bytes(Path(M7).read_bytes())
    save = {"same": maze, "symlink": tmp_path / "l.npz", "hardlink": tmp_path / "h.npz"}[how]
    if how == "symlink":
        save.symlink_to(maze)
    elif how == "hardlink":
        os.link(maze, save)
    r = tmaze("train", maze, "-q", "--save", save, timeout=30)
    assert r.returncode == 2 and r.stdout == ""  # refused before learning
    assert_one_error_line(r.stderr, "would overwrite the maze file")
    assert maze.read_bytes() == Path(M7).read_bytes()


@pytest.mark.parametrize(
    "make_argv, words",
    [
        (lambda d: ["bench", "--sizes", "7", "--json", d / "a", "--csv", d / "a"], ["one file"]),
        (lambda d: ["batch", d / "s.toml", "-o", d / "s.toml", "--dry-run"], ["sweep spec"]),
        (lambda d: ["batch", d / "s.toml", "-o", d / "m.txt", "--dry-run"], ["maze file"]),
        (lambda d: ["bench", "--mazes", d, "--json", d / "m.txt"], ["maze file"]),
        (lambda d: ["report", d / "r.svg", "--figures", d], ["figures over the results file"]),
    ],
)
def test_no_command_writes_over_its_own_inputs(tmp_path, make_argv, words):
    (tmp_path / "m.txt").write_bytes(Path(M7).read_bytes())
    (tmp_path / "s.toml").write_text('[mazes]\nfiles = ["m.txt"]\n[config]\nepisodes = 5\n')
    (tmp_path / "r.svg").write_text("[]")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    r = tmaze(*make_argv(tmp_path), timeout=30)
    assert r.returncode == 2, r.stderr
    assert_one_error_line(r.stderr, *words)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


# -- every output checked before the work ----------------------------------------------------------


@pytest.mark.parametrize(
    "make_argv, words",
    [
        (lambda d: ["train", M7, "-q", "--save", "/proc/x.npz"], ["cannot create files in /proc"]),
        (lambda d: ["bench", "--sizes", "7", "--figures", d / "afile"], ["is a regular file"]),
        (lambda d: ["bench", "--sizes", "7", "--figures", ""], ["empty --figures folder name"]),
        (lambda d: ["bench", "--sizes", "7", "--figures", d / "dang"], ["a dangling symlink to"]),
        (lambda d: ["bench", "--sizes", "7", "--json", "/proc/x.json"], ["/proc"]),
        (lambda d: ["generate", "9", "-o", "/proc/m.txt"], ["cannot create files in /proc"]),
    ],
)
def test_bad_outputs_are_refused_before_any_work(tmp_path, make_argv, words):
    (tmp_path / "afile").write_text("mine")
    (tmp_path / "dang").symlink_to(tmp_path / "nowhere")
    t0 = time.monotonic()
    r = tmaze(*make_argv(tmp_path), timeout=30)
    assert r.returncode == 2 and r.stdout == ""
    assert_one_error_line(r.stderr, *words)  # no progress line: nothing ran
    assert time.monotonic() - t0 < 5
    assert (tmp_path / "afile").read_text() == "mine"


def test_a_read_only_mount_is_named_as_such(tiny_disk, tmp_path):
    subprocess.run(["mount", "-o", "remount,ro", str(tiny_disk)], check=True)
    r = tmaze("train", M7, "-q", "--save", tiny_disk / "p.npz", timeout=30)
    assert r.returncode == 1 and r.stdout == ""  # the machine's refusal, not the user's
    assert_one_error_line(r.stderr, "Read-only file system")


# -- one input policy ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "make_argv, words",
    [
        (lambda f, d: ["batch", f, "--dry-run"], ["is a FIFO, not a sweep spec"]),
        (lambda f, d: ["batch", f, "--status"], ["is a FIFO, not a sweep spec"]),
        (lambda f, d: ["batch", "/dev/zero", "--dry-run"], ["is a character device"]),
        (lambda f, d: ["batch", d, "--dry-run"], ["is a directory"]),
        (lambda f, d: ["report", d], ["is a directory, not a results file"]),
        (lambda f, d: ["report", f], ["is a FIFO, not a results file"]),
        (lambda f, d: ["report", "/dev/zero"], ["is a character device"]),
        (lambda f, d: ["info", d / "dang"], ["a dangling symlink to"]),
        (lambda f, d: ["report", d / "dang"], ["a dangling symlink to"]),
        (lambda f, d: ["batch", d / "dang", "--dry-run"], ["a dangling symlink to"]),
    ],
)
def test_every_input_is_a_regular_file_refused_at_once(fifo, tmp_path, make_argv, words):
    (tmp_path / "dang").symlink_to(tmp_path / "nowhere")
    t0 = time.monotonic()
    r = tmaze(*make_argv(fifo, tmp_path), timeout=20)
    assert r.returncode == 2
    assert_one_error_line(r.stderr, *words)
    assert time.monotonic() - t0 < 5


def test_a_huge_spec_is_refused_before_reading(tmp_path):
    spec = tmp_path / "s.toml"
    with open(spec, "wb") as f:
        f.truncate(64 * 2**20)  # sparse: costs no disk
    r = tmaze("batch", spec, "--dry-run", timeout=20)
    assert r.returncode == 2
    assert_one_error_line(r.stderr, "more than a sweep spec may hold")


# -- caps checked before anything is built --------------------------------------------------------


@pytest.mark.parametrize(
    "argv, words",
    [
        (["bench", "--repeats", "1000000000", "--sizes", "7"], ["more than 100000"]),
        (["bench", "--sizes", "5000"], ["more than --max-cells"]),
        (["generate", "100000"], ["more than --max-cells"]),
    ],
)
def test_caps_are_refused_at_once(argv, words):
    t0 = time.monotonic()
    r = tmaze(*argv, timeout=20)
    assert r.returncode == 2 and r.stdout == ""
    assert_one_error_line(r.stderr, *words)
    assert time.monotonic() - t0 < 5


def test_threads_that_cannot_fit_a_memory_limit_are_refused_not_deadlocked():
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (4 * 2**30, 4 * 2**30))

    r = tmaze(
        "train", M7, "-q", "--threads", "999", "--episodes", "5", timeout=60, preexec_fn=limit
    )
    assert r.returncode == 2
    assert_one_error_line(r.stderr, "--threads 999", "ulimit -v", "or fewer")


# -- Taichi's home and cache -----------------------------------------------------------------------


@pytest.mark.parametrize("env", [{"HOME": None}, {"XDG_CACHE_HOME": "FILE"}, {"HOME": "FILE"}])
def test_taichi_runs_without_a_usable_home_or_cache_folder(tmp_path, env):
    """Taichi aborts with HOME unset and crashes when its cache folder is a file."""
    afile = tmp_path / "afile"
    afile.write_text("x")
    environ = dict(os.environ)
    for key, value in env.items():
        if value is None:
            environ.pop(key, None)
        else:
            environ[key] = str(afile)
    r = tmaze("train", M7, "-q", "--episodes", "5", "--threads", "1", env=environ, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "greedy path" in r.stdout and afile.read_text() == "x"


# -- what is printed: control characters from files, ASCII-only streams ---------------------------


@pytest.fixture(scope="module")
def evil_results(tmp_path_factory):
    """A bench results file whose strings hold a screen clear, a title change and a newline."""
    import json

    folder = tmp_path_factory.mktemp("evil")
    path = folder / "r.json"
    r = tmaze("bench", "--sizes", "7", "--repeats", "1", "--episodes", "20", "-q", "--json", path)
    assert r.returncode == 0, r.stderr
    records = json.loads(path.read_text())
    records[0]["variant"] = "\x1b[2Jevil\nline"
    records[0]["maze"]["source"] = "m\x1b]0;owned\x07.txt"
    path.write_text(json.dumps(records))
    return path


@pytest.mark.parametrize(
    "env",
    [
        {},
        {"PYTHONIOENCODING": "ascii"},
        {"LC_ALL": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0"},
    ],
)
def test_report_escapes_control_characters_on_any_stream_encoding(evil_results, env):
    r = tmaze("report", evil_results, env={**os.environ, **env})
    assert r.returncode == 0, r.stderr
    assert "\x1b[2J" not in r.stdout and "\x07" not in r.stdout and "Traceback" not in r.stderr
    assert "\\x1b[2Jevil\\nline" in r.stdout
    if env:
        assert r.stdout.isascii() and "+-half range" in r.stdout


def test_an_error_line_escapes_a_file_name_from_the_user(tmp_path):
    name = tmp_path / "a\x1b[2Jb\nc.txt"
    name.write_text("#####\n#S..#\n#####\n#..G#\n#####\n")
    r = tmaze("train", name, "--start", "fixed", "-q")
    assert r.returncode == 2
    assert_one_error_line(r.stderr, "\\x1b[2Jb\\nc.txt", "cannot reach the goal")


def test_frontier_until_covered_on_an_unsolvable_maze_says_so(tmp_path):
    maze = tmp_path / "m.txt"
    maze.write_text("#######\n#S#...#\n#.#...#\n#.#..G#\n#######\n")
    r = tmaze("train", maze, "--start", "frontier", "--until", "covered", "-q", timeout=120)
    assert r.returncode == 0, r.stderr
    assert "None" not in r.stdout
    assert "greedy path: none: the start cannot reach the goal" in r.stdout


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


@pytest.mark.parametrize("fifo_name", ["m.txt", "s.log", "s.pid"])
def test_a_fifo_among_a_sweeps_files_is_refused_at_once(tmp_path, fifo_name):
    """A FIFO as a spec's maze, or where --detach puts its log or pidfile, blocks nothing."""
    os.mkfifo(tmp_path / fifo_name)
    if fifo_name != "m.txt":
        (tmp_path / "m.txt").write_bytes(Path(M7).read_bytes())
    spec = tmp_path / "s.toml"
    spec.write_text('[mazes]\nfiles = ["m.txt"]\n[config]\nepisodes = 5\n')
    t0 = time.monotonic()
    r = tmaze("batch", spec, "--detach", timeout=20)
    assert r.returncode == 2
    assert_one_error_line(r.stderr, f"{fifo_name}: is a FIFO")
    assert time.monotonic() - t0 < 5


def test_a_worker_count_past_the_cap_is_a_usage_error():
    r = tmaze("batch", "any.toml", "--workers", "100000", timeout=20)
    assert r.returncode == 2 and "expected an integer 1..256" in r.stderr
