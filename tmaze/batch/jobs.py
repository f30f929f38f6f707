"""Jobs of a sweep: one learning run each, named by a job_id that says what changes its result.

A job's `job_id` hashes the maze digest (its grid, start and goal, not its file name) and the
resolved LearnConfig, learner seed included, but not `threads` (how many cores run it is an
execution setting). Shards split jobs by job_id alone, so every host agrees on them.
"""

import hashlib
import json
import os
from dataclasses import dataclass, field, replace

from tmaze.core.config import config_dict
from tmaze.core.errors import TmazeError


@dataclass(frozen=True)
class Job:
    """One learning run of a sweep: a maze, a resolved config (learner seed included)."""

    job_id: str
    maze: object
    """A tmaze.core.maze.Maze."""
    maze_meta: dict
    """records.maze_info(...) of the maze: source, path or generator and seed, size, digest."""
    config: object
    """A tmaze.core.config.LearnConfig, as the spec resolves it (threads 0 unless the spec sets
    them)."""
    repeat: int
    varied: dict = field(default_factory=dict)
    """The crossed config values of this job (for listings and records)."""
    experiment: str = "batch"
    """The spec's name: groups the records in `tmaze report`'s tables."""
    timeout_s: float = 0.0
    """Wall-clock seconds after which the job fails (compilation included); 0 = none."""
    labels: dict | None = None
    """The fields its record gets beside the run's own, when not a spec's (job_id, experiment,
    variant, row, size, repeat, varied, status): a built-in experiment's (tmaze bench) keep the
    names its records have always had."""

    @property
    def variant(self) -> str:
        """Table column of `tmaze report`: the crossed values (the heuristic when none is)."""
        if not self.varied:
            return self.config.heuristic
        return "/".join(str(v) for v in self.varied.values())

    @property
    def row(self) -> str:
        """Table row: the size of a generated maze, the file name of a file."""
        path = self.maze_meta.get("path")
        return os.path.basename(path) if path else str(self.maze.height)

    def describe(self) -> str:
        parts = [f"{k}={v}" for k, v in self.varied.items()]
        return " ".join(
            [self.maze_meta.get("path") or self.maze.source, *parts, f"seed={self.config.seed}"]
        )

    def payload(self, threads: int | None = None) -> dict:
        """What a worker needs, as plain data (numpy array, dicts): no engine objects."""
        config = config_dict(self.config)
        if threads is not None and not config["threads"]:
            config["threads"] = int(threads)
        return {
            "job_id": self.job_id,
            "grid": self.maze.grid,
            "start": tuple(self.maze.start),
            "goal": tuple(self.maze.goal),
            "source": self.maze.source,
            "maze_meta": self.maze_meta,
            "config": config,
            "timeout_s": self.timeout_s,
            "extra": self.record_labels(),
        }

    def record_labels(self) -> dict:
        """What the job's record says beside the run's own fields (`status` "ok" unless the run
        failed: a failed record keeps its own)."""
        if self.labels is not None:
            return dict(self.labels)
        return {
            "job_id": self.job_id,
            "experiment": self.experiment,
            "variant": self.variant,
            "row": self.row,
            "size": self.maze.height,
            "repeat": self.repeat,
            "varied": dict(self.varied),
            "status": "ok",
        }


@dataclass(frozen=True)
class Spec:
    path: str
    output: str
    """Results file (the spec's `output` relative to the spec's folder, else SPEC with .jsonl)."""
    jobs: list
    hosts: tuple = ()
    """The spec's `hosts = [...]` (tmaze.batch.hosts.Host): where `tmaze batch` runs it over SSH
    unless the command line says otherwise."""


def job_id(maze_digest: str, config) -> str:
    """A stable name for (maze, config): 16 hex digits of a SHA-256 over canonical JSON. `threads`
    is not part of it (an execution setting; see the module docstring)."""
    condition = {k: v for k, v in config_dict(config).items() if k != "threads"}
    text = json.dumps({"maze": maze_digest, "config": condition}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def parse_shard(text: str) -> tuple[int, int]:
    """`K/N` (1 <= K <= N) as (K, N); TmazeError otherwise."""
    try:
        k, n = (int(part) for part in text.split("/"))
    except ValueError:
        raise TmazeError(f"--shard {text!r}: expected K/N, e.g. 1/3") from None
    if not 1 <= k <= n:
        raise TmazeError(f"--shard {text!r}: K must be in 1..N")
    return k, n


def shard(spec: Spec, k: int, n: int) -> Spec:
    """The K-th of N disjoint parts of the jobs, chosen by job_id alone: every host that runs the
    same spec with the same N gets the same split, whatever the order of the spec's lists."""
    jobs = [j for j in spec.jobs if int(j.job_id, 16) % n == k - 1]
    return replace(spec, jobs=jobs)


def pending_jobs(jobs, records) -> list:
    recorded = {r["job_id"] for r in records}
    return [j for j in jobs if j.job_id not in recorded]


def list_jobs(spec: Spec, records=()) -> list[str]:
    """`--dry-run` lines, tab-separated: job_id, state (todo, done, failed), maze, the crossed
    config values, seed."""
    state = {}
    for r in records:
        state[r["job_id"]] = "failed" if r.get("status") == "failed" else "done"
    out = []
    for job in spec.jobs:
        varied = " ".join(f"{k}={v}" for k, v in job.varied.items()) or "-"
        maze = job.maze_meta.get("path") or job.maze.source
        out.append(
            "\t".join(
                [job.job_id, state.get(job.job_id, "todo"), maze, varied, f"seed={job.config.seed}"]
            )
        )
    return out
