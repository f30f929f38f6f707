"""Sweeps run unattended: a spec (TOML or JSON) -> jobs -> one JSON record per job in a JSONL file.

One job per module:
- jobs: a job and its job_id, lists of jobs, shards;
- spec: parse and validate a spec, expand it into jobs (spec_values: the checks of its values);
- builtin: a spec naming a built-in experiment (tmaze.experiments.paper), and the one conversion of
  planned runs into jobs; experiment_runs: those jobs run to memory (`tmaze bench`, figure3, ...);
- results: the JSONL results file, its lock, its repair, reading it (for resume and report);
- worker: running one job, wherever it runs (timeout, progress, failed records);
- executors: serial, a local process pool, Dask; jobs in, records out as each ends;
- stop: the signals that stop a sweep;
- sweep: the orchestration (resume, retries) and its progress;
- status: `--status`, readable while a sweep runs;
- detach: `--detach`, a sweep in a session of its own;
- hosts, ssh_cluster, on_host: `--hosts`, a Dask cluster over SSH for one sweep (the host forms,
  the cluster and its teardown, the remote processes' side).

The names below are the package's API.
"""

from tmaze.batch.executors import run_dask, run_pool, run_serial, threads_per_worker
from tmaze.batch.jobs import Job, Spec, job_id, list_jobs, parse_shard, pending_jobs, shard
from tmaze.batch.results import ResultsFile, read_report, read_results
from tmaze.batch.runner import Summary, SweepProgress, run_sweep
from tmaze.batch.spec import load_spec, parse_spec
from tmaze.batch.spec_values import MAX_JOBS
from tmaze.batch.status import format_status, sweep_status
from tmaze.batch.stop import Stop
from tmaze.batch.worker import Abandoned, failed_record, run_payload

__all__ = [
    "MAX_JOBS",
    "Abandoned",
    "Job",
    "ResultsFile",
    "Spec",
    "Stop",
    "Summary",
    "SweepProgress",
    "failed_record",
    "format_status",
    "job_id",
    "list_jobs",
    "load_spec",
    "parse_shard",
    "parse_spec",
    "pending_jobs",
    "read_report",
    "read_results",
    "run_dask",
    "run_payload",
    "run_pool",
    "run_serial",
    "run_sweep",
    "shard",
    "sweep_status",
    "threads_per_worker",
]
