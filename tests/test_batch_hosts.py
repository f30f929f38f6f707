"""`tmaze batch --hosts` against a real sshd on 127.0.0.1: a Dask cluster over SSH with TLS.

sshd runs as root from a temporary folder on free ports, with its own host key and a user key. The
sweep runs with HOME set to a temporary home whose ~/.ssh/config and known_hosts make the
"hosts" as a user has them: lab1 and lab2 are aliases of 127.0.0.1 (two hosts, one worker each),
`bare` reaches a port where the remote Python has no tmaze, and `stranger` a port whose host key
is not in known_hosts. Where sshd cannot run (not installed, not root) the tests are skipped with
the reason.
"""

import base64
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import MAZE7, kill_group, recorded, tmaze_command, wait_until

from tmaze.batch.hosts import parse_host, parse_hosts, read_hosts_file
from tmaze.core.errors import TmazeError

SSHD = shutil.which("sshd") or "/usr/sbin/sshd"
REMOTE_HOME = Path("~root").expanduser()
"""The login directory on the "hosts" (sshd logs in as root), where the TLS folders go."""
HOSTS_JOBS = 20

SMALL_JOBS = f"""
repeats = {HOSTS_JOBS // 2}
output = "results.jsonl"
[mazes]
files = ["m7.txt"]
[config]
episodes = [20, 30]
max_moves = 50
agents = 2
"""

SLOW_HOSTS_JOBS = """
repeats = 8
output = "results.jsonl"
[mazes]
files = ["m7.txt"]
[config]
# about a second a job (a time limit; the budget is never reached): a kill or a signal lands in
# the middle of the sweep
episodes = 100000000
max_moves = 50
agents = 2
time_limit_s = 1.0
"""


