"""Many learning runs through the packed engine: a list of (maze, config) jobs in, each run's
RunStats out as soon as it ends.

A run's result is a pure function of its maze and config (seed included): the same whatever the
thread count, the other runs packed with it or the machine. Jobs are grouped by what the kernels
compile in (exact vs float values); everything else is a per-run value, so a sweep compiles once
per group (and Taichi's offline cache makes that fast in a fresh process).

    sweep = PackedRuns([RunRequest(maze, config) for ...], threads=2)
    for done in sweep.run():
        print(done.index, done.result.moves)
    sweep.compile_time_s

Timings: a packed run shares its launches with other runs, so its `learning_time_s` is its share
of the thread time of every launch it took part in, in proportion to the moves it made there; its
`compile_time_s` is 0 (the sweep's compile time is `PackedRuns.compile_time_s`).
"""

import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from tmaze.core import metrics
from tmaze.core.config import check_memory, memory_needed, resolve_agents
from tmaze.core.errors import TmazeError
from tmaze.core.maze import Maze
from tmaze.core.metrics import scores
from tmaze.engine import readings
from tmaze.engine.packed import PackedEngine, PackedRun
from tmaze.learning.learner import (
    LearnConfig,
    Progress,
    RunStats,
    engine_params,
    epsilon,
    finished_run,
    validate,
)

CELLS_IN_FLIGHT = 2**24
"""Cells of the runs in flight at most (about 300 MB of values and masks): big mazes pack fewer."""


@dataclass(frozen=True)
class RunRequest:
    maze: Maze
    config: LearnConfig
    timeout_s: float = 0.0
    """Wall seconds after which the run is given up (stop_reason "timed_out"), counted from when
    it joins the engine; 0 = none. A kill timer: a run that ends in time is the same run."""


@dataclass(frozen=True)
class Finished:
    """A finished run: its position in the job list, the job, the result, the learned arrays."""

    index: int
    job: RunRequest
    result: RunStats
    value: np.ndarray
    """(H * W * 4,) the engine's values (see tmaze.engine): D in exact mode, else Q."""
    mask: np.ndarray
    """(H * W,) uint8 actions left."""

    def policy(self):
        """The learned policy (see tmaze.learning.policy)."""
        from tmaze.learning.policy import Policy

        m = self.job.maze
        return Policy(
            value=self.value.reshape(m.height, m.width, 4).copy(),
            mask=self.mask.reshape(m.height, m.width).copy(),
            exact=self.result.config.exact,
            maze_digest=m.digest(),
            config=self.result.config,
        )


def packed_config(config: LearnConfig) -> LearnConfig:
    """The config a packed run records: agents made concrete, one thread (a run is advanced by
    one thread at a time, whatever the sweep's threads)."""
    return replace(resolve_agents(config), threads=1)


def unpackable(config: LearnConfig) -> str | None:
    """Why the packed engine cannot run this config, or None when it can: only a time limit,
    whose result depends on the machine's speed by definition."""
    if config.time_limit_s:
        return "a time limit (a result that depends on the machine's speed)"
    return None


def packed_run(
    maze: Maze, config: LearnConfig, shortest: int | None = None, reachable: int = 0
) -> PackedRun:
    """A packed_config's run on a maze, as the engine takes it; `shortest` (the BFS shortest path
    length) serves `until optimal`, `reachable` (cells but the goal that can reach it) `until
    covered`."""
    w = maze.width
    return PackedRun(
        np.asarray(maze.grid),
        maze.start[0] * w + maze.start[1],
        maze.goal[0] * w + maze.goal[1],
        engine_params(config),
        until=config.until,
        shortest=shortest,
        reachable=reachable,
    )


