"""The built-in experiments run to memory (`tmaze bench`, and the API's run_experiment, figure3,
figure4 and scale): planned runs -> batch jobs -> the batch executors -> records, with the batch
progress line.

`run_specs(plan(...))` turns each planned run (tmaze.experiments.paper.RunSpec) into the job
`tmaze batch` runs for a spec naming the experiment (tmaze.batch.builtin.make_jobs), and runs the
jobs through the same executors: the packed engine in this process when every job allows it, else
one after the other in this process. Records come back in plan order, the same records a `tmaze
batch` run of the experiment's spec writes (job_id, experiment, variant, row, size, repeat,
impl, status beside the run's own); `tmaze bench` writes them to --json / --csv and draws its
tables from them with the report code.

With many mazes, a child process makes them (and their BFS) while this one starts Taichi and
compiles the packed kernel.
"""

import signal
from dataclasses import replace

from tmaze.batch import executors
from tmaze.batch import packed_jobs as packed
from tmaze.batch.builtin import make_jobs, spec_labels
from tmaze.batch.runner import Summary, SweepProgress
from tmaze.batch.stop import Stop
from tmaze.core import metrics
from tmaze.core.errors import Terminated, TmazeError
from tmaze.core.progress import ProgressLine
from tmaze.experiments import numpy_reference as reference
from tmaze.experiments.maze_prep import prepare
from tmaze.experiments.paper import plan
from tmaze.learning.many_runs import unpackable, warm_up
from tmaze.records import record as rec


def reference_record(spec, maze, meta, move_cap) -> dict:
    """The same run through the plain Python + numpy reference (one agent), capped at move_cap."""
    out = reference.learn(maze, spec.config, move_cap=move_cap)
    spl = metrics.shortest_path_length(maze)
    result = {k: v for k, v in out.items() if k not in ("q", "mask")}
    result.update(
        compile_time_s=0.0,
        shortest_path_length=spl,
        optimal=out["path_length"] is not None and out["path_length"] == spl,
        config=replace(spec.config, agents=1, threads=1),
        threads=1,
        stop_reason="capped" if out["capped"] else "done",
    )
    return rec.make_record(
        maze,
        result,
        maze_meta=meta,
        impl="numpy-reference",
        capped=bool(out["capped"]),
        **spec_labels(spec),
    )


def _executor(jobs, stop, threads, progress, run_job, shortest, summary):
    if run_job is None and packed.can_run(jobs):
        return packed.executor(stop, threads, progress.job_progress, shortest, summary)
    run_job = run_job or executors.run_payload
    return "in this process", lambda todo: executors.run_serial(
        todo, stop, run_job=run_job, on_progress=progress.job_progress
    )


def run_specs(specs, progress=None, reference_cap=None, run_job=None):
    """Run every planned run; (records of the finished runs in plan order, Summary). A Ctrl-C or
    SIGTERM (through the batch Stop, or as KeyboardInterrupt / Terminated) drops the runs in flight
    and keeps the finished: the Summary then has the signal and its exit status (130, 143).

    `run_job(payload, should_stop[, on_progress]) -> record` runs each job one after the other in
    its place (tmaze.batch.run_payload: the asynchronous engine); by default the packed engine runs
    them all when it can. `reference_cap` (moves) also runs each through the numpy reference."""
    specs = list(specs)
    progress = progress or SweepProgress(ProgressLine("bench", quiet=True))
    summary = Summary(total=len(specs), skipped=0)
    stop = Stop()
    threads = specs[0].config.threads if specs else 0
    firsts = list({s.maze_key(): s for s in specs}.values())  # a spec of each maze
    records = {}
    try:
        made = prepare(firsts)
        if run_job is None and all(unpackable(s.config) is None for s in specs):
            summary.compile_time_s = warm_up(threads, {s.config.exact for s in specs})
        mazes = {s.maze_key(): m for s, m in zip(firsts, made(), strict=True)}
        jobs = make_jobs(specs, mazes)
        index = {id(job): i for i, job in enumerate(jobs)}
        shortest = {m[1]["digest"]: m[2] for m in mazes.values()}
        where, execute = _executor(jobs, stop, threads, progress, run_job, shortest, summary)
        progress.start(len(jobs), None, {"where": where})
        with stop.on_signals():
            stream = execute(jobs)
            try:
                for job, record in stream:
                    if record.get("status") == "failed":
                        raise TmazeError(f"{job.describe()}: {record.get('error')}")
                    i = index[id(job)]
                    records[i] = [record]
                    if reference_cap is not None:
                        spec, (maze, meta, _) = specs[i], mazes[specs[i].maze_key()]
                        records[i].append(reference_record(spec, maze, meta, reference_cap))
                    summary.ran += 1
                    progress.job_done(job, record)
            finally:
                stream.close()
        summary.signum = stop.signum
    except (KeyboardInterrupt, Terminated) as e:  # the runs in flight dropped, the finished kept
        summary.signum = e.signum if isinstance(e, Terminated) else signal.SIGINT
    progress.finish("stopped" if summary.signum else "finished")
    return [r for i in sorted(records) for r in records[i]], summary


def run_experiment(
    name: str,
    sizes=None,
    repeats: int = 5,
    seed: int = 0,
    kind: str | None = None,
    reference_cap: int | None = None,
    progress: bool = False,
    **config,
) -> list[dict]:
    """Run one experiment of EXPERIMENTS ("heuristics", "init" or "scale") and return its records
    (plain dicts, the schema of tmaze.records.record; one per run). `sizes` defaults to the paper's,
    `config` holds LearnConfig values on top of the experiment's preset (what the experiment
    varies stays its own); `reference_cap` also runs the numpy reference, capped at that many
    moves; `progress` prints a progress line on stderr. A Ctrl-C returns the finished runs."""
    specs = plan((name,), sizes=sizes, repeats=repeats, seed=seed, overrides=config, kind=kind)
    line = SweepProgress(ProgressLine(name, quiet=not progress))
    return run_specs(specs, progress=line, reference_cap=reference_cap)[0]


def figure3(sizes=None, repeats: int = 5, **options) -> list[dict]:
    """The paper's Figure 3 (the four heuristics, fixed start, Table I): the records of
    run_experiment("heuristics")."""
    return run_experiment("heuristics", sizes=sizes, repeats=repeats, **options)


def figure4(sizes=None, repeats: int = 5, **options) -> list[dict]:
    """The paper's Figure 4 (fixed vs varied start, Table II): run_experiment("init")."""
    return run_experiment("init", sizes=sizes, repeats=repeats, **options)


def scale(sizes=None, repeats: int = 1, **options) -> list[dict]:
    """Seconds to full coverage of big perfect mazes, with and without replay: the records of
    run_experiment("scale")."""
    return run_experiment("scale", sizes=sizes, repeats=repeats, **options)
