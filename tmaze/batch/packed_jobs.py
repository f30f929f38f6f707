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


def executor(stop, threads: int, on_progress, shortest=None, summary=None):
    """(where, execute) as the sweep's other executors."""
    where = f"packed engine in this process, {threads or 'all'} threads"
    return where, lambda jobs: run_packed(jobs, stop, threads, on_progress, shortest, summary)


def run_packed(jobs, stop, threads: int = 0, on_progress=None, shortest=None, summary=None):
    """The executor (see tmaze.batch.executors): yields (job, record) as runs end. `shortest`
    ({maze digest: shortest path length}) spares the BFS of mazes whose paths are known; a
    `summary` (tmaze.batch.Summary) adds the compile and launch seconds of the packed runs."""
    from tmaze.records.record import make_record

    jobs = list(jobs)
    sweep = PackedRuns(
        [RunRequest(j.maze, j.config) for j in jobs], threads=threads, shortest=shortest
    )
    stream = sweep.run(ticks=True)
    last = time.monotonic()
    try:
        for done in stream:
            if stop.is_set():
                return
            if done is not None:
                job = jobs[done.index]
                labels = job.record_labels()
                record = make_record(job.maze, done.result, maze_meta=job.maze_meta, **labels)
                yield job, record
            elif on_progress is not None and time.monotonic() - last >= PROGRESS_EVERY_S:
                last = time.monotonic()
                for index, fraction in sweep.progress():
                    on_progress(jobs[index], fraction)
    finally:
        stream.close()
        if summary is not None:
            summary.compile_time_s = (summary.compile_time_s or 0.0) + sweep.compile_time_s
            summary.launch_time_s = (summary.launch_time_s or 0.0) + sweep.learning_time_s
