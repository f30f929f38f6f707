"""The README's SSH recipe end to end against a real sshd on 127.0.0.1 (and the detach
recipe): detach returns at once, the sweep survives a dropped connection, status reads it while it
runs, a stopped sweep resumes, report reads the results.

sshd runs as root from a temporary folder (its own host key, a user key, a config on a free
port). Where it cannot (no sshd or ssh installed, not root) the test is skipped with the reason.
"""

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
from test_batch_cli import JOBS, SLOW_JOBS, make_spec, recorded

SSHD = shutil.which("sshd") or "/usr/sbin/sshd"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _tmaze() -> str:
    script = Path(sys.executable).parent / "tmaze"
    if not script.exists():
        pytest.skip("no tmaze console script beside this Python (not an installed environment)")
    return str(script)


@pytest.fixture(scope="module")
def ssh(tmp_path_factory):
    """ssh(command, *options) -> CompletedProcess, or Popen with popen=True: runs `command` as
    root on 127.0.0.1 through a real sshd started here."""
    if not os.path.exists(SSHD) or not shutil.which("ssh") or not shutil.which("ssh-keygen"):
        pytest.skip(
            "openssh-server / openssh-client are not installed (apt-get install openssh-server)"
        )
    if os.geteuid() != 0:
        pytest.skip("sshd needs root here (it switches to the logged-in user)")
    folder = tmp_path_factory.mktemp("sshd")
    for name in ("host_key", "user_key"):
        subprocess.run(
            ["ssh-keygen", "-q", "-t", "ed25519", "-N", "", "-f", str(folder / name)],
            check=True,
            stdin=subprocess.DEVNULL,
        )
    shutil.copy(folder / "user_key.pub", folder / "authorized_keys")
    os.chmod(folder / "authorized_keys", 0o600)
    os.makedirs("/run/sshd", exist_ok=True)  # sshd's privilege separation folder
    port = _free_port()
    config = folder / "sshd_config"
    config.write_text(
        f"HostKey {folder}/host_key\nAuthorizedKeysFile {folder}/authorized_keys\n"
        f"PidFile {folder}/sshd.pid\n"
    )
    options = [
        "ListenAddress=127.0.0.1",
        f"Port={port}",
        "PermitRootLogin=yes",
        "PasswordAuthentication=no",
        "KbdInteractiveAuthentication=no",
        "UsePAM=no",
        "StrictModes=no",
        "PubkeyAuthentication=yes",
    ]
    log = open(folder / "sshd.log", "wb")
    daemon = subprocess.Popen(
        [SSHD, "-D", "-e", "-f", str(config)] + [x for o in options for x in ("-o", o)],
        stdin=subprocess.DEVNULL,
        stdout=log,
        stderr=log,
    )
    base = [
        "ssh",
        "-F",
        "/dev/null",
        "-i",
        str(folder / "user_key"),
        "-p",
        str(port),
        "-o",
        "BatchMode=yes",
        "-o",
        "StrictHostKeyChecking=no",
        "-o",
        f"UserKnownHostsFile={folder}/known_hosts",
        "-o",
        "ConnectTimeout=10",
        "-o",
        "LogLevel=ERROR",
    ]

    def run(command, *extra, popen=False, timeout=120):
        argv = base + list(extra) + ["root@127.0.0.1", command]
        if popen:
            return subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        return subprocess.run(
            argv, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=timeout
        )

    try:
        deadline = time.monotonic() + 20
        while True:
            if daemon.poll() is not None:
                pytest.skip(f"sshd could not run: {(folder / 'sshd.log').read_text()[-300:]}")
            if run("true", timeout=20).returncode == 0:
                break
            if time.monotonic() > deadline:
                pytest.skip(f"sshd did not accept us: {(folder / 'sshd.log').read_text()[-300:]}")
            time.sleep(0.2)
        yield run
    finally:
        daemon.terminate()
        daemon.wait(timeout=10)
        log.close()


def _status(ssh, folder, tmaze) -> dict:
    done = ssh(f"cd {folder} && {tmaze} batch sweep.toml --status --json")
    assert done.returncode == 0, done.stdout + done.stderr
    return json.loads(done.stdout)


def _wait(predicate, timeout=90, what="condition"):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.2)


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_the_readme_ssh_recipe_end_to_end(tmp_path, ssh):
    tmaze = _tmaze()
    spec = make_spec(tmp_path, SLOW_JOBS.replace("time_limit_s = 0.3", "time_limit_s = 3.0"))
    results = tmp_path / "results.jsonl"
    pidfile = tmp_path / "results.pid"

    # 1. Detach: the ssh command returns at once (A), long before the sweep ends.
    t0 = time.monotonic()
    started = ssh(f"cd {tmp_path} && {tmaze} batch {spec.name} --detach", timeout=60)
    took = time.monotonic() - t0
    assert started.returncode == 0, started.stdout + started.stderr
    assert "started pid" in started.stderr and took < 20
    pid = int(pidfile.read_text())
    assert len(recorded(results)) < JOBS  # still running when ssh is back
    os.kill(pid, 0)

    # 2. Status over ssh while it runs: the writer's pid, host and running job.
    _wait(lambda: _status(ssh, tmp_path, tmaze)["running"], what="a running job in --status")
    status = _status(ssh, tmp_path, tmaze)
    assert status["state"] == "running" and status["pid"] == pid
    assert status["host"] == socket.gethostname() and status["jobs"] == JOBS

    # 3. Stop it (as a reboot or `kill` would) after some jobs; then a dropped connection must not
    # stop a detached sweep: start it again in an ssh -tt session and kill that session.
    _wait(lambda: len(recorded(results)) >= 1, what="a first result")
    os.kill(pid, signal.SIGTERM)
    _wait(lambda: _status(ssh, tmp_path, tmaze)["state"] != "running", what="the stop")
    first = recorded(results)
    assert 1 <= len(first) < JOBS
    session = ssh(
        f"cd {tmp_path} && {tmaze} batch {spec.name} --detach && sleep 120", "-tt", popen=True
    )
    _wait(lambda: pidfile.exists() and int(pidfile.read_text()) != pid, what="a new pidfile")
    os.killpg(session.pid, signal.SIGKILL)  # the connection drops
    session.wait(timeout=30)
    session.stdout.close()
    _wait(
        lambda: _status(ssh, tmp_path, tmaze)["state"] == "finished",
        timeout=240,
        what="the resumed sweep to finish after the drop",
    )

    # 4. Everything recorded once, and the report over ssh.
    got = recorded(results)
    assert sorted(got) == sorted(set(got)) and len(got) == JOBS
    assert got[: len(first)] == first  # resumed, not started again
    status = _status(ssh, tmp_path, tmaze)
    assert (status["done"], status["failed"], status["todo"]) == (JOBS, 0, 0)
    report = ssh(f"cd {tmp_path} && {tmaze} report results.jsonl --no-plot")
    assert report.returncode == 0 and "learning time" in report.stdout
    assert "\x1b" not in report.stdout  # no escape codes without a terminal
    assert "jobs run" in (tmp_path / "results.log").read_text()
