"""`tmaze batch --hosts`: a Dask cluster over SSH for one sweep, started here and torn down after.

Dask's own SSH deployment (distributed.deploy.ssh, on asyncssh) starts one worker process per
host, or N: each is a Dask nanny in an SSH session of its own, with Taichi threads from the host's
cores. The scheduler runs in this process (or over SSH on `--scheduler-host`). The jobs go through
the sweep's Dask executor, and the results come back here into the usual results file.

SSH is the user's: host names, `user@host:port` and `~/.ssh/config` aliases, keys and the agent,
all through asyncssh's own reading of the OpenSSH config. Host keys are checked against
known_hosts, and an unknown or changed key refuses the host. Before any job, each host is checked:
it answers, its Python imports tmaze and Dask, and its tmaze is this one's version. A host that
fails is named in one line and left out; with none left the sweep stops.

The traffic is TLS, with a certificate made for this sweep (Security.temporary()). Its key goes to
each host through the SSH connection's stdin into a folder of the login directory that only the
user can read (0700 folder, 0600 files), removed at teardown. The Dask config that Dask's SSH
deployment passes on the remote command line (DASK_INTERNAL_INHERIT_CONFIG) holds only the file
names, so `ps` on a host never shows key material.

Teardown (end of the sweep, Ctrl-C, SIGTERM, SIGHUP): the workers and the scheduler are closed,
then the key folders are removed. Each remote process also ends by itself when its SSH session
ends (tmaze.batch.on_host), so a sweep killed outright leaves nothing running on the hosts.
"""

import asyncio
import contextlib
import json
import logging
import secrets
import shlex
import sys
import threading
import time
import warnings
from dataclasses import dataclass, field

from tmaze.batch.hosts import Host
from tmaze.errors import EnvironmentFailure, TmazeError

CONNECT_TIMEOUT_S = 20.0
CHECK_TIMEOUT_S = 60.0
"""A host's check (connect, log in, import tmaze there) taking longer than this fails it."""
START_TIMEOUT_S = 180.0
"""The workers have this long to start and reach the scheduler."""
TEARDOWN_TIMEOUT_S = 30.0
KEY_FOLDER_PREFIX = ".tmaze-tls-"
COUNT_EVERY_S = 2.0
"""How often the workers connected on each host are counted again for --status."""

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


@dataclass
class Plan:
    """Where a sweep runs over SSH: the hosts, and how to reach them."""

    hosts: list
    """Host objects (tmaze.batch.hosts)."""
    remote_python: str | None = None
    """The interpreter on the hosts (None: this one's path where it exists there, else python3)."""
    scheduler_host: Host | None = None
    """Run the scheduler there over SSH (None: in this process)."""


def require_asyncssh() -> None:
    """Refuse --hosts at once when Dask or asyncssh is missing."""
    try:
        import distributed  # noqa: F401  (only whether it imports)

        _asyncssh()
    except ImportError:
        raise TmazeError("--hosts needs Dask and asyncssh: pip install 'tmaze[cluster]'") from None


def _asyncssh():
    with warnings.catch_warnings():  # cryptography's deprecation notes about DSA, at import
        warnings.simplefilter("ignore")
        import asyncssh
    return asyncssh


async def _all(coros) -> list:
    return await asyncio.gather(*coros)


class _Loop:
    """An asyncio loop in a thread of its own: the SSH connections, the scheduler and the
    cluster live there while the sweep's main thread runs the jobs."""

    def __init__(self):
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()

    def run(self, coro, timeout: float):
        future = asyncio.run_coroutine_threadsafe(coro, self.loop)
        try:
            return future.result(timeout)
        except TimeoutError:
            future.cancel()
            raise

    def close(self) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(timeout=10)


@dataclass
class _Checked:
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


async def _check(host: Host, remote_python: str | None, version: str) -> _Checked:
    asyncssh = _asyncssh()
    checked = _Checked(host)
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
    except (OSError, TimeoutError, asyncssh.Error) as e:
        checked.problem = f"cannot connect: {str(e) or type(e).__name__}"
        return checked
    try:
        result = await asyncio.wait_for(
            checked.connection.run(_check_command(remote_python)), CHECK_TIMEOUT_S
        )
    except (OSError, TimeoutError, asyncssh.Error) as e:
        checked.problem = f"the check did not run: {str(e) or type(e).__name__}"
        return checked
    python = remote_python or "python3"
    if result.exit_status == 127:
        checked.problem = f"no {python} there (give --remote-python PATH)"
        return checked
    try:
        info = json.loads((result.stdout or "").strip().splitlines()[-1])
    except (ValueError, IndexError):
        tail = " ".join((result.stderr or result.stdout or "").split())[-200:]
        checked.problem = f"{python} did not run the check: {tail or 'no output'}"
        return checked
    checked.python = info.get("python") or python
    checked.cores = max(1, int(info.get("cores") or 1))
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


