"""The SSH side of `tmaze batch --hosts`, before and after Dask: check each host, give it the
sweep's TLS files, take them away again.

A check connects as `ssh HOST` would (asyncssh reads ~/.ssh/config, the keys and the agent, and
checks the host key against known_hosts: an unknown or changed key refuses the host), then runs
the remote Python once: it must import tmaze and Dask, at this tmaze's version. The TLS files
travel on the SSH channel's stdin, into a folder of the login directory that only the user can
read, and never appear on a command line.
"""

import asyncio
import json
import shlex
import sys
import warnings
from dataclasses import dataclass

from tmaze.batch.hosts import Host

CONNECT_TIMEOUT_S = 20.0
CHECK_TIMEOUT_S = 60.0
"""A host's check (connect, log in, import tmaze there) taking longer than this fails it."""

_CHECK_SCRIPT = """\
import json, os, sys
out = {"python": sys.executable}
try:
    out["cores"] = len(os.sched_getaffinity(0))
except Exception:
    out["cores"] = os.cpu_count() or 1
try:
    import tmaze
    out["tmaze"] = tmaze.__version__
    import distributed
    out["distributed"] = distributed.__version__
except Exception as e:
    out["error"] = f"{type(e).__name__}: {e}"
print(json.dumps(out))
"""


def asyncssh_module():
    with warnings.catch_warnings():  # cryptography's deprecation notes about DSA, at import
        warnings.simplefilter("ignore")
        import asyncssh
    return asyncssh


@dataclass
class Checked:
    host: Host
    connection: object = None
    python: str | None = None
    cores: int = 1
    problem: str | None = None


def _check_command(remote_python: str | None) -> str:
    script = shlex.quote(_CHECK_SCRIPT)
    if remote_python:
        return f"{shlex.quote(remote_python)} -c {script}"
    here = shlex.quote(sys.executable)
    inner = f"if [ -x {here} ]; then exec {here} -c {script}; else exec python3 -c {script}; fi"
    return f"sh -c {shlex.quote(inner)}"


async def check(host: Host, remote_python: str | None, version: str) -> Checked:
    """Connect to `host` and run its Python once; the Checked says what is wrong, if anything
    (its connection stays open for the key files and the teardown)."""
    asyncssh = asyncssh_module()
    checked = Checked(host)
    try:
        checked.connection = await asyncio.wait_for(
            asyncssh.connect(
                host.name, connect_timeout=CONNECT_TIMEOUT_S, **host.connect_options()
            ),
            CHECK_TIMEOUT_S,
        )
    except asyncssh.HostKeyNotVerifiable:
        checked.problem = (
            "refused: its host key is not in known_hosts, or differs from the one there "
            f"(check it with `ssh {host.text}` first)"
        )
        return checked
    except asyncssh.PermissionDenied:
        checked.problem = "ssh login refused (no key or agent identity was accepted)"
        return checked
    except Exception as e:  # OSError, TimeoutError, asyncssh.Error, a key that does not load
        checked.problem = f"cannot connect: {str(e) or type(e).__name__}"
        return checked
    try:
        result = await asyncio.wait_for(
            checked.connection.run(_check_command(remote_python)), CHECK_TIMEOUT_S
        )
    except Exception as e:  # OSError, TimeoutError, asyncssh.Error
        checked.problem = f"the check did not run: {str(e) or type(e).__name__}"
        return checked
    python = remote_python or "python3"
    if result.exit_status == 127:
        checked.problem = f"no {python} there (give --remote-python PATH)"
        return checked
    try:
        info = json.loads((result.stdout or "").strip().splitlines()[-1])
        cores = int(info.get("cores") or 1)
        if not isinstance(info.get("python"), str):
            raise TypeError("no python in the check's answer")
    except (ValueError, IndexError, TypeError, AttributeError):
        tail = " ".join((result.stderr or result.stdout or "").split())[-200:]
        checked.problem = f"{python} did not run the check: {tail or 'no output'}"
        return checked
    checked.python = info["python"]
    checked.cores = max(1, cores)
    if info.get("error"):
        checked.problem = (
            f"{checked.python} cannot import tmaze and Dask ({info['error']}); install "
            "tmaze[cluster] there or give --remote-python PATH"
        )
    elif info.get("tmaze") != version:
        checked.problem = (
            f"tmaze {info.get('tmaze')} there, {version} here (the same version runs the same jobs)"
        )
    return checked


async def place_keys(checked: Checked, folder: str, files: dict) -> None:
    """The TLS files into `folder` of the login directory, readable by the user only. The
    contents travel on the SSH channel's stdin, never on a command line. A host where that
    fails gets its `problem`."""
    q = shlex.quote(folder)
    commands = [(f"umask 077 && mkdir -p -m 700 {q} && test -O {q}", None)]
    commands += [(f"umask 077 && cat > {q}/{shlex.quote(n)}", text) for n, text in files.items()]
    try:
        for command, text in commands:
            result = await asyncio.wait_for(
                checked.connection.run(command, input=text), CHECK_TIMEOUT_S
            )
            if result.exit_status != 0:
                why = " ".join((result.stderr or "").split())[-200:] or f"exit {result.exit_status}"
                checked.problem = f"cannot write the sweep's TLS files into ~/{folder}: {why}"
                return
    except Exception as e:
        checked.problem = f"cannot write the sweep's TLS files: {str(e) or type(e).__name__}"


async def remove_keys(checked: Checked, folder: str) -> str | None:
    """Remove the key folder; a line naming the host when that fails."""
    asyncssh = asyncssh_module()
    command = f"rm -rf -- {shlex.quote(folder)}"
    try:
        await asyncio.wait_for(checked.connection.run(command, check=True), 10)
        return None
    except Exception:
        pass
    try:  # the connection dropped (the host went away for a while): one new one
        async with await asyncio.wait_for(
            asyncssh.connect(checked.host.name, **checked.host.connect_options()), 15
        ) as connection:
            await asyncio.wait_for(connection.run(command, check=True), 10)
        return None
    except Exception as e:
        return (
            f"{checked.host.text}: could not remove {folder} there "
            f"({str(e) or type(e).__name__}); remove it by hand"
        )
