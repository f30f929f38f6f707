"""Executors: jobs in, (job, record) out as each job ends. Serial in this process, a local pool of
processes, or a Dask distributed cluster.

Every executor has the same shape, `run_X(jobs, stop, run_job=run_payload, on_progress=None, ...)`:
a generator that yields (job, record) as jobs finish and returns early once `stop` is set (the
running jobs are abandoned, nothing of them is yielded). `on_progress(job, fraction)` is called
at least about once a second for each running job, with the fraction of its episode budget done
(None where the executor cannot know it: Dask), so the sweep can keep a log talking during long
jobs. `run_job(payload, should_stop[, on_progress]) -> record` must be a module-level function:
pool and Dask workers import it by name.
"""

import contextlib
import os
import queue
import signal
import sys
import threading
import time

from tmaze.batch.worker import Abandoned, call_job, failed_record, run_payload, run_payloads
from tmaze.core.errors import EnvironmentFailure, TmazeError

PROGRESS_EVERY_S = 1.0
"""How often a pool worker sends its job's progress to the parent."""


def cpu_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def threads_per_worker(workers: int, cores: int | None = None) -> int:
    """Taichi threads for each of `workers` processes sharing this machine."""
    return max(1, (cores or cpu_count()) // max(1, workers))


def run_serial(jobs, stop, run_job=run_payload, on_progress=None):
    """In this process, one job after the other; a stop abandons the running job."""
    for job in jobs:
        if stop.is_set():
            return

        def progress(fraction, job=job):
            if on_progress is not None:
                on_progress(job, fraction)

        try:
            record = call_job(run_job, job.payload(), stop.is_set, progress)
        except Abandoned:
            return
        yield job, record


# Pool workers: set up by _pool_init in each spawned process.
_WORKER_STOP = None
_WORKER_PROGRESS = None


def _pool_init(stop_event, progress_queue, parent_pid: int) -> None:
    global _WORKER_STOP, _WORKER_PROGRESS
    _WORKER_STOP, _WORKER_PROGRESS = stop_event, progress_queue
    # The parent owns stopping: a Ctrl-C or hang-up sent to the whole process group must not kill a
    # worker mid-job (the parent sets stop_event and collects what finished).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_IGN)

    def watch_parent():
        # If the parent was killed (SIGKILL, OOM), nobody will read our result: do not linger.
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch_parent, daemon=True).start()


def _pool_job(run_job, payload):
    last = [0.0]

    def progress(fraction):
        now = time.monotonic()
        if now - last[0] >= PROGRESS_EVERY_S:
            last[0] = now
            with contextlib.suppress(Exception):
                _WORKER_PROGRESS.put_nowait((payload["job_id"], fraction))

    try:
        return call_job(run_job, payload, _WORKER_STOP.is_set, progress)
    except Abandoned:
        return None  # the parent asked to stop; it discards this


def _drain(progress_queue, running: dict, fractions: dict, on_progress) -> None:
    """Hand the workers' progress messages, and a tick for every running job, to on_progress."""
    while True:
        try:
            jid, fraction = progress_queue.get_nowait()
        except (queue.Empty, OSError, EOFError, ValueError):
            break
        fractions[jid] = fraction
    if on_progress is not None:
        for job in running.values():
            on_progress(job, fractions.get(job.job_id))


