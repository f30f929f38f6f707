"""The sweep: run a spec's jobs not yet recorded, append each record as it ends, keep talking.

`run_sweep` opens the results file (one writer: a lock), picks the executor, retries failed jobs
`retries` times, and stops on SIGINT, SIGTERM and SIGHUP (a SIGHUP ignored by the parent, as
under nohup or --detach, stays ignored): the running jobs are abandoned, nothing half-done is
written, and what finished stays recorded.

Progress goes to one console progress line (tmaze.core.progress): on a terminal a bar that moves
during a job, in a log a line when a job ends and a heartbeat line at least every 5 s while jobs
run. The same facts go to a small status file beside the results, which `tmaze batch SPEC --status`
reads while the sweep runs. A broken stderr (the SSH session that read it is gone) silences the
progress and the sweep goes on.
"""

import contextlib
import signal
import time
from dataclasses import dataclass

from tmaze.batch import executors, worker
from tmaze.batch import packed_jobs as packed
from tmaze.batch.jobs import Spec, pending_jobs
from tmaze.batch.results import ResultsFile, write_status
from tmaze.batch.stop import SIGNAL_EXIT, Stop
from tmaze.core.errors import Terminated
from tmaze.core.progress import ProgressLine, clock

RUNNING_SHOWN = 4
"""Running jobs named on the progress line (the status file lists them all)."""

STATUS_EVERY_S = 2.0
"""How often a running sweep rewrites its status file between job ends."""


class SweepProgress:
    """A sweep's progress: the console line and the status file beside the results."""

    def __init__(self, line: ProgressLine | None = None, quiet: bool = False):
        self.line = line or ProgressLine("tmaze batch", quiet=quiet)
        self.total = self.done = self.failed = 0
        self.running = {}  # job_id -> (job, fraction or None, monotonic start)
        self.t0 = time.monotonic()
        self.status = {}
        self.output = None
        self._status_at = -float("inf")
        self.hosts = {}  # host -> {"workers": n, "done": jobs done there} (a sweep over SSH)
        self.job_hosts = {}  # job_id -> host running it

    def set_hosts(self, workers: dict) -> None:
        """The hosts of a sweep over SSH, with the workers each has now (host -> count)."""
        before = {h: v["workers"] for h, v in self.hosts.items()}
        for host, count in workers.items():
            self.hosts.setdefault(host, {"workers": 0, "done": 0})["workers"] = count
        if before and before != {h: v["workers"] for h, v in self.hosts.items()}:
            self._write_status(force=True)  # a host that lost its workers is news for --status

    def job_host(self, job, host: str) -> None:
        """The host that runs `job` (or ran it, just before job_done)."""
        self.job_hosts[job.job_id] = host

    def start(self, total: int, output=None, status: dict | None = None) -> None:
        self.total, self.output, self.status = total, output, dict(status or {})
        self.t0 = time.monotonic()
        self._write_status(force=True)

    def message(self, text: str, always: bool = False) -> None:
        self.line.message(text, always=always)

    def eta_s(self) -> float | None:
        """Seconds left at the pace so far, counting the running jobs' share of their budgets: a
        packed sweep's jobs run side by side and end together, so jobs done alone would say a
        sweep nearly at its end has most of it left. None before any progress, and at the end."""
        fraction = self._fraction()
        if not 0 < fraction < 1 or self.done >= self.total:
            return None
        return (time.monotonic() - self.t0) * (1 - fraction) / fraction

    def _timing(self) -> str:
        text = f"elapsed {clock(time.monotonic() - self.t0)}"
        eta = self.eta_s()
        return text + (f", about {clock(eta)} left" if eta is not None else "")

    def _running_text(self) -> str:
        """The first RUNNING_SHOWN running jobs (a packed sweep has a hundred in flight)."""
        now = time.monotonic()
        parts = []
        for job, fraction, since in list(self.running.values())[:RUNNING_SHOWN]:
            part = f"{job.job_id} {job.describe()}"
            part += f" on {self.job_hosts[job.job_id]}" if job.job_id in self.job_hosts else ""
            part += f" {100 * fraction:.0f}%" if fraction is not None else ""
            parts.append(part + f" ({clock(now - since)})")
        more = len(self.running) - RUNNING_SHOWN
        return "; ".join(parts) + (f"; and {more} more" if more > 0 else "")

    def _fraction(self) -> float:
        partial = sum(f or 0.0 for _, f, _ in self.running.values())
        return (self.done + partial) / self.total if self.total else 1.0

    def job_progress(self, job, fraction) -> None:
        """A heartbeat from a running job (fraction of its budget, or None)."""
        new = job.job_id not in self.running
        since = self.running.get(job.job_id, (None, None, time.monotonic()))[2]
        self.running[job.job_id] = (job, fraction, since)
        if self.line.due():  # the text names the running jobs: made only when it is drawn
            failed = f", {self.failed} failed" if self.failed else ""
            self.line.update(
                self._fraction(),
                f"{self.done}/{self.total} jobs{failed}, running "
                f"{self._running_text()} | {self._timing()}",
            )
        self._write_status(force=new)  # a job that starts is news for --status at once

    def job_done(self, job, record: dict) -> None:
        self.running.pop(job.job_id, None)
        host = self.job_hosts.pop(job.job_id, None)
        if host in self.hosts:
            self.hosts[host]["done"] += 1
        self.done += 1
        ok = record.get("status") != "failed"
        self.failed += not ok
        if ok:
            what = (
                f"ok {record.get('learning_time_s', 0):.2f} s, "
                f"{'solved' if record.get('solved') else 'not solved'}"
            )
        else:
            what = f"FAILED: {record.get('error')}"
        on = f" on {host}" if host else ""
        text = f"job {self.done} of {self.total} {job.job_id} {job.describe()}{on}: {what}"
        if self.line.tty:  # on a terminal only failures get a line of their own; the bar moves
            if not ok:
                self.message(text, always=True)
            self.line.update(self._fraction(), f"{self.done}/{self.total} jobs", force=True)
        else:
            self.message(f"{text} | {self._timing()}", always=not ok)
        self._write_status(force=True)

    def _write_status(self, force: bool = False) -> None:
        now = time.monotonic()
        if self.output is None or (not force and now - self._status_at < STATUS_EVERY_S):
            return
        self._status_at = now
        running = [
            {
                "job_id": j.job_id,
                "job": j.describe(),
                "fraction": f,
                "running_s": round(now - since, 1),
                **({"host": self.job_hosts[j.job_id]} if j.job_id in self.job_hosts else {}),
            }
            for j, f, since in self.running.values()
        ]
        hosts = {}
        if self.hosts:
            busy = [self.job_hosts.get(j) for j in self.running]
            hosts["hosts"] = [
                dict(host=h, workers=v["workers"], done=v["done"], running=busy.count(h))
                for h, v in self.hosts.items()
            ]
        write_status(
            self.output,
            dict(
                self.status,
                to_run=self.total,
                ran=self.done,
                failed_this_run=self.failed,
                running=running,
                eta_s=self.eta_s(),
                elapsed_s=round(now - self.t0, 1),
                **hosts,
            ),
        )

    def job_retry(self, job) -> None:
        """A failed attempt that will run again: not running until its retry starts (whose
        time then counts from its own start)."""
        self.running.pop(job.job_id, None)
        self._write_status(force=True)

    def finish(self, state: str, reason: str | None = None) -> None:
        """The last status: finished, stopped (by a signal) or failed (an error ended the sweep),
        with the reason of the last two."""
        self.running.clear()
        self.status.update(state=state, reason=reason)
        self._write_status(force=True)
        self.line.close()