def warm_up(threads: int, exact_modes) -> float:
    """Start Taichi on `threads` threads (0 = all cores) and compile the packed kernel and the
    readings for each of `exact_modes` (True: exact values, False: float) on a tiny run, before
    the sweep's mazes exist (they may be made meanwhile in another process); returns the compile
    seconds. A PackedRuns in this process then finds its kernels compiled."""
    maze = Maze(np.pad(np.ones((1, 3), np.uint8), 1), (1, 1), (1, 3))
    seconds = 0.0
    for exact in sorted(set(exact_modes)):
        engine = PackedEngine(threads or os.cpu_count() or 1)
        engine.add(packed_run(maze, LearnConfig(alpha=1.0 if exact else 0.5, agents=1)))
        t = time.perf_counter()
        engine.launch(0)
        seconds += time.perf_counter() - t
    return seconds


class InFlight:
    """A job in flight: its position in the job list (`index`), its `run` (a
    tmaze.engine.packed.PackedRun: counters and values through its methods), the `config` it
    records, and its share of the launches' time so far (`learning_time_s`)."""

    def __init__(self, index: int, job: RunRequest, config: LearnConfig, run, shortest):
        self.index, self.job, self.config, self.run = index, job, config, run
        self.shortest = shortest
        self.learning_time_s = 0.0
        self.started = time.monotonic()

    def timed_out(self) -> str | None:
        t = self.job.timeout_s
        return "timed_out" if t and time.monotonic() - self.started > t else None


