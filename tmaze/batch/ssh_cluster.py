"""`tmaze batch --hosts`: a Dask cluster over SSH for one sweep, started here and torn down after.

Dask's own SSH deployment (distributed.deploy.ssh, on asyncssh) starts one worker process per
host, or N: each is a Dask nanny in an SSH session of its own, with Taichi threads from the host's
cores. The scheduler runs in this process (or over SSH on `--scheduler-host`). The jobs go through
the sweep's Dask executor, and the results come back here into the usual results file.

First each host is checked (tmaze.batch.ssh_checks: SSH as the user has it, known_hosts, tmaze
importable at this version); a host that fails is named in one line and left out, and with none
left the sweep stops.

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
import logging
import secrets
import shlex
import threading
import time
from dataclasses import dataclass, field

from tmaze.batch.hosts import Host
from tmaze.batch.ssh_checks import (
    CHECK_TIMEOUT_S,
    CONNECT_TIMEOUT_S,
    asyncssh_module,
    check,
    place_keys,
    remove_keys,
)
from tmaze.core.errors import EnvironmentFailure, TmazeError
from tmaze.core.printable import one_line

START_TIMEOUT_S = 180.0
"""The workers have this long to start and reach the scheduler."""
TEARDOWN_TIMEOUT_S = 30.0
KEY_FOLDER_PREFIX = ".tmaze-tls-"
JOB_RESOURCE = "tmaze-job"
"""A Dask resource each worker has one of and each job takes: one job at a time per worker
process (one Taichi runtime), however many threads it has."""
ALL_GONE_S = 30.0
"""With no worker left on any host for this long, the sweep ends (its jobs left stay to do)."""
COUNT_EVERY_S = 2.0
"""How often the workers connected on each host are counted again for --status."""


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

        asyncssh_module()
    except ImportError:
        raise TmazeError("--hosts needs Dask and asyncssh: pip install 'tmaze[cluster]'") from None


async def _all(coros) -> list:
    return await asyncio.gather(*coros)


class _Stopped(BaseException):
    """The sweep was asked to stop while the cluster was being started."""


class _Loop:
    """An asyncio loop in a thread of its own: the SSH connections, the scheduler and the
    cluster live there while the sweep's main thread runs the jobs."""

    def __init__(self):
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()

    def run(self, coro, timeout: float, stop=None):
        """The coroutine's result; TimeoutError after `timeout`, _Stopped once `stop` is set."""
        future = asyncio.run_coroutine_threadsafe(coro, self.loop)
        deadline = time.monotonic() + timeout
        while True:
            try:
                return future.result(0.2)
            except TimeoutError:
                if stop is not None and stop.is_set():
                    future.cancel()
                    raise _Stopped() from None
                if time.monotonic() > deadline:
                    future.cancel()
                    raise

    def close(self) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(timeout=10)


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

        watch = _HostWatch(self, progress)
        return self.where(), lambda jobs: executors.run_dask(
            jobs,
            stop,
            self.address,
            run_job=run_job,
            on_progress=watch.on_progress,
            security=self.security,
            on_worker=watch.on_worker,
            resources={JOB_RESOURCE: 1},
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


class _HostWatch:
    """While the jobs run: the host of each job for the progress, the workers each host has
    (a host whose workers are gone is named once), and an end when every host is gone."""

    def __init__(self, cluster: Cluster, progress):
        self.cluster, self.progress = cluster, progress
        self.counts = dict(cluster.workers)
        self.counted = time.monotonic()
        self.gone_since = None
        progress.set_hosts(self.counts)

    def on_worker(self, job, name) -> None:
        self.progress.job_host(job, worker_host(name))

    def on_progress(self, job, fraction) -> None:
        self.progress.job_progress(job, fraction)
        now = time.monotonic()
        if now - self.counted < COUNT_EVERY_S:
            return
        self.counted = now
        counts = self.cluster.live_workers()
        for host, count in counts.items():
            if count == 0 < self.counts.get(host, 0):
                self.progress.message(
                    f"{host}: its workers are gone; the jobs it was running run again on the "
                    "other hosts",
                    always=True,
                )
        self.counts = counts
        self.progress.set_hosts(counts)
        if any(counts.values()):
            self.gone_since = None
        elif self.gone_since is None:
            self.gone_since = now
        elif now - self.gone_since > ALL_GONE_S:
            raise EnvironmentFailure(
                f"every host of the sweep is gone (no worker for {ALL_GONE_S:g} s); the jobs "
                "left stay to do: run the same command again to resume"
            )


def _scheduler_spec(usable, ok, plan: Plan, security, wrapper: str) -> dict:
    """The scheduler for SpecCluster: here, listening on the address the first host's SSH
    connection left from (so the hosts can reach it), or over SSH on --scheduler-host."""
    from distributed import Scheduler
    from distributed.deploy import ssh

    options = {"port": 0, "protocol": "tls", "dashboard": False}
    options["dashboard_address"] = "127.0.0.1:0"  # Dask's HTTP routes: that machine only
    if plan.scheduler_host is None:
        bind = usable[0].connection.get_extra_info("sockname")[0]
        return {"cls": Scheduler, "options": dict(options, host=bind, security=security)}
    host = plan.scheduler_host
    there = next(c for c in ok if c.host.text == host.text)
    return {
        "cls": ssh.Scheduler,
        "options": {
            "address": host.name,
            "connect_options": dict(host.connect_options(), connect_timeout=CONNECT_TIMEOUT_S),
            # its TLS files come from the Dask config; it listens where SSH reached it
            "kwargs": dict(options, host=there.connection.get_extra_info("peername")[0]),
            "remote_python": shlex.quote(there.python) + wrapper,
        },
    }


async def _start(usable, ok, plan: Plan, folder: str, security):
    from distributed import SpecCluster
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
                        "resources": {JOB_RESOURCE: 1},
                        "death_timeout": 60,
                    },
                    "remote_python": shlex.quote(checked.python) + wrapper,
                },
            }
    scheduler = _scheduler_spec(usable, ok, plan, security, wrapper)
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
    # nobody reads the remote processes' logs: drain them (a full SSH window would stall them)
    for process in [*cluster.workers.values(), cluster.scheduler]:
        if isinstance(process, ssh.Process) and process.proc is not None:
            for stream in (process.proc.stdout, process.proc.stderr):
                asyncio.ensure_future(_drain(stream))
    return cluster, counts, threads