async def _place_keys(checked: _Checked, folder: str, files: dict) -> None:
    """The TLS files into `folder` of the login directory, readable by the user only. The
    contents travel on the SSH channel's stdin, never on a command line."""
    q = shlex.quote(folder)
    await checked.connection.run(f"umask 077 && mkdir -p -m 700 {q}", check=True)
    for name, text in files.items():
        await checked.connection.run(
            f"umask 077 && cat > {q}/{shlex.quote(name)}", input=text, check=True
        )


async def _remove_keys(checked: _Checked, folder: str) -> str | None:
    """Remove the key folder; a line naming the host when that fails."""
    asyncssh = _asyncssh()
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


def _tls_config(folder: str) -> dict:
    """Dask config naming the TLS files (relative to the remote login directory)."""
    cert, key = f"{folder}/cert.pem", f"{folder}/key.pem"
    config = {"distributed.comm.require-encryption": True, "distributed.comm.tls.ca-file": cert}
    for role in ("scheduler", "worker", "client"):
        config[f"distributed.comm.tls.{role}.cert"] = cert
        config[f"distributed.comm.tls.{role}.key"] = key
    return config


def worker_host(name) -> str:
    """The host label of a worker named `label` or `label#k`."""
    return str(name).split("#", 1)[0]


@dataclass
class Cluster:
    """A running cluster: where its scheduler listens, the credentials to reach it, its hosts."""

    address: str
    security: object
    workers: dict = field(default_factory=dict)
    """host label -> worker processes started there."""
    threads: dict = field(default_factory=dict)
    """host label -> Taichi threads of each of its workers."""
    spec_cluster: object = None
    loop: object = None

    def where(self) -> str:
        hosts = ", ".join(
            f"{h} ({n} worker{'s' if n > 1 else ''} x {self.threads[h]} threads)"
            for h, n in self.workers.items()
        )
        return f"Dask over SSH on {hosts}; scheduler {self.address}"

    def executor(self, stop, run_job, progress):
        """(where, execute) as the sweep's other executors: the jobs through run_dask, each
        running job's host told to `progress` (a SweepProgress)."""
        from tmaze.batch import executors

        progress.set_hosts(self.workers)
        counted = [time.monotonic()]

        def on_worker(job, name):
            progress.job_host(job, worker_host(name))
            if time.monotonic() - counted[0] >= COUNT_EVERY_S:
                counted[0] = time.monotonic()
                progress.set_hosts(self.live_workers())

        return self.where(), lambda jobs: executors.run_dask(
            jobs,
            stop,
            self.address,
            run_job=run_job,
            on_progress=progress.job_progress,
            security=self.security,
            on_worker=on_worker,
        )

    def live_workers(self) -> dict:
        """host label -> workers connected to the scheduler now."""
        info = getattr(self.spec_cluster, "scheduler_info", None) or {}
        counts = dict.fromkeys(self.workers, 0)
        for worker in (info.get("workers") or {}).values():
            host = worker_host(worker.get("name"))
            if host in counts:
                counts[host] += 1
        return counts


