"""The packed engine: one kernel launch advances many independent learning runs.

Every run has its own slices of flat buffers (mazes of any size share them through offsets): values,
mask, start cells, agents and their random streams, counters. A worker thread claims a whole run and
advances it alone: its agents take turns in a fixed order, QUANTUM moves each, so a run's result
is a pure function of (maze, config, seed), whatever the threads, the packing or the machine.
Threads parallelise across runs. The per-move semantics are the asynchronous engine's: the same
@ti.funcs (tmaze.engine.funcs), the same random stream per agent, the same encoding of values.

The switches (dead-end pruning, greedy stop, varied start, tie-break, stop when solved) are
per-run values: pruning picks one of the kernel's two move loops per episode, the others cost a
predictable branch. Only exact vs float values (the values' dtype) is compiled in.
This module is numpy only; the kernel (tmaze.engine.packed_kernels) is imported when an engine
is made.
"""

import numpy as np

from tmaze.core.metrics import UNKNOWN, initial_mask
from tmaze.engine import runtime
from tmaze.engine.async_engine import EngineParams, agent_seeds, wall_values
from tmaze.engine.layout import N_COUNTERS, POS
from tmaze.engine.packed_layout import (
    AGENT_OFF,
    CELL_OFF,
    DEADEND,
    DONE,
    GREEDY,
    N_AGENTS,
    N_STARTS,
    START_OFF,
    STOP_SOLVED,
    TIE_FIRST,
    VARIED,
)


class PackedRun:
    """One run of the packed engine: its initial numpy state until a PackedEngine takes it, then
    a row of the engine's flat buffers. The arguments are Engine's (params.threads is not used: one
    thread advances a run); `stop_solved` ends the run as soon as Q(start) has a value, as
    `until solved`."""

    def __init__(self, grid, start: int, goal: int, params: EngineParams, stop_solved: bool):
        p = params
        h, w = grid.shape
        self.exact = p.exact
        self.cells = h * w
        free = np.asarray(grid, dtype=bool).ravel()
        starts = np.flatnonzero(free & (np.arange(h * w) != goal)).astype(np.int32)
        agent_i32 = np.zeros((p.agents, 5), np.int32)
        agent_i32[:, POS] = start
        mask = initial_mask(grid)
        value = wall_values(mask, self.exact)  # the kernel reads a cell's actions from its values
        flags = (
            DEADEND * p.deadend
            | GREEDY * p.greedy
            | VARIED * (p.start_mode == "varied")
            | TIE_FIRST * p.tie_first
            | STOP_SOLVED * stop_solved
        )
        self.initial = {
            "value": value,
            "mask": mask,
            "starts": starts,
            "agent_i32": agent_i32,
            "agent_i64": np.zeros((p.agents, 2), np.int64),
            "agent_eps": np.zeros(p.agents, np.float64),
            "rng": agent_seeds(p.seed, p.agents),  # the async engine's streams, agent for agent
            "run_i32": np.array(
                [[0, 0, starts.size, 0, p.agents, w, start, goal, flags]], np.int32
            ),
            "run_i64": np.array([[p.episodes, p.max_moves]], np.int64),
            "run_f64": np.array(
                [[p.gamma, p.alpha, p.reward, p.eps_min, p.eps_max, p.decay]], np.float64
            ),
            "counters": np.zeros((1, N_COUNTERS), np.int64),
        }
        self.agents = p.agents
        self.engine = None
        self.row = -1

    def counter(self, index: int) -> int:
        return int(self.engine.flat["counters"][self.row, index])

    def values(self, first: int = 0, cells: int | None = None) -> np.ndarray:
        """A copy of the run's values of `cells` cells from cell `first` (all by default), walls
        (non-actions and pruned ones) as not learned: UNKNOWN in exact mode, else 0."""
        at = self.engine.flat["run_i32"][self.row, CELL_OFF] + first
        n = self.cells - first if cells is None else cells
        raw = self.engine.flat["value"][4 * at : 4 * (at + n)]
        return np.minimum(raw, UNKNOWN) if self.exact else np.maximum(raw, 0.0)

    @property
    def mask(self) -> np.ndarray:
        at = self.engine.flat["run_i32"][self.row, CELL_OFF]
        return self.engine.flat["mask"][at : at + self.cells]