def _pool_round(ctx, todo: list, stop, workers: int, run_job, threads: int, on_progress):
    """One pool's life: yields (job, record) until todo is empty, a stop, or a worker dies (then
    returns True after failing the jobs that were running)."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    stop_event, progress_queue = ctx.Event(), ctx.Queue()
    fractions, running, broken = {}, {}, False
    initargs = (stop_event, progress_queue, os.getpid())
    with ProcessPoolExecutor(
        workers, mp_context=ctx, initializer=_pool_init, initargs=initargs
    ) as pool:
        try:
            while (todo and not broken) or running:
                # Submit only what can run now, so a stop or a crash leaves nothing queued.
                while todo and len(running) < workers and not stop.is_set() and not broken:
                    try:
                        future = pool.submit(_pool_job, run_job, todo[-1].payload(threads))
                    except BrokenProcessPool:  # broke since the last wait: the job never ran
                        broken = True
                        break
                    running[future] = todo.pop()
                if stop.is_set():
                    return broken
                done, _ = wait(running, timeout=0.2, return_when=FIRST_COMPLETED)
                _drain(progress_queue, running, fractions, on_progress)
                for future in done:
                    job = running.pop(future)
                    try:
                        record = future.result()
                    except BrokenProcessPool as e:
                        broken = True
                        record = failed_record(job.payload(threads), f"a worker process died: {e}")
                    except Exception as e:  # e.g. an unpicklable result
                        record = failed_record(job.payload(threads), e)
                    if record is not None:
                        yield job, record
        finally:
            # Leaving early (a stop, or the caller closed us): the running jobs return within a
            # chunk, with nothing recorded, and the pool's shutdown waits for that.
            stop_event.set()
    return broken


def run_pool(
    jobs, stop, workers: int, run_job=run_payload, threads: int | None = None, on_progress=None
):
    """`workers` spawned processes (each its own Taichi), one job each at a time.

    Threads per job default to cores // workers. A worker that dies fails the jobs it and its
    siblings were running, and the pool is started again for the rest."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")  # never fork a process that may hold Taichi state
    threads = threads or threads_per_worker(workers)
    todo = list(jobs)
    todo.reverse()
    while todo and not stop.is_set():
        broken = yield from _pool_round(ctx, todo, stop, workers, run_job, threads, on_progress)
        if broken:
            with contextlib.suppress(OSError, ValueError):
                print(
                    "tmaze batch: a worker process died; starting the pool again", file=sys.stderr
                )


_PROCESS_LOCK = threading.Lock()


def _dask_batch(run_job, payloads):
    """On a Dask worker: a batch of jobs, one batch at a time per process (one Taichi runtime per
    process). The default runner packs them into one packed sweep on as many threads as the
    worker's own --nthreads (one thread per run: the records are the same as anywhere else); any
    other runs them one after the other. Returns their records, in order."""
    with _PROCESS_LOCK:
        if run_job is not run_payload:
            return [call_job(run_job, p, None) for p in payloads]
        return run_payloads(payloads, None, _worker_threads())


def _worker_threads() -> int:
    """The Dask worker's --nthreads (1 when not on a worker: tests)."""
    try:
        from distributed import get_worker

        worker = get_worker()
        nthreads = getattr(getattr(worker, "state", None), "nthreads", None)
        return int(nthreads or worker.nthreads or 1)
    except Exception:
        return 1