class PackedRuns:
    """Learn every job with the packed engine on `threads` threads (0 = all cores), at most
    `in_flight` runs per launch (default 64 per thread), launches of about `chunk_s` seconds;
    runs start biggest maze first.
    `shortest`: {maze digest: shortest path length} known already (each other maze gets one BFS
    for all its jobs)."""

    def __init__(
        self, jobs, threads: int = 0, in_flight: int = 0, chunk_s: float = 0.1, shortest=None
    ):
        self.jobs = list(jobs)
        for job in self.jobs:
            validate(job.config)
            why = unpackable(job.config)
            if why is not None:
                raise TmazeError(
                    f"the packed engine does not run {why}: the asynchronous one does "
                    "(tmaze train without --deterministic)"
                )
        if (
            self.jobs
        ):  # one check, for the run that needs the most (reading meminfo per job is slow)
            biggest = max(self.jobs, key=lambda j: memory_needed(j.config, j.maze.grid.size))
            check_memory(biggest.config, biggest.maze.grid.size)
        self.threads = threads or os.cpu_count() or 1
        self.max_in_flight = in_flight or 64 * self.threads
        self.chunk_s = chunk_s
        self.compile_time_s = 0.0
        """Compilation (or loading from Taichi's cache) of every group, once."""
        self.learning_time_s = 0.0
        """Wall seconds spent in launches."""
        self.moves = 0
        self._shortest: dict = dict(shortest or {})
        self._reachable: dict = {}
        self._slots: list[InFlight] = []
        self._compiled: dict = {}
        self._cancelled = False

    def cancel(self) -> None:
        """End the runs in flight after the current launch (stop_reason "cancelled") and start
        no other."""
        self._cancelled = True

    def in_flight(self) -> list[InFlight]:
        """The runs in flight after the last launch."""
        return list(self._slots)

    def progress(self) -> list[tuple[int, float]]:
        """(job index, fraction of its episode budget started) of every run in flight."""
        return [
            (s.index, min(1.0, s.run.episodes_started() / max(1, s.config.episodes)))
            for s in self._slots
        ]

    def run(self, ticks: bool = False) -> Iterator[Finished]:
        """Yield every job's Finished as its run ends (not in job order); with `ticks`, also
        None after every launch (a caller's chance to report progress)."""
        for exact in (True, False):
            group = [(i, j) for i, j in enumerate(self.jobs) if j.config.exact == exact]
            if group and not self._cancelled:
                yield from self._run_group(PackedEngine(self.threads), group, ticks)

    def _run_group(self, engine, group, ticks: bool) -> Iterator[Finished | None]:
        # Biggest mazes first, in job order among equals (pop takes the last): a run is advanced
        # by one thread, so a long one started late leaves the other threads idle at the end (in
        # sizes 10:55, two runs of 53 x 53 and 54 x 54 make 0.49 G of the 1.7 G moves); small
        # runs last fill the threads to the end.
        pending = sorted(group, key=lambda ij: (ij[1].maze.grid.size, -ij[0]))
        self._slots = []
        self._cells = 0  # of the runs in flight
        rate = 20e6  # moves/s until launches say better (a low guess)
        while pending or self._slots:
            while pending and self._room_for(pending[-1][1]) and not self._cancelled:
                self._slots.append(self._slot(*pending.pop()))
                engine.add(self._slots[-1].run)
                self._cells += self._slots[-1].run.cells
            if self._cancelled:
                pending = []
            if not self._compiled.get(engine.compiled()):
                t = time.perf_counter()
                engine.launch(0)
                self.compile_time_s += time.perf_counter() - t
                self._compiled[engine.compiled()] = True
            per_round = engine.round_moves([s.run for s in self._slots])
            rounds = int(np.clip(rate * self.chunk_s / per_round, 1, 2**30))
            rate = self._launch(engine, rounds, rate)
            yield from self._end_runs(engine)
            if ticks:
                yield None

    def _end_runs(self, engine) -> Iterator[Finished]:
        """Yield the Finished of every run in flight that ended (all of them once cancelled),
        their outcomes read in one launch, and keep the others in flight; a cancel() during the
        yields ends those too."""
        cancelled = self._cancelled
        ended, still = [], []
        for s in self._slots:
            reason = "cancelled" if cancelled else s.run.stop_reason() or s.timed_out()
            (still if reason is None else ended).append((s, reason))
        self._slots = [s for s, _ in still]
        if not ended:
            return
        outcomes = engine.outcomes([s.run for s, _ in ended])
        for (s, reason), (path_length, covered) in zip(ended, outcomes, strict=True):
            yield self._finished(s, reason, path_length, covered)
            engine.remove(s.run)
            self._cells -= s.run.cells
        if self._cancelled and not cancelled:
            yield from self._end_runs(engine)

    def _room_for(self, job: RunRequest) -> bool:
        """Another run fits: fewer than `in_flight` runs, and their cells within CELLS_IN_FLIGHT
        (big mazes: about 17 bytes a cell), or no run at all."""
        if not self._slots:
            return True
        fits = self._cells + job.maze.grid.size <= CELLS_IN_FLIGHT
        return len(self._slots) < self.max_in_flight and fits

    def _launch(self, engine, rounds: int, rate: float) -> float:
        """One launch over the slots in flight; shares its thread time out among the runs by the
        moves each made. Returns the new estimate of the moves/s."""
        runs = [s.run for s in self._slots]
        before = engine.moves(runs)
        t = time.perf_counter()
        engine.launch(rounds)
        wall = time.perf_counter() - t
        moved = engine.moves(runs) - before
        total = int(moved.sum())
        self.learning_time_s += wall
        self.moves += total
        if total == 0:
            return rate
        share = wall * min(self.threads, len(self._slots)) / total
        for s, m in zip(self._slots, moved.tolist(), strict=True):
            s.learning_time_s += share * m
        return max(total / wall, rate / 2)

    def _slot(self, index: int, job: RunRequest) -> InFlight:
        c = packed_config(job.config)
        m = job.maze
        key = m.digest()
        if key not in self._shortest or (c.until == "covered" and key not in self._reachable):
            d = metrics.bfs_distances(m.grid, m.goal)  # one BFS for all the jobs of a maze
            self._shortest.setdefault(key, metrics.shortest_path_length(m, d))
            self._reachable[key] = int(metrics.reachable_mask(m, d).sum()) - 1
        run = packed_run(m, c, self._shortest[key], self._reachable.get(key, 0))
        return InFlight(index, job, c, run, self._shortest[key])

    def _finished(self, s: InFlight, reason: str, path_length, covered: int) -> Finished:
        """The Finished of a run that ended, its outcome read (PackedEngine.outcomes)."""
        run, c, maze = s.run, s.config, s.job.maze
        value, mask = run.values(), run.mask.copy()
        coverage = readings.coverage_pct(covered, maze.free_cells)
        result = finished_run(
            c,
            episodes=run.episodes_started(),
            moves=run.moves(),
            learning_time_s=s.learning_time_s,
            compile_time_s=0.0,
            path_length=path_length,
            shortest=s.shortest,
            coverage_pct=coverage,
            pruned=run.pruned(),
            stop_reason=reason,
            threads=1,
            engine="packed",
        )
        return Finished(s.index, s.job, result, value, mask)