async def _start(usable, ok, plan: Plan, folder: str, security):
    from distributed import Scheduler, SpecCluster
    from distributed.deploy import ssh

    import tmaze.batch.on_host as on_host

    wrapper = f" -m {on_host.__name__}"
    workers, counts, threads = {}, {}, {}
    for checked in usable:
        n = checked.host.workers or 1
        counts[checked.host.text] = n
        threads[checked.host.text] = max(1, checked.cores // n)
        for k in range(1, n + 1):
            name = checked.host.text if n == 1 else f"{checked.host.text}#{k}"
            workers[name] = {
                "cls": ssh.Worker,
                "options": {
                    "address": checked.host.name,
                    "connect_options": dict(
                        checked.host.connect_options(), connect_timeout=CONNECT_TIMEOUT_S
                    ),
                    "kwargs": {
                        "name": name,
                        "nthreads": threads[checked.host.text],
                        "death_timeout": 60,
                    },
                    "remote_python": shlex.quote(checked.python) + wrapper,
                },
            }
    if plan.scheduler_host is None:
        bind = usable[0].connection.get_extra_info("sockname")[0]
        scheduler = {
            "cls": Scheduler,
            "options": {
                "host": bind,
                "port": 0,
                "protocol": "tls",
                "security": security,
                "dashboard": False,
                "dashboard_address": "127.0.0.1:0",  # Dask's HTTP routes: this machine only
            },
        }
    else:
        host = plan.scheduler_host
        there = next(c for c in ok if c.host.text == host.text)
        python = there.python
        scheduler = {
            "cls": ssh.Scheduler,
            "options": {
                "address": host.name,
                "connect_options": dict(host.connect_options(), connect_timeout=CONNECT_TIMEOUT_S),
                "kwargs": {
                    "host": there.connection.get_extra_info("peername")[0],  # as SSH reached it
                    "port": 0,
                    "protocol": "tls",
                    "dashboard": False,
                    "dashboard_address": "127.0.0.1:0",
                },
                "remote_python": shlex.quote(python) + wrapper,
            },
        }
    import dask

    with dask.config.set(_tls_config(folder)):
        cluster = SpecCluster(
            workers=workers,
            scheduler=scheduler,
            security=security,
            asynchronous=True,
            name="tmaze-sweep",
        )
        try:
            await cluster
        except BaseException:
            with contextlib.suppress(Exception):
                await cluster.close(timeout=TEARDOWN_TIMEOUT_S / 2)
            raise
    for w in cluster.workers.values():  # nobody reads a worker's log: drain it (a full SSH
        for stream in (w.proc.stdout, w.proc.stderr):  # window would stall the worker)
            asyncio.ensure_future(_drain(stream))
    return cluster, counts, threads


async def _drain(stream) -> None:
    with contextlib.suppress(Exception):
        while await stream.read(65536):
            pass


@contextlib.contextmanager
def start(plan: Plan, say):
    """Check the hosts, start the cluster, yield a Cluster; tear it all down on the way out.

    `say(line)` hears each host left out and each teardown problem."""
    from distributed.security import Security

    from tmaze import __version__

    require_asyncssh()
    quiet = logging.getLogger("distributed")  # its INFO lines would drown the sweep's progress
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    loop = _Loop()
    hosts = list(plan.hosts)
    if plan.scheduler_host and plan.scheduler_host.text not in {h.text for h in hosts}:
        hosts.append(plan.scheduler_host)
    checked = []
    folder = KEY_FOLDER_PREFIX + secrets.token_hex(8)
    placed = []
    cluster = None
    try:
        checked = loop.run(
            _all([_check(h, plan.remote_python, __version__) for h in hosts]),
            CHECK_TIMEOUT_S * 2,
        )
        for c in checked:
            if c.problem:
                say(f"{c.host.text}: {c.problem}; left out of this sweep")
        ok = [c for c in checked if not c.problem]
        if plan.scheduler_host and plan.scheduler_host.text not in {c.host.text for c in ok}:
            raise EnvironmentFailure(
                f"--scheduler-host {plan.scheduler_host.text} failed its check; nothing ran"
            )
        names = {h.text for h in plan.hosts}
        usable = [c for c in ok if c.host.text in names]
        if not usable:
            raise EnvironmentFailure("no host is left to run the sweep; nothing ran")
        security = Security.temporary()
        files = {"cert.pem": security.tls_ca_file, "key.pem": security.tls_worker_key}
        placed = ok
        loop.run(_all([_place_keys(c, folder, files) for c in ok]), CHECK_TIMEOUT_S)
        try:
            spec_cluster, counts, threads = loop.run(
                _start(usable, ok, plan, folder, security), START_TIMEOUT_S
            )
        except (TimeoutError, OSError, Exception) as e:
            raise EnvironmentFailure(
                f"the Dask cluster over SSH did not start: {str(e) or type(e).__name__}"
            ) from None
        cluster = Cluster(
            address=spec_cluster.scheduler_address,
            security=security,
            workers=counts,
            threads=threads,
            spec_cluster=spec_cluster,
            loop=loop,
        )
        yield cluster
    finally:
        _teardown(loop, cluster, checked, placed, folder, say)
        quiet.setLevel(level)


def _teardown(loop, cluster, checked, placed, folder, say) -> None:
    async def close():
        if cluster is not None:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(cluster.spec_cluster.close(), TEARDOWN_TIMEOUT_S)
        problems = await asyncio.gather(*(_remove_keys(c, folder) for c in placed))
        for c in checked:
            if c.connection is not None:
                c.connection.close()
        return [p for p in problems if p]

    try:
        for line in loop.run(close(), TEARDOWN_TIMEOUT_S * 2):
            say(line)
    except Exception as e:
        say(f"teardown of the Dask cluster over SSH: {str(e) or type(e).__name__}")
    finally:
        loop.close()
