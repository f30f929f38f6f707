"""Running one job, wherever it runs (this process, a pool worker, a Dask worker).

A job travels as a plain payload (`Job.payload()`: maze grid, start, goal, a config dict, its
timeout), never as engine objects. `run_payload` learns it and returns its record: status "ok", or
a failed record (status "failed", the error) when anything goes wrong or it outlives its
`timeout_s`. Between chunks it reports the fraction of the episode budget done, and polls a stop
flag: a stop abandons the job (Abandoned) so that nothing half-done is ever recorded.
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


def run_payload(payload: dict, should_stop=None, on_progress=None) -> dict:
    """Learn one job; the record (status "ok"), or a failed record when anything goes wrong.

    `should_stop()` is polled between chunks: when true the learner is cancelled and Abandoned
    raised. `on_progress(fraction)` hears the fraction of the episode budget done after each
    chunk. A job still running `timeout_s` wall seconds after it began (compilation included)
    is cancelled and recorded as failed."""
    import numpy as np

    from tmaze.core.maze import from_grid
    from tmaze.learning.learner import Learner, make_config
    from tmaze.records.record import make_record

    t0 = time.monotonic()
    timeout_s = payload.get("timeout_s") or 0.0
    try:
        grid = np.asarray(payload["grid"], dtype=np.uint8)
        maze = from_grid(grid, payload["start"], payload["goal"], source=payload["source"])
        learner = Learner(maze, make_config(**payload["config"]))
        for progress in learner.run(chunk_s=CHUNK_S):
            if should_stop is not None and should_stop():
                learner.cancel()
                raise Abandoned(payload["job_id"])
            if on_progress is not None:
                on_progress(progress.episode / max(1, progress.episodes_total))
            if timeout_s and time.monotonic() - t0 > timeout_s and not progress.done:
                learner.cancel()
                return failed_record(
                    payload,
                    f"timed out: still running after {timeout_s:g} s (the spec's timeout_s)",
                )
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
