"""Running jobs, wherever they run (this process, a pool worker, a Dask worker).

A job travels as a plain payload (`Job.payload()`: maze grid, start, goal, a config dict, its
timeout), never as engine objects. `run_payloads` learns several through the packed engine, one
thread per run (tmaze.learning.many_runs), and `run_payload` one: its record is a pure function of
the maze and the config, wherever it runs. Only a config with a learning time limit runs on the
asynchronous engine (its result depends on the machine's speed by definition). A record has status
"ok", or it is a failed record (status "failed", the error) when anything goes wrong or the job
outlives its `timeout_s`: a kill timer around the run, so a job that ends in time has the same
record everywhere. Between launches they report the fraction of the episode budget done and poll
a stop flag: a stop abandons the jobs (Abandoned) so that nothing half-done is ever recorded.
"""

import inspect
import time
import traceback

CHUNK_S = 0.25
"""Wall seconds per learning chunk: how long a stop request or a timeout may wait."""


class Abandoned(Exception):
    """A job stopped before its end because the sweep was asked to stop; nothing is recorded."""


def failed_record(payload: dict, error: BaseException | str, tb: str | None = None) -> dict:
    """The line a failed job leaves: job_id, status "failed", error, and what the job was."""
    from tmaze import __version__
    from tmaze.records.record import SCHEMA, machine_info

    if isinstance(error, BaseException):
        tb = tb or "".join(traceback.format_exception(type(error), error, error.__traceback__))
        error = f"{type(error).__name__}: {error}"
    record = {
        "schema": SCHEMA,
        "tmaze_version": __version__,
        "job_id": payload["job_id"],
        "status": "failed",
        "error": str(error),
        "config": payload["config"],
        "seed": payload["config"].get("seed"),
        "maze": payload["maze_meta"],
        "machine": machine_info(),
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    record.update({k: v for k, v in payload["extra"].items() if k not in record})
    if tb:
        record["traceback"] = tb
    return record


def timed_out(payload: dict) -> dict:
    return failed_record(
        payload,
        f"timed out: still running after {payload['timeout_s']:g} s (the spec's timeout_s)",
    )


def _maze(payload: dict):
    import numpy as np

    from tmaze.core.maze import from_grid

    grid = np.asarray(payload["grid"], dtype=np.uint8)
    return from_grid(grid, payload["start"], payload["goal"], source=payload["source"])


def run_payloads(payloads, should_stop=None, threads: int = 1, on_progress=None) -> list:
    """Learn the jobs together (packed_records); their records, in payload order."""
    records: list = [None] * len(payloads)
    for i, record in packed_records(payloads, should_stop, threads, on_progress):
        records[i] = record
    return records


def packed_records(
    payloads, should_stop=None, threads: int = 1, on_progress=None, shortest=None, summary=None
):
    """Learn the jobs together through the packed engine on `threads` threads; yields (index,
    record) as each ends (each record as run_payload gives it). `on_progress([(index, fraction),
    ...])` hears the running jobs' fractions of their budgets after every launch; `should_stop()`
    is polled between launches (when true: Abandoned). `shortest` ({maze digest: shortest path
    length}) spares known BFS; a `summary` (tmaze.batch.Summary) adds the packed runs' compile
    and launch seconds."""
    from tmaze.learning.learner import make_config
    from tmaze.learning.many_runs import PackedRuns, RunRequest, unpackable
    from tmaze.records.record import make_record

    requests, index = [], []
    for i, payload in enumerate(payloads):
        try:
            config = make_config(**payload["config"])
            if unpackable(config) is not None:
                yield i, run_payload(payload, should_stop)  # a time limit: the async engine
                continue
            timeout = payload.get("timeout_s") or 0.0
            requests.append(RunRequest(_maze(payload), config, timeout_s=timeout))
            index.append(i)
        except Abandoned:
            raise
        except Exception as e:
            yield i, failed_record(payload, e)
    if not requests:
        return
    left, runs = set(index), None
    try:
        runs = PackedRuns(requests, threads=threads, chunk_s=CHUNK_S, shortest=shortest)
        for done in runs.run(ticks=True):
            if should_stop is not None and should_stop():
                runs.cancel()
                raise Abandoned(payloads[index[0]]["job_id"])
            if done is None:
                if on_progress is not None:
                    on_progress([(index[k], fraction) for k, fraction in runs.progress()])
                continue
            i = index[done.index]
            payload = payloads[i]
            if done.result.stop_reason == "timed_out":
                record = timed_out(payload)
            else:
                maze, meta = done.job.maze, payload["maze_meta"]
                record = make_record(maze, done.result, maze_meta=meta, **payload["extra"])
            left.discard(i)
            yield i, record
    except Abandoned:
        raise
    except Exception as e:
        for i in sorted(left):
            yield i, failed_record(payloads[i], e)
    finally:
        if summary is not None and runs is not None:
            summary.compile_time_s = (summary.compile_time_s or 0.0) + runs.compile_time_s
            summary.launch_time_s = (summary.launch_time_s or 0.0) + runs.learning_time_s


def run_payload(payload: dict, should_stop=None, on_progress=None) -> dict:
    """Learn one job; the record (status "ok"), or a failed record when anything goes wrong.

    Through the packed engine (run_payloads), unless its config has a time limit: then the
    asynchronous engine's Learner, on the config's threads. `should_stop()` is polled between
    chunks: when true the learner is cancelled and Abandoned raised. `on_progress(fraction)`
    hears the fraction of the episode budget done after each chunk. A job still running
    `timeout_s` wall seconds after it began (compilation included) is cancelled and recorded as
    failed."""
    from tmaze.learning.learner import Learner, make_config
    from tmaze.records.record import make_record

    t0 = time.monotonic()
    timeout_s = payload.get("timeout_s") or 0.0
    try:
        config = make_config(**payload["config"])
        if not config.time_limit_s:
            progress = None
            if on_progress is not None:
                progress = lambda running: [on_progress(f) for _, f in running]  # noqa: E731
            return run_payloads([payload], should_stop, 1, progress)[0]
        maze = _maze(payload)
        learner = Learner(maze, config)
        for progress in learner.run(chunk_s=CHUNK_S):
            if should_stop is not None and should_stop():
                learner.cancel()
                raise Abandoned(payload["job_id"])
            if on_progress is not None:
                on_progress(progress.episode / max(1, progress.episodes_total))
            if timeout_s and time.monotonic() - t0 > timeout_s and not progress.done:
                learner.cancel()
                return timed_out(payload)
        return make_record(
            maze, learner.result(), maze_meta=payload["maze_meta"], **payload["extra"]
        )
    except Abandoned:
        raise
    except Exception as e:
        return failed_record(payload, e)


def _takes_progress(run_job) -> bool:
    try:
        return len(inspect.signature(run_job).parameters) >= 3
    except (TypeError, ValueError):
        return False


def call_job(run_job, payload, should_stop, on_progress=None):
    """run_job(payload, should_stop[, on_progress]) with any escaping exception turned into a
    failed record. A run_job of two parameters (tests, plug-ins) hears no progress."""
    try:
        if on_progress is not None and _takes_progress(run_job):
            return run_job(payload, should_stop, on_progress)
        return run_job(payload, should_stop)
    except Abandoned:
        raise
    except Exception as e:
        return failed_record(payload, e)
