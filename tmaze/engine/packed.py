"""The packed engine: one kernel launch advances many independent learning runs.

Every run has its own slices of flat buffers (mazes of any size share them through offsets): values,
mask, start cells, agents and their random streams, counters. A worker thread claims a whole run and
advances it alone: its agents take turns in a fixed order, QUANTUM moves each, so a run's result
is a pure function of (maze, config, seed), whatever the threads, the packing or the machine.
Threads parallelise across runs. The per-move and per-episode semantics are the asynchronous
engine's: the same @ti.funcs (tmaze.engine.funcs, tmaze.engine.episodes), the same random stream
per agent, the same encoding of values.

Every option but a time limit runs here. The switches (dead-end pruning, greedy stop, start mode,
tie-break, replay, the `until` rule) are per-run values: pruning, or replay and frontier
tracking, pick one of the kernel's three move loops per episode, the others cost a predictable
branch; until optimal and covered and an empty frontier are checked after every round of a run's
agents' turns. Only exact vs float values (the values' dtype) is compiled in.
This module is numpy only; the kernel (tmaze.engine.packed_kernels) is imported when an engine
is made.
"""

import numpy as np

from tmaze.engine import runtime
from tmaze.engine.async_engine import EngineParams, run_arrays, wall_values
from tmaze.engine.layout import (
    AGENT_OFF,
    BASE,
    COVER_TARGET,
    DEADEND,
    DONE,
    EXTRAS,
    FLAGS,
    GREEDY,
    MOVES,
    N_AGENTS,
    N_STARTS,
    NEXT_EPISODE,
    PRUNED,
    QUANTUM,
    REPLAY,
    RESPAWN,
    SHORTEST,
    START_OFF,
    STOP,
    STOP_COVERED,
    STOP_OPTIMAL,
    STOP_REASONS,
    STOP_SOLVED,
    TIE_FIRST,
    TRACK,
    TRAIL_K,
    TRAIL_OFF,
    VALUED_CELLS,
    Compiled,
    reported,
)

UNTIL_FLAGS = {"budget": 0, "solved": STOP_SOLVED, "optimal": STOP_OPTIMAL, "covered": STOP_COVERED}


class PackedRun:
    """One run of the packed engine: its initial numpy state until a PackedEngine takes it, then
    a row of the engine's flat buffers. The arguments are Engine's (params.threads is not used: one
    thread advances a run), and the run's stop rule: `until` (budget, solved, optimal, covered),
    with `shortest` (the BFS shortest path length, None when the goal is out of reach: optimal
    never holds) and `reachable` (the cells but the goal that can reach it: covered holds once
    they all have a value)."""

    def __init__(
        self,
        grid,
        start: int,
        goal: int,
        params: EngineParams,
        until: str = "budget",
        shortest: int | None = None,
        reachable: int = 0,
    ):
        p = params
        h, w = grid.shape
        self.exact = p.exact
        self.cells = h * w
        frontier = p.start_mode == "frontier"
        if until == "optimal" and shortest is None:
            until = "budget"  # never holds: the budget ends the run
        track = frontier or until == "covered"
        k = p.trail_length if p.replay else 0
        arrays = run_arrays(grid, start, goal, p, 1, track, k, all_seen=True)
        arrays["run_i32"][0, [FLAGS, SHORTEST]] = (
            DEADEND * p.deadend
            | GREEDY * p.greedy
            | TIE_FIRST * p.tie_first
            | REPLAY * p.replay
            | RESPAWN * p.respawn
            | TRACK * track
            | UNTIL_FLAGS[until],
            -1 if shortest is None else shortest,
        )
        arrays["run_i64"][0, COVER_TARGET] = reachable
        # the kernel reads a cell's actions from its values
        arrays["value"] = wall_values(arrays["mask"], self.exact)
        self.initial = arrays
        self.agents = p.agents
        self.engine = None
        self.row = -1

    def _counter(self, column: int) -> int:
        return int(self.engine.flat["run_i64"][self.row, column])

    def episodes_started(self) -> int:
        """Episodes claimed so far (may pass the budget by the agents' claims)."""
        return self._counter(NEXT_EPISODE)

    def moves(self) -> int:
        return self._counter(MOVES)

    def pruned(self) -> int:
        """Actions removed by dead-end pruning."""
        return self._counter(PRUNED)

    def valued_cells(self) -> int | None:
        """Cells but the goal with a value, where the run counts them (frontier starts, until
        covered); None elsewhere."""
        if not self.engine.flat["run_i32"][self.row, FLAGS] & TRACK:
            return None
        return self._counter(VALUED_CELLS)

    def done(self) -> bool:
        """No agent has an episode left (or the engine let the run go)."""
        return bool(self._counter(DONE))

    def stop_reason(self) -> str | None:
        """Why a done run ended: budget, greedy, solved, optimal, covered or frontier_empty (None
        while it runs)."""
        if not self.done():
            return None
        return STOP_REASONS.get(self._counter(STOP), "budget")

    def values(self, first: int = 0, cells: int | None = None) -> np.ndarray:
        """A copy of the run's values of `cells` cells from cell `first` (all by default), walls
        (non-actions and pruned ones) as not learned: UNKNOWN in exact mode, else 0."""
        at = self.engine.flat["run_i32"][self.row, BASE] + first
        n = self.cells - first if cells is None else cells
        raw = self.engine.flat["value"][4 * at : 4 * (at + n)]
        return reported(raw, self.exact)

    @property
    def mask(self) -> np.ndarray:
        at = self.engine.flat["run_i32"][self.row, BASE]
        return self.engine.flat["mask"][at : at + self.cells]


