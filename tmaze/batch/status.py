"""`tmaze batch SPEC --status`: where a sweep stands, readable while it runs.

The counts (jobs, done, failed, to do) come from the spec and the results file (read, never
repaired or locked). The state is derived from those counts and from the liveness of the writer,
never taken from a file on trust:
- running: the status file beside the results (tmaze.batch.results.write_status) says a sweep
  runs and its writer is alive: the results file's lock is held (read from /proc/locks, never
  taken) and the pid is the same process, with the same start token (tmaze.batch.process), so
  a pid the kernel has handed to another process does not count.
- finished: no job of the spec is left to do (failed ones count as done with).
- unknown: jobs are left and the status file says a sweep on another host runs: that host's
  process cannot be checked from here, so its claim is given as a claim, with its age.
- died: the status file says running but its writer is gone (SIGKILL, a reboot).
- not started: nothing of the spec is recorded and no sweep has written a status.
- stopped: jobs are left and no sweep runs; `reason` says what the last sweep said (a signal, an
  error) or that it ended with these jobs not in it (the spec gained jobs, another shard).

A status file with wrong types or absurd numbers is read field by field: what is not of its type
is dropped, never shown and never a traceback.
"""

import math
import socket
import time

from tmaze.batch.jobs import Spec
from tmaze.batch.process import is_running, valid_pid
from tmaze.batch.results import lock_held, read_results, read_status
from tmaze.core.progress import clock

WRITER_STATES = ("running", "finished", "stopped", "failed")
"""What a sweep writes into its status file (failed: it ended on an error)."""


def _number(value, low: float = 0.0, high: float = math.inf) -> float | None:
    """`value` as a float when it is a finite number in [low, high] (not a bool), else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        value = float(value)
    except OverflowError:  # an int too big for a float
        return None
    return value if math.isfinite(value) and low <= value <= high else None


def _text(value, limit: int = 500) -> str | None:
    return value[:limit] if isinstance(value, str) else None


def _running_job(item) -> dict | None:
    if not isinstance(item, dict) or _text(item.get("job_id")) is None:
        return None
    return {
        "job_id": _text(item["job_id"]),
        "job": _text(item.get("job")) or "",
        "fraction": _number(item.get("fraction"), 0.0, 1.0),
        "running_s": _number(item.get("running_s")),
        "host": _text(item.get("host")),
    }


def _host(item) -> dict | None:
    """One host of a sweep over SSH: its name, workers, jobs done there and running there."""
    if not isinstance(item, dict) or _text(item.get("host")) is None:
        return None
    counts = {k: _number(item.get(k), 0, 1e9) for k in ("workers", "done", "running")}
    return {"host": _text(item["host"]), **{k: int(v or 0) for k, v in counts.items()}}


def writer_status(raw) -> dict | None:
    """The fields of a status file that have their types; None when it is not a table at all."""
    if not isinstance(raw, dict):
        return None
    running = raw.get("running")
    hosts = raw.get("hosts")
    state = raw.get("state")
    hosts = raw.get("hosts")
    return {
        "state": state if state in WRITER_STATES else None,
        "pid": raw.get("pid") if valid_pid(raw.get("pid")) else None,
        "host": _text(raw.get("host")),
        "token": _text(raw.get("token")),
        "running": [
            job for job in map(_running_job, running if isinstance(running, list) else []) if job
        ],
        "eta_s": _number(raw.get("eta_s")),
        "updated": _number(raw.get("updated")),
        "reason": _text(raw.get("reason")),
        "hosts": [h for h in map(_host, hosts if isinstance(hosts, list) else []) if h],
    }


def sweep_status(spec: Spec) -> dict:
    """jobs, done, failed, todo, state (running, finished, unknown, stopped, died, not started),
    reason (why a sweep with jobs left is not running or not known to be, or None), and the last
    writer's pid and host; while running: the running jobs and eta_s (and hosts, for a sweep
    over SSH: each one's workers, the jobs this run did there and the jobs running there)."""
    records = read_results(spec.output)
    ids = {j.job_id for j in spec.jobs}
    outcome = {}
    for r in records:
        if r.get("job_id") in ids:
            outcome[r["job_id"]] = "failed" if r.get("status") == "failed" else "done"
    done = sum(s == "done" for s in outcome.values())
    failed = sum(s == "failed" for s in outcome.values())
    todo = len(spec.jobs) - done - failed
    out = {
        "spec": spec.path,
        "output": spec.output,
        "jobs": len(spec.jobs),
        "done": done,
        "failed": failed,
        "todo": todo,
        "state": "not started",
        "reason": None,
        "running": [],
        "pid": None,
        "host": None,
        "eta_s": None,
    }
    raw = read_status(spec.output)
    writer = writer_status(raw)
    if raw is not None and writer is None:
        out["reason"] = "its status file is not a table; ignored"
    if writer is not None:
        out.update(pid=writer["pid"], host=writer["host"])
    # a status without a host (a damaged file) is checked here: it is beside the results here
    here = writer is not None and writer["host"] in (None, socket.gethostname())
    claims_running = writer is not None and writer["state"] == "running"
    # alive: the results file's lock is held (where /proc/locks tells) and the pid is the
    # writer's own process (the same start token), not one that was given its pid later
    alive = (
        claims_running
        and here
        and lock_held(spec.output) is not False
        and is_running(writer["pid"], writer["token"])
    )
    if alive:
        out["state"] = "running"
        out["running"] = writer["running"]
        if writer["hosts"]:
            out["hosts"] = writer["hosts"]
        if writer["eta_s"] is not None and writer["updated"] is not None:
            left = writer["eta_s"] - max(0.0, time.time() - writer["updated"])
            # an estimate run out while jobs still run says nothing true of the time left
            out["eta_s"] = left if left > 0 else None
        return out
    if todo == 0:
        out["state"] = "finished"
        return out
    if claims_running and not here:  # its process cannot be checked from here
        age = time.time() - writer["updated"] if writer["updated"] is not None else None
        heard = f", last heard from {clock(max(0.0, age))} ago" if age is not None else ""
        out["state"] = "unknown"
        out["reason"] = (
            f"the sweep on {writer['host']} said it was running{heard}; it may have stopped (a "
            "writer on another host is not checked from here)"
        )
        return out
    if claims_running:
        out["state"] = "died"  # killed (SIGKILL, a reboot) before it could say so
        return out
    if writer is None and not outcome:
        return out  # not started
    out["state"] = "stopped"
    if writer is not None and writer["state"] in ("stopped", "failed") and writer["reason"]:
        out["reason"] = writer["reason"]
    elif writer is not None and writer["state"] == "finished":
        out["reason"] = (
            f"the last sweep ended without {todo} of these jobs (the spec or the shard has "
            "changed since)"
        )
    return out