def _free_ports(n: int) -> list[int]:
    sockets = [socket.socket() for _ in range(n)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def _keygen(path: Path) -> None:
    subprocess.run(
        ["ssh-keygen", "-q", "-t", "ed25519", "-N", "", "-f", str(path)],
        check=True,
        stdin=subprocess.DEVNULL,
    )


class Lab:
    """The sshd, the user's home (ssh config, known_hosts) and helpers to run tmaze with it."""

    def __init__(self, folder: Path, ports: dict):
        self.folder, self.ports = folder, ports
        self.home = folder / "home"
        self.env = {k: v for k, v in os.environ.items() if k != "SSH_AUTH_SOCK"}
        self.env["HOME"] = str(self.home)

    def run(self, args, timeout=240):
        proc = self.start(args)
        try:
            out, err = proc.communicate(timeout=timeout)
        finally:
            kill_group(proc)
        return proc.returncode, out.decode(), err.decode()

    def start(self, args, **kw):
        return subprocess.Popen(
            tmaze_command() + [str(a) for a in args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,
            env=self.env,
            **kw,
        )


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    if not os.path.exists(SSHD) or not shutil.which("ssh-keygen"):
        pytest.skip("openssh-server is not installed (apt-get install openssh-server)")
    if os.geteuid() != 0:
        pytest.skip("sshd needs root here (it switches to the logged-in user)")
    pytest.importorskip("asyncssh", reason="--hosts needs asyncssh (pip install 'tmaze[cluster]')")
    folder = tmp_path_factory.mktemp("lab")
    for name in ("host_key", "user_key", "other_key"):
        _keygen(folder / name)
    shutil.copy(folder / "user_key.pub", folder / "authorized_keys")
    os.chmod(folder / "authorized_keys", 0o600)
    os.makedirs("/run/sshd", exist_ok=True)  # sshd's privilege separation folder
    good, bare, stranger, changed = _free_ports(4)
    ports = {"good": good, "bare": bare, "stranger": stranger, "changed": changed}
    config = folder / "sshd_config"
    config.write_text(
        f"HostKey {folder}/host_key\nAuthorizedKeysFile {folder}/authorized_keys\n"
        f"PidFile {folder}/sshd.pid\nListenAddress 127.0.0.1\n"
        + "".join(f"Port {p}\n" for p in ports.values())
        + "PermitRootLogin yes\nPasswordAuthentication no\nKbdInteractiveAuthentication no\n"
        "UsePAM no\nStrictModes no\nPubkeyAuthentication yes\nMaxStartups 100\n"
        "MaxSessions 100\n"
    )
    home = folder / "home"
    (home / ".ssh").mkdir(parents=True)
    host_key = (folder / "host_key.pub").read_text().split()
    known = "".join(
        f"[127.0.0.1]:{ports[p]} {host_key[0]} {host_key[1]}\n" for p in ("good", "bare")
    )
    other = (folder / "other_key.pub").read_text().split()  # a key the host does not have
    known += f"[127.0.0.1]:{changed} {other[0]} {other[1]}\n"
    (home / ".ssh" / "known_hosts").write_text(known)
    ssh_config = "".join(
        f"Host {alias}\n  HostName 127.0.0.1\n  Port {port}\n  User root\n"
        f"  IdentityFile {folder}/user_key\n"
        for alias, port in (
            ("lab1", good),
            ("lab2", good),
            ("bare", bare),
            ("stranger", stranger),
            ("changed", changed),
        )
    )
    (home / ".ssh" / "config").write_text(ssh_config)
    log = open(folder / "sshd.log", "wb")
    daemon = subprocess.Popen(
        [SSHD, "-D", "-e", "-f", str(config)],
        stdin=subprocess.DEVNULL,
        stdout=log,
        stderr=log,
    )
    try:
        deadline = time.monotonic() + 20
        while True:
            if daemon.poll() is not None:
                pytest.skip(f"sshd could not run: {(folder / 'sshd.log').read_text()[-300:]}")
            try:
                with socket.create_connection(("127.0.0.1", good), timeout=1):
                    break
            except OSError:
                if time.monotonic() > deadline:
                    pytest.skip("sshd did not listen")
                time.sleep(0.2)
        lab = Lab(folder, ports)
        yield lab
    finally:
        daemon.terminate()
        daemon.wait(timeout=10)
        log.close()


def _spec(folder: Path, text: str) -> Path:
    shutil.copy(MAZE7, folder / "m7.txt")
    path = folder / "sweep.toml"
    path.write_text(text)
    return path


def _records(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def _comparable(record: dict) -> dict:
    """A record without what differs between two runs of the same job: timings and the host."""
    out = {}
    for key, value in record.items():
        if key in ("machine", "time", "threads") or key.endswith("_s"):
            continue
        if key == "config":
            value = {k: v for k, v in value.items() if k != "threads"}
        out[key] = value
    return out


def _key_folders(lab) -> set:
    """The TLS folders of the sweeps whose remote processes run under our sshd now: their Dask
    config (in their environment) names the files. (Other test runs on this machine may have
    folders of their own in the same login directory.)"""
    import dask.config

    out = set()
    for pid in _descendants_of_sshd(lab):
        try:
            environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
        except OSError:
            continue
        for item in environ:
            if item.startswith(b"DASK_INTERNAL_INHERIT_CONFIG="):
                config = dask.config.deserialize(item.split(b"=", 1)[1].decode())
                ca = config.get("distributed", {}).get("comm", {}).get("tls", {}).get("ca-file")
                if ca:
                    out.add(REMOTE_HOME / Path(ca).parent)
    return out


def _ps_args() -> list[str]:
    done = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True, check=True)
    return done.stdout.splitlines()


def _descendants_of_sshd(lab) -> set[int]:
    """PIDs of the processes our sshd started (the remote side of the sweep)."""
    root = int((lab.folder / "sshd.pid").read_text())
    children = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                ppid = int(Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry))
    found, todo = set(), [root]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


def _remote_pythons(lab) -> set[int]:
    out = set()
    for pid in _descendants_of_sshd(lab):
        try:
            if b"python" in Path(f"/proc/{pid}/cmdline").read_bytes():
                out.add(pid)
        except OSError:
            continue
    return out


def _dask_processes(lab) -> set[int]:
    out = set()
    for pid in _descendants_of_sshd(lab):
        try:
            args = Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            continue
        if b"distributed" in args or b"multiprocessing" in args:
            out.add(pid)
    return out


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is gone for our purpose
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _status(lab, spec) -> dict:
    code, out, err = lab.run(["batch", spec, "--status", "--json"], timeout=60)
    assert code == 0, err
    return json.loads(out)


# --- host forms (no network) ---


def test_host_forms():
    assert parse_host("lab1") == parse_host("lab1")
    h = parse_host("alice@lab2:2222")
    assert (h.name, h.user, h.port, h.workers) == ("lab2", "alice", 2222, None)
    assert h.connect_options() == {"username": "alice", "port": 2222}
    assert parse_host("lab3:4", counts=True).workers == 4
    h = parse_host("bob@lab4:2200:3", counts=True)
    assert (h.text, h.port, h.workers) == ("bob@lab4:2200", 2200, 3)
    assert [h.text for h in parse_hosts("a, b,c")] == ["a", "b", "c"]
    for bad in ("", "a:b", "a:0", "a:1:2", "-oProxyCommand=x", "a b", "a@@b"):
        with pytest.raises(TmazeError):
            parse_hosts(bad)
    with pytest.raises(TmazeError, match="listed twice"):
        parse_hosts("a,a")
    with pytest.raises(TmazeError, match="1..256"):
        parse_host("lab1:2222", counts=True)  # a port where a worker count goes


def test_hosts_file(tmp_path):
    path = tmp_path / "hosts.txt"
    path.write_text("# the lab\nlab1:2\n\nalice@lab2:2222:4  # the big one\nlab3\n")
    hosts = read_hosts_file(path)
    assert [(h.text, h.workers) for h in hosts] == [
        ("lab1", 2),
        ("alice@lab2:2222", 4),
        ("lab3", None),
    ]
    path.write_text("lab1\nlab1:x\n")
    with pytest.raises(TmazeError, match=r"hosts.txt:2: .*worker count"):
        read_hosts_file(path)
    path.write_text("# nothing\n")
    with pytest.raises(TmazeError, match="names no host"):
        read_hosts_file(path)


@pytest.mark.slow
def test_spec_hosts_and_bad_options(tmp_path):
    from tmaze.batch import load_spec

    spec = _spec(tmp_path, SMALL_JOBS.replace('output = "results.jsonl"', 'hosts = ["a", "b:22"]'))
    assert [h.text for h in load_spec(spec).hosts] == ["a", "b:22"]
    spec.write_text(SMALL_JOBS.replace('output = "results.jsonl"', 'hosts = "a"'))
    with pytest.raises(TmazeError, match="hosts: must be a non-empty list"):
        load_spec(spec)
    spec = _spec(tmp_path, SMALL_JOBS)
    done = subprocess.run(
        tmaze_command() + ["batch", str(spec), "--remote-python", "python3"],
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    assert done.returncode == 2 and "go with --hosts" in done.stderr
    done = subprocess.run(
        tmaze_command() + ["batch", str(spec), "--hosts", "a:b"],
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    assert done.returncode == 2 and "a port must be" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.slow
def test_the_check_command_as_a_login_shell_runs_it():
    """The command a host's check runs (here, through sh as sshd would): this Python's path where
    it exists, tmaze's version, the cores; a Python that is not there exits 127."""
    from tmaze import __version__
    from tmaze.batch.ssh_checks import _check_command

    done = subprocess.run(["sh", "-c", _check_command(None)], capture_output=True, text=True)
    info = json.loads(done.stdout.splitlines()[-1])
    assert info["python"] == sys.executable and info["tmaze"] == __version__
    assert info["cores"] >= 1 and "error" not in info
    done = subprocess.run(["sh", "-c", _check_command("/nonexistent/python3")], capture_output=True)
    assert done.returncode == 127


def test_status_names_the_hosts(tmp_path):
    """The sweep's progress keeps, per host, its workers, the jobs done and running there; the
    status file carries them and --status shows them, with the host of each running job."""
    from tmaze.batch import ResultsFile, SweepProgress, format_status, load_spec, sweep_status
    from tmaze.core.progress import ProgressLine

    spec = load_spec(_spec(tmp_path, SMALL_JOBS))
    with ResultsFile(spec.output) as results:  # the writer holds the results file's lock
        results.open()
        line = ProgressLine("tmaze batch", quiet=True)
        progress = SweepProgress(line)
        progress.start(len(spec.jobs), spec.output, {"state": "running"})
        progress.set_hosts({"lab1": 1, "lab2": 2})
        first, second, third = spec.jobs[:3]
        for job, host in ((first, "lab1"), (second, "lab2"), (third, "lab2")):
            progress.job_host(job, host)
            progress.job_progress(job, None)
        progress.job_done(first, {"status": "ok", "learning_time_s": 0.1, "solved": True})
        progress.set_hosts({"lab1": 0, "lab2": 2})  # lab1 dropped
        progress.job_progress(second, None)
        status = sweep_status(spec)
        assert status["state"] == "running"
        assert status["hosts"] == [
            {"host": "lab1", "workers": 0, "done": 1, "running": 0},
            {"host": "lab2", "workers": 2, "done": 0, "running": 2},
        ]
        assert {job["host"] for job in status["running"]} == {"lab2"}
        text = format_status(status)
        assert "host lab1: 0 workers, 1 done there, 0 running" in text
        assert "host lab2: 2 workers, 0 done there, 2 running" in text
        assert "so far on lab2" in text
        progress.finish("finished")


# --- against the real sshd ---


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_twenty_jobs_on_two_hosts(lab, tmp_path):
    spec = _spec(tmp_path, SMALL_JOBS)
    code, out, err = lab.run(["batch", spec, "-o", tmp_path / "local.jsonl"], timeout=300)
    assert code == 0, err
    proc = lab.start(["batch", spec, "--hosts", "lab1,lab2"])
    key_seen = []

    def watch():
        # While it runs: the key is on the hosts in a 0600 file, and no command line holds it.
        keys = [f / "key.pem" for f in _key_folders(lab)]
        keys = [k for k in keys if k.exists() and k.stat().st_size]
        if not keys:
            return proc.poll() is not None
        key = keys[0]
        assert key.stat().st_mode & 0o777 == 0o600
        assert key.parent.stat().st_mode & 0o777 == 0o700
        body = [line for line in key.read_text().splitlines() if "-----" not in line]
        for args in _ps_args():
            assert "PRIVATE KEY" not in args
            assert not any(line in args for line in body[:3])
            if "DASK_INTERNAL_INHERIT_CONFIG=" in args:
                value = args.split("DASK_INTERNAL_INHERIT_CONFIG=", 1)[1].split()[0].strip('"')
                decoded = base64.urlsafe_b64decode(value + "==").decode("utf-8", "replace")
                assert "PRIVATE KEY" not in decoded and body[0] not in decoded
        for pid in _descendants_of_sshd(lab):  # nor any environment of the remote side
            try:
                environ = Path(f"/proc/{pid}/environ").read_bytes().decode("utf-8", "replace")
            except OSError:
                continue
            assert "PRIVATE KEY" not in environ and body[0] not in environ
        key_seen.append(key)
        return True

    wait_until(watch, timeout=120, what="the key on the hosts")
    out, err = proc.communicate(timeout=300)
    err = err.decode()
    assert proc.returncode == 0, err
    assert key_seen, "the sweep ended before its key could be checked"
    assert not key_seen[0].parent.exists()  # removed at teardown
    first = next(line for line in err.splitlines() if "to run" in line)
    assert "lab1" in first and "lab2" in first and "scheduler tls://" in first
    got = _records(tmp_path / "results.jsonl")
    ids = [r["job_id"] for r in got]
    assert len(ids) == HOSTS_JOBS and len(set(ids)) == HOSTS_JOBS
    assert {r["status"] for r in got} == {"ok"}
    want = _records(tmp_path / "local.jsonl")
    assert sorted(ids) == sorted(r["job_id"] for r in want)
    assert " on lab1" in err and " on lab2" in err  # the progress lines name the hosts
    assert not _dask_processes(lab)
    _RUNS["twenty"] = (got, want)


_RUNS = {}


@pytest.mark.slow
def test_records_over_ssh_equal_a_local_run():
    if "twenty" not in _RUNS:
        pytest.skip("needs test_twenty_jobs_on_two_hosts's runs")
    got, want = _RUNS["twenty"]
    want = {r["job_id"]: _comparable(r) for r in want}
    assert {r["job_id"]: _comparable(r) for r in got} == want


def _host_processes(name: str) -> set[int]:
    """The remote processes of one host of the sweep: its Dask nanny (whose command line names
    the worker) and the worker process it started."""
    nannies = set()
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                args = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
            except OSError:
                continue
            if b"distributed.cli.dask_spec" in args and f'"name": "{name}"'.encode() in args:
                nannies.add(int(pid))
    out = set(nannies)
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                stat = Path(f"/proc/{pid}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) in nannies:
                out.add(int(pid))
    return out


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_host_killed_mid_sweep_loses_only_its_running_jobs(lab, tmp_path):
    """Detached, with --status showing the hosts; one host's nanny and worker are killed by
    PID mid-sweep, and the other host finishes the sweep with every job recorded once."""
    spec = _spec(tmp_path, SLOW_HOSTS_JOBS)
    results = tmp_path / "results.jsonl"
    code, out, err = lab.run(["batch", spec, "--hosts", "lab1,lab2", "--detach"], timeout=60)
    assert code == 0, err
    pid = int((tmp_path / "results.pid").read_text())

    seen = {}

    def both_busy():
        # one status, read once: a job a second apart can end between two reads
        status = seen["status"] = _status(lab, spec)
        assert status["state"] in ("running", "not started"), status
        hosts = {h["host"]: h for h in status.get("hosts") or []}
        running = {job["host"] for job in status.get("running") or []}
        busy = all(h["running"] for h in hosts.values())
        return set(hosts) == {"lab1", "lab2"} and busy and running == {"lab1", "lab2"}

    wait_until(both_busy, timeout=180, what="a job running on each host")
    status = seen["status"]
    assert [h["workers"] for h in status["hosts"]] == [1, 1]
    assert {job["host"] for job in status["running"]} == {"lab1", "lab2"}
    code, text, _ = lab.run(["batch", spec, "--status"], timeout=60)
    assert "host lab1: 1 worker" in text and "host lab2: 1 worker" in text
    victims = _host_processes("lab2")
    assert len(victims) >= 2, victims  # the nanny and its worker
    folders = _key_folders(lab)
    assert folders
    before = len(recorded(results))
    for victim in victims:
        os.kill(victim, signal.SIGKILL)
    wait_until(lambda: not any(_alive(p) for p in victims), timeout=30, what="the kill")
    wait_until(lambda: not _alive(pid), timeout=300, what="the sweep to finish")
    assert "lab2: its workers are gone" in (tmp_path / "results.log").read_text()
    ids = recorded(results)
    assert len(ids) == 8 and len(set(ids)) == 8 and before < 8
    assert {r["status"] for r in _records(results)} == {"ok"}
    status = _status(lab, spec)
    assert status["state"] == "finished" and status["done"] == 8
    assert not _dask_processes(lab)
    assert not any(f.exists() for f in folders)  # this sweep's TLS folder is gone


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_bad_hosts_are_named_and_left_out(lab, tmp_path):
    """An unknown or a changed host key refuses its host; a remote Python without tmaze leaves
    its host out;
    the sweep runs on the host left, with the scheduler on another host (--scheduler-host)."""
    bare = tmp_path / "bare"
    subprocess.run(
        [getattr(sys, "_base_executable", sys.executable), "-m", "venv", "--without-pip", bare],
        check=True,
    )
    python = tmp_path / "python"
    # One path for every host, as --remote-python gives it: on the `bare` port it is a Python
    # without tmaze, elsewhere this one.
    python.write_text(
        "#!/bin/sh\n"
        'port=$(echo "$SSH_CONNECTION" | cut -d" " -f4)\n'
        f'if [ "$port" = {lab.ports["bare"]} ]; then exec {bare}/bin/python "$@"; fi\n'
        f'exec {sys.executable} "$@"\n'
    )
    python.chmod(0o755)
    spec = _spec(tmp_path, SMALL_JOBS)
    args = ["batch", spec, "--hosts", "lab1,stranger,changed,bare", "--remote-python", python]
    code, out, err = lab.run(args + ["--scheduler-host", "lab2"])
    assert code == 0, err
    lines = err.splitlines()
    first = next(line for line in lines if "to run" in line)
    assert "on lab1 (1 worker" in first and "scheduler tls://127.0.0.1:" in first
    assert "lab2" not in first.split("scheduler")[0]  # the scheduler's host runs no worker
    assert not _dask_processes(lab)
    stranger = [line for line in lines if "stranger" in line]
    assert len(stranger) == 1 and "host key" in stranger[0] and "left out" in stranger[0]
    changed = [line for line in lines if line.startswith("tmaze batch: changed:")]
    assert len(changed) == 1 and "host key" in changed[0] and "left out" in changed[0]
    named = [line for line in lines if line.startswith("tmaze batch: bare:")]
    assert len(named) == 1 and "cannot import tmaze" in named[0], err
    assert len(set(recorded(tmp_path / "results.jsonl"))) == HOSTS_JOBS
    assert "Traceback" not in err
    code, out, err = lab.run(["batch", spec, "--hosts", "stranger", "--retry-failed"])
    assert code == 0 and "0 to run" in err  # nothing to run: no host is even asked
    (tmp_path / "results.jsonl").unlink()
    code, out, err = lab.run(["batch", spec, "--hosts", "stranger,bare", "--remote-python", python])
    assert code == 1 and "no host is left" in err and "Traceback" not in err
    assert not recorded(tmp_path / "results.jsonl")


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_sigint_tears_the_cluster_down_and_leaves_a_resumable_file(lab, tmp_path):
    """The spec's hosts = [...] (no --hosts); SIGINT mid-sweep; resumed here (--workers)."""
    text = SLOW_HOSTS_JOBS.replace("repeats = 8", 'repeats = 8\nhosts = ["lab1", "lab2"]')
    spec = _spec(tmp_path, text)
    results = tmp_path / "results.jsonl"
    proc = lab.start(["batch", spec])
    try:
        wait_until(lambda: len(recorded(results)) >= 2, timeout=180, what="two results")
        remote = _dask_processes(lab)
        assert len(remote) >= 4, remote  # a nanny and a worker on each host
        folders = _key_folders(lab)
        assert folders
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        kill_group(proc)
    err = err.decode()
    assert proc.returncode == 130, err
    assert "stopped by SIGINT" in err
    wait_until(lambda: not any(_alive(p) for p in remote), timeout=30, what="the remote processes")
    assert not _dask_processes(lab)
    assert not any(f.exists() for f in folders)  # this sweep's TLS folder is gone
    first = recorded(results)
    assert 2 <= len(first) < 8 and len(set(first)) == len(first)
    code, out, err = lab.run(["batch", spec, "--workers", "2"], timeout=300)  # here, no hosts
    assert code == 0, err
    assert "worker processes" in err and "Dask" not in err
    ids = recorded(results)
    assert ids[: len(first)] == first and len(ids) == 8 and len(set(ids)) == 8


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize(
    "signum, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)], ids=["SIGTERM", "SIGHUP"]
)
def test_a_signal_while_the_cluster_starts_tears_it_down(lab, tmp_path, signum, code):
    """SIGTERM or SIGHUP while the hosts are checked or the workers start: the sweep stops at
    once with the signal's exit status, and nothing of the cluster stays on the hosts."""
    spec = _spec(tmp_path, SLOW_HOSTS_JOBS)
    proc = lab.start(["batch", spec, "--hosts", "lab1,lab2"])
    try:
        # a Python run over SSH: the hosts are being checked, or the workers started
        wait_until(lambda: _remote_pythons(lab), timeout=60, what="a Python run over SSH")
        folders = _key_folders(lab)  # none yet, or those of the workers starting
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=120)
    finally:
        kill_group(proc)
    assert proc.returncode == code, err.decode()
    wait_until(lambda: not _dask_processes(lab), timeout=30, what="the remote processes to end")
    assert not any(f.exists() for f in folders)  # this sweep's TLS folder is gone
    assert len(recorded(tmp_path / "results.jsonl")) < 8


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_every_host_gone_ends_the_sweep_resumable(lab, tmp_path):
    """Every host's nanny and worker killed mid-sweep: the sweep does not wait forever; it ends
    (exit 1) with one line saying so, and what finished stays recorded for a resume."""
    spec = _spec(tmp_path, SLOW_HOSTS_JOBS)
    results = tmp_path / "results.jsonl"
    proc = lab.start(["batch", spec, "--hosts", "lab1,lab2"])
    try:
        wait_until(lambda: len(recorded(results)) >= 1, timeout=180, what="a first result")
        folders = _key_folders(lab)
        assert folders
        for pid in _dask_processes(lab):
            os.kill(pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=150)
    finally:
        kill_group(proc)
    err = err.decode()
    assert proc.returncode == 1, err
    assert "every host of the sweep is gone" in err and "Traceback" not in err, err
    ids = recorded(results)
    assert 1 <= len(ids) < 8 and len(set(ids)) == len(ids)
    status = _status(lab, spec)
    assert status["state"] == "stopped" and "every host" in (status["reason"] or "")
    assert not _dask_processes(lab)
    assert not any(f.exists() for f in folders), err  # this sweep's TLS folder is gone


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_user_at_host_port_with_the_key_in_an_agent(lab, tmp_path):
    """`root@127.0.0.1:PORT` (no ssh-config entry names it) logs in with the key an ssh-agent
    holds, as `ssh` would; the host key is still checked against known_hosts."""
    if not shutil.which("ssh-agent") or not shutil.which("ssh-add"):
        pytest.skip("ssh-agent is not installed (apt-get install openssh-client)")
    sock = tmp_path / "agent.sock"
    agent = subprocess.Popen(
        ["ssh-agent", "-D", "-a", str(sock)], stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL
    )
    try:
        wait_until(sock.exists, timeout=20, what="the agent's socket")
        env = dict(lab.env, SSH_AUTH_SOCK=str(sock))
        subprocess.run(["ssh-add", "-q", str(lab.folder / "user_key")], env=env, check=True)
        spec = _spec(tmp_path, SMALL_JOBS.replace("repeats = 10", "repeats = 2"))
        host = f"root@127.0.0.1:{lab.ports['good']}"
        saved, lab.env = lab.env, env
        try:
            code, out, err = lab.run(["batch", spec, "--hosts", host])
            assert code == 0, err
            assert f"on {host} (1 worker" in err
            assert len(set(recorded(tmp_path / "results.jsonl"))) == 4
            (tmp_path / "results.jsonl").unlink()
            stranger = f"root@127.0.0.1:{lab.ports['stranger']}"
            code, out, err = lab.run(["batch", spec, "--hosts", stranger])
            assert code == 1 and f"{stranger}: refused: its host key" in err
        finally:
            lab.env = saved
    finally:
        agent.terminate()
        agent.wait(timeout=10)
    assert not _dask_processes(lab)