@dataclass
class Summary:
    total: int
    """Jobs of the spec."""
    skipped: int
    """Already recorded before this run."""
    ran: int = 0
    failed: int = 0
    """Jobs of the spec recorded as failed (this run or before)."""
    retried: int = 0
    """Attempts that failed and were run again (--retries)."""
    signum: int | None = None
    compile_time_s: float | None = None
    """The packed engine's compilation, once for all its runs (their records say 0); None when no
    packed run ran."""
    launch_time_s: float | None = None
    """The packed engine's wall seconds in its learning launches."""

    @property
    def exit_status(self) -> int:
        if self.signum:
            return SIGNAL_EXIT.get(self.signum, 128 + self.signum)
        return 1 if self.failed else 0


def _executor(workers, scheduler, run_job, stop, on_progress):
    if scheduler:
        return "Dask at " + scheduler, lambda jobs: executors.run_dask(
            jobs, stop, scheduler, run_job=run_job, on_progress=on_progress
        )
    if workers > 1:
        threads = executors.threads_per_worker(workers)
        return (
            f"{workers} worker processes, {threads} threads each",
            lambda jobs: executors.run_pool(
                jobs, stop, workers, run_job=run_job, on_progress=on_progress
            ),
        )
    return "in this process", lambda jobs: executors.run_serial(
        jobs, stop, run_job=run_job, on_progress=on_progress
    )