_FIELDS = (
    "value",
    "mask",
    "starts",
    "agent_i32",
    "agent_i64",
    "agent_eps",
    "rng",
    "run_i32",
    "run_i64",
    "run_f64",
    "counters",
)
_OFFSET_OF = {"mask": CELL_OFF, "starts": START_OFF, "agent_i32": AGENT_OFF}
"""run_i32 columns that say where a run's slice of a buffer begins."""


class PackedEngine:
    """Flat buffers for a changing set of PackedRuns (all exact, or all float), advanced together
    by `launch`. Runs are appended into spare capacity; a removed run's row is only skipped (it
    is done) until the buffers fill up, then the live runs are copied into new ones."""

    def __init__(self, threads: int):
        runtime.init(threads)
        from tmaze.engine import packed_kernels  # defines the kernel: taichi must be there

        self.threads = threads
        self._kernel = packed_kernels.run_packed
        self.runs: list = []
        """Row r of the buffers holds runs[r] (None once removed)."""
        self.flat: dict = {}
        self._used: dict = {}
        self._claim = np.zeros(1, np.int32)

    def add(self, run) -> None:
        if not self.flat or any(
            self._used[n] + len(run.initial[n]) > len(self.flat[n]) for n in _FIELDS
        ):
            self._repack(extra=run)
        at = {}
        for name in _FIELDS:
            src = run.initial[name]
            at[name] = self._used[name]
            self.flat[name][at[name] : at[name] + len(src)] = src
            self._used[name] += len(src)
        row = at["run_i32"]
        for name, col in _OFFSET_OF.items():
            self.flat["run_i32"][row, col] = at[name]
        run.engine, run.row, run.initial = self, row, None
        self.runs.append(run)

    def remove(self, run) -> None:
        """Forget a run (its row is skipped from now on); its arrays are read before this."""
        self.flat["counters"][run.row, DONE] = 1
        self.runs[run.row] = None

    def _repack(self, extra) -> None:
        """New buffers with room for twice the live runs and `extra`; the live runs move there."""
        live = [r for r in self.runs if r is not None]
        sizes = {n: len(extra.initial[n]) for n in _FIELDS}
        old = self.flat
        for r in live:
            for n in _FIELDS:
                sizes[n] += self._extent(r, n)[1]
        new = {}
        for n in _FIELDS:
            proto = extra.initial[n]
            new[n] = np.zeros((2 * sizes[n] + 8,) + proto.shape[1:], proto.dtype)
        new["counters"][:, DONE] = 1  # rows not in use are skipped by the kernel
        used = dict.fromkeys(_FIELDS, 0)
        at = {}
        for row, r in enumerate(live):
            for n in _FIELDS:
                start, length = self._extent(r, n)
                new[n][used[n] : used[n] + length] = old[n][start : start + length]
                at[n] = used[n]
                used[n] += length
            for n, col in _OFFSET_OF.items():  # after run_i32 itself was copied
                new["run_i32"][row, col] = at[n]
            r.row = row
        self.flat, self._used, self.runs = new, used, live

    def _extent(self, run, name) -> tuple[int, int]:
        """(first index, length) of a run's slice of buffer `name`."""
        meta = self.flat["run_i32"][run.row]
        if name in ("run_i32", "run_i64", "run_f64", "counters"):
            return run.row, 1
        if name in ("agent_i32", "agent_i64", "agent_eps", "rng"):
            return int(meta[AGENT_OFF]), int(meta[N_AGENTS])
        if name == "starts":
            return int(meta[START_OFF]), int(meta[N_STARTS])
        scale = 4 if name == "value" else 1
        return scale * int(meta[CELL_OFF]), scale * run.cells

    def launch(self, rounds: int) -> None:
        """Advance every run not done by up to `rounds` turns of each of its agents (rounds = 0
        compiles and moves nothing)."""
        if not self.flat:
            return
        self._claim[0] = 0
        fl = self.flat
        live = sum(r is not None for r in self.runs)
        self._kernel(
            fl["value"],
            fl["mask"],
            fl["starts"],
            fl["agent_i32"],
            fl["agent_i64"],
            fl["agent_eps"],
            fl["rng"],
            fl["run_i32"],
            fl["run_i64"],
            fl["run_f64"],
            fl["counters"],
            self._claim,
            max(1, min(self.threads, live)),
            int(rounds),
            self.exact,
        )

    @property
    def exact(self) -> bool:
        return self.flat["value"].dtype == np.int32