async def _drain(stream) -> None:
    with contextlib.suppress(Exception):
        while await stream.read(65536):
            pass


@dataclass
class _Started:
    """What start() has brought up so far, for the teardown."""

    checked: list = field(default_factory=list)
    """ssh_checks.Checked of every host (their SSH connections stay open until the teardown)."""
    placed: list = field(default_factory=list)
    """The hosts given the key folder."""
    cluster: Cluster | None = None


@contextlib.contextmanager
def start(plan: Plan, say, stop=None):
    """Check the hosts, start the cluster, yield a Cluster; tear it all down on the way out.

    `say(line)` hears each host left out and each teardown problem. A `stop` set while the
    cluster starts yields None at once (and tears down what had started)."""
    require_asyncssh()
    quiet = logging.getLogger("distributed")  # its INFO lines would drown the sweep's progress
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    logging.getLogger("asyncio").addFilter(_dropped_dask_task)
    loop = _Loop()
    folder = KEY_FOLDER_PREFIX + secrets.token_hex(8)
    started = _Started()
    try:
        try:
            _bring_up(loop, plan, folder, say, stop, started)
        except _Stopped:
            started.cluster = None
        yield started.cluster
    finally:
        _teardown(loop, started, folder, say)
        quiet.setLevel(level)


def _dropped_dask_task(record: logging.LogRecord) -> bool:
    """False for asyncio's report of a Dask task whose exception nobody read: when every worker
    is gone, the client's gather tasks end in AllExit after the sweep has said so in one line, and
    asyncio would print their traceback when they are collected, even after teardown."""
    return not record.getMessage().startswith("Task exception was never retrieved")


def _keep(checked: list, plan: Plan, say) -> tuple[list, list]:
    """(the hosts without a problem, those of them that run workers); each host with a problem
    named in one line. EnvironmentFailure when no worker host, or not the scheduler's, is left."""
    for c in checked:
        if c.problem:
            say(f"{c.host.text}: {one_line(c.problem)}; left out of this sweep")
    ok = [c for c in checked if not c.problem]
    if plan.scheduler_host and plan.scheduler_host.text not in {c.host.text for c in ok}:
        raise EnvironmentFailure(
            f"--scheduler-host {plan.scheduler_host.text} failed its check; nothing ran"
        )
    names = {h.text for h in plan.hosts}
    usable = [c for c in ok if c.host.text in names]
    if not usable:
        raise EnvironmentFailure("no host is left to run the sweep; nothing ran")
    return ok, usable


def _bring_up(loop, plan: Plan, folder: str, say, stop, started: _Started) -> None:
    from distributed.security import Security

    from tmaze import __version__

    hosts = list(plan.hosts)
    if plan.scheduler_host and plan.scheduler_host.text not in {h.text for h in hosts}:
        hosts.append(plan.scheduler_host)
    started.checked = loop.run(
        _all([check(h, plan.remote_python, __version__) for h in hosts]),
        CHECK_TIMEOUT_S * 2,
        stop,
    )
    ok, usable = _keep(started.checked, plan, say)
    security = Security.temporary()
    files = {"cert.pem": security.tls_ca_file, "key.pem": security.tls_worker_key}
    started.placed = ok
    loop.run(_all([place_keys(c, folder, files) for c in ok]), CHECK_TIMEOUT_S * 2, stop)
    ok, usable = _keep(ok, plan, say)
    try:
        spec_cluster, counts, threads = loop.run(
            _start(usable, ok, plan, folder, security), START_TIMEOUT_S, stop
        )
    except (TimeoutError, OSError, Exception) as e:
        raise EnvironmentFailure(
            f"the Dask cluster over SSH did not start: {one_line(str(e) or type(e).__name__)}"
        ) from None
    started.cluster = Cluster(
        address=spec_cluster.scheduler_address,
        security=security,
        workers=counts,
        threads=threads,
        spec_cluster=spec_cluster,
        loop=loop,
    )


def _teardown(loop, started: _Started, folder: str, say) -> None:
    async def close():
        if started.cluster is not None:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(started.cluster.spec_cluster.close(), TEARDOWN_TIMEOUT_S)
        problems = await asyncio.gather(*(remove_keys(c, folder) for c in started.placed))
        for c in started.checked:
            if c.connection is not None:
                c.connection.close()
        return [p for p in problems if p]

    try:
        for line in loop.run(close(), TEARDOWN_TIMEOUT_S * 2):
            say(one_line(line))
    except Exception as e:
        say(f"teardown of the Dask cluster over SSH: {one_line(str(e) or type(e).__name__)}")
    finally:
        loop.close()