def _batches(todo: list, client, running: int) -> list:
    """The next batches to send (jobs popped from `todo`): one per connected worker process that
    has none in flight (at least one), each of up to that worker's threads, fewer when there are
    few jobs left, so that every worker gets some."""
    workers = list(client.scheduler_info().get("workers", {}).values())
    free = max(1, len(workers)) - running
    if free <= 0 or not todo:
        return []
    threads = min((int(w.get("nthreads") or 1) for w in workers), default=1)
    size = max(1, min(threads, -(-len(todo) // max(1, len(workers)))))
    out = []
    while todo and len(out) < free:
        out.append([todo.pop() for _ in range(min(size, len(todo)))])
    return out


def require_dask() -> None:
    """Refuse --scheduler at once (before anything is planned or written) when Dask is missing."""
    try:
        import distributed  # noqa: F401  (only whether it imports)
    except ImportError:
        raise TmazeError("--scheduler needs Dask: pip install 'tmaze[cluster]'") from None


def check_scheduler(address: str) -> None:
    """Refuse --scheduler at once (before anything is planned or written) when Dask is missing or
    the address is not one a client can connect to: Dask's Client raises ValueError for it only
    once the sweep runs, and its half-made client then hangs the exit."""
    require_dask()
    from distributed.comm.addressing import get_address_host_port

    try:
        host, port = get_address_host_port(address)
        problem = None if host else "no host"
        if not 0 < port < 65536:
            problem = f"port {port} is outside 1..65535"
    except ValueError as e:
        problem = str(e)
    if problem:
        raise TmazeError(
            f"--scheduler {address!r}: not a Dask scheduler address ({problem}); "
            "expected tcp://HOST:PORT"
        )


RESULT_WAIT_S = 5.0
"""How long the Dask executor waits to fetch a finished batch's results before polling again."""

WHERE_EVERY_S = 1.0
"""How often the Dask executor asks the scheduler which worker runs each job (on_worker)."""


def _tell_workers(client, futures: dict, on_worker, done: bool = False) -> None:
    """on_worker(job, worker name) for each job of each future (its batch by future) running,
    or done, on a worker. Best effort: a scheduler that does not answer tells nothing."""
    try:
        names = {a: w.get("name", a) for a, w in client.scheduler_info()["workers"].items()}
        if done:
            where = {k: addrs[0] for k, addrs in client.who_has(list(futures)).items() if addrs}
        else:
            where = {k: a for a, keys in client.processing().items() for k in keys}
    except Exception:
        return
    for future, batch in futures.items():
        if future.key in where:
            for job in batch:
                on_worker(job, names.get(where[future.key], where[future.key]))


def run_dask(
    jobs,
    stop,
    scheduler: str,
    run_job=run_payload,
    connect_timeout_s=10.0,
    on_progress=None,
    security=None,
    on_worker=None,
    resources=None,
):
    """Jobs on a Dask distributed cluster; results come back here and are written here.

    Jobs travel in batches: a worker packs a batch into one packed sweep, one thread per run, so
    a record is the same on any worker and any host. In flight: one batch per connected worker
    process (at least one), so a stop leaves little to cancel. A stop cancels what was sent; a
    batch already running on a worker finishes there and its results are dropped. `security` (a
    distributed Security) is the client's TLS; `on_worker(job, name)` hears which worker runs
    each job, and which ran it just before it is yielded; `resources` are the Dask worker
    resources each batch takes."""
    check_scheduler(scheduler)
    from distributed import Client

    try:
        client = Client(
            scheduler, timeout=connect_timeout_s, set_as_default=False, security=security
        )
    except (OSError, TimeoutError) as e:
        raise EnvironmentFailure(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None
    todo = list(jobs)
    todo.reverse()
    running = {}
    asked = -float("inf")
    try:
        while todo or running:
            if stop.is_set():
                return
            for batch in _batches(todo, client, len(running)):
                payloads = [job.payload() for job in batch]
                future = client.submit(
                    _dask_batch, run_job, payloads, pure=False, resources=resources
                )
                running[future] = batch
            done = [f for f in running if f.done()]
            if not done:
                if on_worker is not None and time.monotonic() - asked >= WHERE_EVERY_S:
                    asked = time.monotonic()
                    _tell_workers(client, running, on_worker)
                if on_progress is not None:
                    for batch in running.values():
                        for job in batch:
                            on_progress(job, None)
                time.sleep(0.1)
                continue
            if on_worker is not None:
                _tell_workers(client, {f: running[f] for f in done}, on_worker, done=True)
            for future in done:
                try:
                    records = future.result(timeout=RESULT_WAIT_S)
                except TimeoutError:
                    # Its result was on a worker that has died since: Dask computes it again.
                    # It stays running, and the loop keeps polling the stop flag meanwhile.
                    continue
                except Exception as e:  # KilledWorker, a lost connection, ...
                    records = [failed_record(job.payload(), e) for job in running[future]]
                yield from zip(running.pop(future), records, strict=True)
    finally:
        if running:
            with contextlib.suppress(Exception):
                client.cancel(list(running))
        with contextlib.suppress(Exception):
            client.close(timeout=5)
