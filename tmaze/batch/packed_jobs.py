"""The packed executor: a local sweep's jobs through one packed sweep (tmaze.learning.many_runs) in
this process.

A job's record then depends on its maze and config alone: the same for any --threads, any
--workers (the packed engine fills the threads with runs; there are no worker processes) and any
host. Each record is yielded as its run ends, so the results file gets it (flushed, fsynced) at
once; a stop abandons the runs in flight, which stay to do.
"""

import time

from tmaze.learning.many_runs import PackedRuns, RunRequest, unpackable

PROGRESS_EVERY_S = 1.0


def can_run(jobs) -> bool:
    """Every job is one the packed engine runs (no replay, until optimal/covered, time limit or
    timeout)."""
    return all(unpackable(j.config) is None and not j.timeout_s for j in jobs)


def executor(stop, threads: int, on_progress):
    """(where, execute) as the sweep's other executors."""
    where = f"packed engine in this process, {threads or 'all'} threads"
    return where, lambda jobs: run_packed(jobs, stop, threads, on_progress)


def run_packed(jobs, stop, threads: int = 0, on_progress=None):
    """The executor (see tmaze.batch.executors): yields (job, record) as runs end."""
    from tmaze.records.record import make_record

    jobs = list(jobs)
    sweep = PackedRuns([RunRequest(j.maze, j.config) for j in jobs], threads=threads)
    stream = sweep.run(ticks=True)
    last = time.monotonic()
    try:
        for done in stream:
            if stop.is_set():
                return
            if done is not None:
                job = jobs[done.index]
                extra = job.payload()["extra"]
                record = make_record(
                    job.maze, done.result, maze_meta=job.maze_meta, **extra, status="ok"
                )
                yield job, record
            elif on_progress is not None and time.monotonic() - last >= PROGRESS_EVERY_S:
                last = time.monotonic()
                for index, fraction in sweep.progress():
                    on_progress(jobs[index], fraction)
    finally:
        stream.close()