def _run_rounds(todo, execute, results, summary, progress, retries: int, stop) -> None:
    """Run `todo`; a failed job runs again up to `retries` times, and only its last failure is
    recorded (so a stop between attempts leaves it to do, not failed)."""
    for attempt in range(1, retries + 2):
        if not todo or stop.is_set():
            return
        again = []
        stream = execute(todo)
        try:
            for job, record in stream:
                failed = record.get("status") == "failed"
                if failed and attempt <= retries:
                    again.append(job)
                    summary.retried += 1
                    progress.job_retry(job)
                    progress.message(
                        f"{job.job_id} {job.describe()}: attempt {attempt} of "
                        f"{retries + 1} failed ({record.get('error')}); will retry"
                    )
                    continue
                if retries:
                    record["attempts"] = attempt
                results.append(record)
                summary.ran += 1
                summary.failed += failed
                progress.job_done(job, record)
        finally:
            stream.close()
        todo = again


def run_sweep(
    spec: Spec,
    workers: int = 1,
    scheduler: str | None = None,
    retry_failed=False,
    run_job=None,
    stop: Stop | None = None,
    progress: SweepProgress | None = None,
    retries: int = 0,
    threads: int = 0,
    inherited_lock: int | None = None,
    on_open=None,
    hosts=None,
) -> Summary:
    """Run the spec's jobs not yet in its results file, appending each record as it finishes.

    `run_job(payload, should_stop[, on_progress]) -> record` defaults to run_payload. Local jobs
    the packed engine can run go through one packed sweep in this process on `threads` threads
    (0 = all cores; their records do not depend on it, nor on `workers`). `inherited_lock` is
    the results file's lock handed over by a starting command (tmaze.batch.detach), and
    `on_open()` is called once the results file is open and locked. `hosts` (a
    tmaze.batch.ssh_cluster.Plan) runs the jobs on a Dask cluster over SSH started for them."""
    if threads:  # else every job fails on it, each recorded as failed
        from tmaze.engine.runtime import check_threads

        check_threads(threads)
    # the packed engine stands in for the default job runner only (not for one a caller replaced)
    default_runner = run_job is None and executors.run_payload is worker.run_payload
    run_job = run_job or executors.run_payload
    stop = stop or Stop()
    progress = progress or SweepProgress()
    ids = {j.job_id for j in spec.jobs}
    with (
        ResultsFile(spec.output, inherited_lock) as results,
        stop.on_signals(),
        contextlib.ExitStack() as stack,
    ):
        records = results.open(drop_failed_ids=ids if retry_failed else ())
        if on_open is not None:
            on_open()
        todo = pending_jobs(spec.jobs, records)
        foreign = sum(r["job_id"] not in ids for r in records)
        if hosts is not None:
            from tmaze.batch import ssh_cluster

            where, execute = "Dask over SSH", lambda jobs: iter(())
            if todo:
                say = lambda line: progress.message(line, always=True)  # noqa: E731
                cluster = stack.enter_context(ssh_cluster.start(hosts, say, stop))
                if cluster is not None:  # None: stopped while it started
                    where, execute = cluster.executor(stop, run_job, progress)
        elif scheduler is None and default_runner and packed.can_run(todo):
            where, execute = packed.executor(stop, threads, progress.job_progress)
        else:
            where, execute = _executor(workers, scheduler, run_job, stop, progress.job_progress)
        summary = Summary(total=len(spec.jobs), skipped=len(spec.jobs) - len(todo))
        summary.failed = sum(r.get("status") == "failed" and r["job_id"] in ids for r in records)
        progress.start(
            len(todo),
            spec.output,
            {"state": "running", "spec": spec.path, "output": spec.output, "where": where},
        )
        for note in results.notes:
            progress.message(note, always=True)
        progress.message(
            f"{len(spec.jobs)} jobs, {summary.skipped} already in {spec.output}, "
            f"{len(todo)} to run ({where})"
        )
        if foreign:
            progress.message(
                f"note: {spec.output} also holds {foreign} records of jobs not in this spec"
            )
        try:
            _run_rounds(todo, execute, results, summary, progress, retries, stop)
        except BaseException as e:
            summary.signum = stop.signum
            progress.finish("stopped" if stop.signum else "failed", _ending(e, stop))
            raise
        summary.signum = stop.signum
        if stop.signum:
            progress.finish("stopped", _ending(None, stop))
        else:
            progress.finish("finished")
    return summary


def _ending(error: BaseException | None, stop: Stop) -> str:
    """Why a sweep ended before its jobs did, for --status: the signal, else the error."""
    if stop.signum:
        return f"stopped by {signal.Signals(stop.signum).name}"
    if isinstance(error, KeyboardInterrupt):
        return "stopped by SIGINT"
    if isinstance(error, Terminated):
        return f"stopped by {signal.Signals(error.signum).name}"
    text = str(error).strip().splitlines()
    return f"ended by an error: {text[0] if text else type(error).__name__}"