class PackedLearner:
    """One run through the packed engine behind the Learner's interface (run, cancel, result,
    policy): bit-reproducible whatever its agents and the machine (`tmaze train --deterministic`).
    Its compile time is its result's."""

    def __init__(self, maze: Maze, config: LearnConfig):
        self.maze = maze
        self.config = packed_config(config)
        self._sweep = PackedRuns(
            [RunRequest(maze, config)], threads=1
        )  # one run: one thread advances it
        self._done: Finished | None = None
        w = maze.width
        self._start = maze.start[0] * w + maze.start[1]

    def cancel(self) -> None:
        self._sweep.cancel()

    def run(self, chunk_s: float = 0.05, coverage: bool = False, snapshot: bool = False):
        """Progress after every launch of about `chunk_s` seconds, as Learner.run (no snapshots;
        coverage before the end only where the run counts its valued cells: frontier starts,
        until covered)."""
        self._sweep.chunk_s = chunk_s
        for item in self._sweep.run(ticks=True):
            if item is not None:
                self._done = item
            elif self._done is None:
                yield self._progress(self._sweep.in_flight()[0])
        r = self.result()
        yield Progress(
            episode=r.episodes,
            episodes_total=self.config.episodes,
            moves=r.moves,
            elapsed_s=r.learning_time_s,
            moves_per_s=r.moves_per_s,
            epsilon=self._epsilon(r.episodes),
            solved=r.solved,
            pruned_actions=r.pruned_actions,
            coverage_pct=r.coverage_pct,
            path_length=r.path_length,
            done=True,
        )

    def _epsilon(self, episodes: int) -> float:
        return epsilon(self.config, max(0, episodes - 1))

    def _progress(self, slot: InFlight) -> Progress:
        run, c, s = slot.run, self.config, self._start
        episodes = min(run.episodes_started(), c.episodes)
        row = metrics.masked_scores(scores(run.values(s, 1), c.exact), run.mask[s : s + 1])
        t = slot.learning_time_s
        return Progress(
            episode=episodes,
            episodes_total=c.episodes,
            moves=run.moves(),
            elapsed_s=t,
            moves_per_s=run.moves() / t if t > 0 else 0.0,
            epsilon=self._epsilon(episodes),
            solved=bool(np.isfinite(row).any()),
            pruned_actions=run.pruned(),
            coverage_pct=self._coverage(run),
        )

    def _coverage(self, run) -> float | None:
        """Exact mode, a run that counts its valued cells: a cell is covered once it has a value."""
        valued = run.valued_cells()
        if valued is None or not self.config.exact or self.maze.free_cells < 2:
            return None
        return readings.coverage_pct(valued, self.maze.free_cells)

    def result(self) -> RunStats:
        if self._done is None:
            raise RuntimeError("result() before run() finished")
        return replace(self._done.result, compile_time_s=self._sweep.compile_time_s)

    def policy(self):
        if self._done is None:
            raise RuntimeError("policy() before run() finished")
        return self._done.policy()
