"""The packed executor: a local sweep's jobs through one packed sweep (tmaze.learning.many_runs) in
this process.

A job's record then depends on its maze and config alone: the same for any --threads, any
--workers (the packed engine fills the threads with runs; there are no worker processes) and any
host. Each record is yielded as its run ends, so the results file gets it (flushed, fsynced) at
once; a stop abandons the runs in flight, which stay to do.
"""

import time

from tmaze.batch.worker import Abandoned, packed_records
from tmaze.learning.many_runs import unpackable

PROGRESS_EVERY_S = 1.0


def can_run(jobs) -> bool:
    """Every job is one the packed engine runs (none has a learning time limit)."""
    return all(unpackable(j.config) is None for j in jobs)


def executor(stop, threads: int, on_progress, shortest=None, summary=None):
    """(where, execute) as the sweep's other executors."""
    where = f"packed engine in this process, {threads or 'all'} threads"
    return where, lambda jobs: run_packed(jobs, stop, threads, on_progress, shortest, summary)


def run_packed(jobs, stop, threads: int = 0, on_progress=None, shortest=None, summary=None):
    """The executor (see tmaze.batch.executors): yields (job, record) as runs end; a job that
    outlives its timeout_s is given up and recorded as failed. `shortest` ({maze digest: shortest
    path length}) spares the BFS of mazes whose paths are known; a `summary`
    (tmaze.batch.Summary) adds the compile and launch seconds of the packed runs."""
    jobs = list(jobs)
    last = [time.monotonic()]

    def progress(running):
        if on_progress is not None and time.monotonic() - last[0] >= PROGRESS_EVERY_S:
            last[0] = time.monotonic()
            for index, fraction in running:
                on_progress(jobs[index], fraction)

    payloads = [j.payload() for j in jobs]
    stream = packed_records(payloads, stop.is_set, threads, progress, shortest, summary)
    try:
        for index, record in stream:
            yield jobs[index], record
    except Abandoned:
        return
    finally:
        stream.close()
