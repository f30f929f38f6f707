"""`tmaze batch SPEC --status`: where a sweep stands, readable while it runs.

From the results file (read, never repaired or locked) come jobs, done, failed and todo; from the
status file the writer keeps beside it (tmaze.batch.results.write_status) come, while a sweep
runs, the running jobs, the writer's pid and host, and the ETA.
"""

import os
import socket
import time

from tmaze.batch.jobs import Spec
from tmaze.batch.results import read_results, read_status
from tmaze.progress import clock


def _alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, ValueError, TypeError, OverflowError):
        return True  # it exists (another user's), or we cannot tell
    return True


def sweep_status(spec: Spec) -> dict:
    """jobs, done, failed, todo, state (running, finished, stopped, died, not started), and while
    running: running jobs, pid, host, eta_s (and hosts, for a sweep over SSH: each one's workers,
    jobs done there by this run and running there)."""
    records = read_results(spec.output)
    ids = {j.job_id for j in spec.jobs}
    state = {}
    for r in records:
        if r.get("job_id") in ids:
            state[r["job_id"]] = "failed" if r.get("status") == "failed" else "done"
    done = sum(s == "done" for s in state.values())
    failed = sum(s == "failed" for s in state.values())
    out = {
        "spec": spec.path,
        "output": spec.output,
        "jobs": len(spec.jobs),
        "done": done,
        "failed": failed,
        "todo": len(spec.jobs) - done - failed,
        "state": "not started",
        "running": [],
        "pid": None,
        "host": None,
        "eta_s": None,
    }
    writer = read_status(spec.output)
    if writer is None:
        if records:
            out["state"] = "finished" if not out["todo"] else "stopped"
        return out
    out.update(pid=writer.get("pid"), host=writer.get("host"), state=writer.get("state", "?"))
    if out["state"] != "running":
        return out
    here = writer.get("host") == socket.gethostname()
    if here and not _alive(writer.get("pid")):
        out["state"] = "died"  # killed (SIGKILL, a reboot) before it could say so
        return out
    out["running"] = writer.get("running") or []
    if writer.get("hosts"):
        out["hosts"] = writer["hosts"]
    eta = writer.get("eta_s")
    if isinstance(eta, (int, float)) and isinstance(writer.get("updated"), (int, float)):
        out["eta_s"] = max(0.0, eta - (time.time() - writer["updated"]))
    return out


def format_status(status: dict) -> str:
    """The human form of sweep_status, a few lines."""
    lines = [
        f"{status['output']}: {status['jobs']} jobs, {status['done']} done, "
        f"{status['failed']} failed, {status['todo']} to do"
    ]
    state = status["state"]
    if state == "running":
        eta = status["eta_s"]
        left = f", about {clock(eta)} left" if eta is not None else ""
        lines.append(f"running: pid {status['pid']} on {status['host']}{left}")
        for job in status["running"]:
            fraction = job.get("fraction")
            done = f" {100 * fraction:.0f}%" if isinstance(fraction, (int, float)) else ""
            lines.append(
                f"  {job.get('job_id')} {job.get('job')}{done}, "
                f"{clock(job.get('running_s') or 0)} so far"
                + (f" on {job['host']}" if job.get("host") else "")
            )
        for host in status.get("hosts") or []:
            workers = host.get("workers")
            lines.append(
                f"  host {host.get('host')}: {workers} worker{'' if workers == 1 else 's'}, "
                f"{host.get('done')} done here, {host.get('running')} running"
            )
    elif state == "died":
        lines.append(
            f"not running: the writer (pid {status['pid']} on {status['host']}) is gone; "
            "run the same command again to resume"
        )
    else:
        lines.append(f"not running ({state})")
    return "\n".join(lines) + "\n"