def format_status(status: dict) -> str:
    """The human form of sweep_status, a few lines."""
    lines = [
        f"{status['output']}: {status['jobs']} jobs, {status['done']} done, "
        f"{status['failed']} failed, {status['todo']} to do"
    ]
    state, reason = status["state"], status.get("reason")
    if state == "running":
        eta = status["eta_s"]
        left = f", about {clock(eta)} left" if eta is not None else ""
        where = f" ({reason})" if reason else ""
        lines.append(f"running: pid {status['pid']} on {status['host']}{left}{where}")
        for job in status["running"]:
            fraction = job.get("fraction")
            done = f" {100 * fraction:.0f}%" if fraction is not None else ""
            on = f" on {job['host']}" if job.get("host") else ""
            lines.append(
                f"  {job['job_id']} {job['job']}{done}, {clock(job['running_s'] or 0)} so far{on}"
            )
        for host in status.get("hosts") or []:
            workers = host["workers"]
            lines.append(
                f"  host {host['host']}: {workers} worker{'' if workers == 1 else 's'}, "
                f"{host['done']} done there, {host['running']} running"
            )
    elif state == "unknown":
        lines.append(f"state unknown: {reason}")
    elif state == "died":
        lines.append(
            f"not running: the writer (pid {status['pid']} on {status['host']}) is gone; "
            "run the same command again to resume"
        )
    elif state == "stopped":
        why = f": {reason}" if reason else ""
        lines.append(f"not running (stopped{why}); run the same command again to resume")
    else:
        lines.append(f"not running ({state})")
    return "\n".join(lines) + "\n"