_FIELDS = (
    "value",
    "mask",
    "lists",
    "seen",
    "agent_i32",
    "agent_i64",
    "trail",
    "run_i32",
    "run_i64",
    "run_f64",
)
_OFFSET_OF = {"mask": BASE, "lists": START_OFF, "agent_i32": AGENT_OFF, "trail": TRAIL_OFF}
"""run_i32 columns that say where a run's slice of a buffer begins (value and seen: as mask's)."""
_ROWS = ("run_i32", "run_i64", "run_f64")


class PackedEngine:
    """Flat buffers for a changing set of PackedRuns (all exact, or all float), advanced together
    by `launch`. Runs are appended into spare capacity; a removed run's row is only skipped (it
    is done) until the buffers fill up, then the live runs are copied into new ones."""

    def __init__(self, threads: int):
        runtime.init(threads)
        from tmaze.engine import advance, reading_kernels  # define kernels: taichi must be there

        self.threads = threads
        self._kernel = advance.advance
        self._outcomes = reading_kernels.packed_outcomes
        self.runs: list = []
        """Row r of the buffers holds runs[r] (None once removed)."""
        self.flat: dict = {}
        self._used: dict = {}
        self._control = np.zeros(3, np.int64)
        self._extras = False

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
        self._extras |= bool(self.flat["run_i32"][row, FLAGS] & EXTRAS)
        run.engine, run.row, run.initial = self, row, None
        self.runs.append(run)

    def remove(self, run) -> None:
        """Forget a run (its row is skipped from now on); its arrays are read before this."""
        self.flat["run_i64"][run.row, DONE] = 1
        self.runs[run.row] = None

    def moves(self, runs) -> np.ndarray:
        """Moves so far of each of `runs`."""
        return self.flat["run_i64"][[r.row for r in runs], MOVES]

    def round_moves(self, runs) -> int:
        """Moves of one round of `runs` at most: each agent takes up to QUANTUM moves a turn."""
        return QUANTUM * sum(r.agents for r in runs)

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
        new["run_i64"][:, DONE] = 1  # rows not in use are skipped by the kernel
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
        if name in _ROWS:
            return run.row, 1
        if name in ("agent_i32", "agent_i64"):
            return int(meta[AGENT_OFF]), int(meta[N_AGENTS])
        if name == "trail":
            return int(meta[TRAIL_OFF]), int(meta[N_AGENTS]) * int(meta[TRAIL_K])
        if name == "lists":
            track = bool(meta[FLAGS] & TRACK)
            return int(meta[START_OFF]), int(meta[N_STARTS]) + run.cells * track
        scale = 4 if name == "value" else 1
        return scale * int(meta[BASE]), scale * run.cells

    def launch(self, rounds: int) -> None:
        """Advance every run not done by up to `rounds` turns of each of its agents (rounds = 0
        compiles, the outcomes' kernel too, and moves nothing)."""
        if not self.flat:
            return
        live = sum(r is not None for r in self.runs)
        self._control[:] = 0, max(1, min(self.threads, live)), int(rounds)
        fl = self.flat
        self._kernel(*(fl[n] for n in _FIELDS), self._control, self.compiled())
        if rounds == 0:
            self.outcomes([])

    def outcomes(self, runs) -> list[tuple[int | None, int]]:
        """(greedy path moves from the start, None when it does not reach the goal; cells but
        the goal whose greedy path reaches it) of each of `runs`, by tmaze.engine.readings'
        rule, read in place in one launch. In exact mode a run that counts its valued cells
        gives that count (equal by construction)."""
        fl = self.flat
        rows = np.array([r.row for r in runs], np.int32)
        out = np.full((len(runs), 2), -1, np.int64)
        if self.exact and len(runs):
            tracked = (fl["run_i32"][rows, FLAGS] & TRACK) != 0
            out[tracked, 1] = fl["run_i64"][rows[tracked], VALUED_CELLS]
        largest = max((r.cells for r in runs), default=1) if not self.exact else 1
        state = np.empty(largest, np.uint8)  # float mode's walk marks, zeroed per run
        self._outcomes(fl["value"], fl["mask"], state, fl["run_i32"], rows, out, self.exact)
        return [(None if moves < 0 else moves, covered) for moves, covered in out.tolist()]

    def compiled(self) -> Compiled:
        """What the next launch's kernel compiles in: the values' dtype, and the loop and checks
        of runs that replay, track or stop when optimal once such a run was added (the other
        runs' moves are the same in either kernel)."""
        return Compiled(exact=self.exact, extras=self._extras)

    @property
    def exact(self) -> bool:
        return self.flat["value"].dtype == np.int32
