"""The engines' arrays: one layout for both schedulers (all threads on one run; one thread per run).

Private to the engine package: the learning layer reads state through engine methods only.

A run is a row of three tables (`run_i32`, `run_i64`, `run_f64`): where its slices of the flat
buffers begin, its parameters and its counters. The asynchronous engine has one row; the packed
engine one per run. Its cells, agents, start cells and trail are slices of flat buffers:

  value[slot(s, a)]  the values (tmaze.engine.funcs), s a global cell index: BASE + r * W + c
  mask[s], seen[s]   actions left; frontier flags (tmaze.engine.frontier)
  lists              per run its start cells, then its frontier buffer (cells local to the run; in
                     the asynchronous engine a segment of the run's cells per worker)
  agent_i32/_i64     one row per agent
  trail              TRAIL_K moves per agent of a run that replays

In `run_i64` the counters of the asynchronous engine are STRIDE entries apart (its threads write
them); in the packed engine's rows they are adjacent (one thread holds a run). Column k of a
row is at k * stride: Compiled.stride says which.
"""

from typing import NamedTuple

import numpy as np

from tmaze.core.metrics import UNKNOWN

# agent_i32 columns
POS, PREV, PHASE, TRAIL_HEAD, TRAIL_LEN = range(5)
AGENT_I32_COLUMNS = 5
# agent phases
NEEDS_EPISODE, IN_EPISODE, FINISHED = 0, 1, 2
# agent_i64 columns (RNG: the u64 random state's bits; THR: the episode's explore threshold's)
EP_MOVES, EPISODE, RNG, THR = range(4)
AGENT_I64_COLUMNS = 4

# run_i32 columns
BASE, START_OFF, N_STARTS, AGENT_OFF, N_AGENTS, WIDTH, START, GOAL = range(8)
FLAGS, START_MODE, TRAIL_OFF, TRAIL_K, SHORTEST, WORKERS, CELLS = range(8, 15)
RUN_I32_COLUMNS = 15
# run_i64 columns: counters, then parameters
NEXT_EPISODE, MOVES, EPISODES_ENDED, PRUNED, STOP, AT_MAX_MOVES, REACHED_GOAL, DONE = range(8)
FRONTIER_LEN, VALUED_CELLS, EPISODES, MAX_MOVES, COVER_TARGET = range(8, 13)
RUN_I64_COLUMNS = 13
# then, in the asynchronous engine's row, WORKER_COLUMNS columns per worker (only that worker's
# thread writes them): its block of claimed episode indices [CLAIM_NEXT, CLAIM_END) and the
# entries of its frontier segment (the first worker's: FRONTIER_LEN)
CLAIM_NEXT, CLAIM_END, SEGMENT_LEN = range(3)
WORKER_COLUMNS = 3
CLAIM_BLOCK = 64
"""Episode indices an asynchronous worker claims from the run's counter at a time (one atomic on
a cache line every worker writes per CLAIM_BLOCK episodes); it hands them to its agents in order,
so one worker's agents run the episodes of one counter."""
# run_f64 columns
GAMMA, ALPHA, REWARD, EPS_MIN, EPS_MAX, DECAY = range(6)
RUN_F64_COLUMNS = 6

# FLAGS bits: per-run switches
DEADEND, GREEDY, TIE_FIRST, REPLAY, RESPAWN, TRACK = 1, 2, 4, 8, 16, 32
"""TRACK: the run keeps the frontier flags and counts its valued cells (frontier starts, `until
covered`)."""
STOP_SOLVED, STOP_OPTIMAL, STOP_COVERED = 64, 128, 256
"""The run's `until` rule (none: the budget)."""
EXTRAS = REPLAY | TRACK | STOP_OPTIMAL
"""Flags a packed run needs Compiled.extras for."""
# STOP values (0: running)
STOPPED_GREEDY, STOPPED_SOLVED, STOPPED_OPTIMAL, STOPPED_COVERED, STOPPED_FRONTIER = range(1, 6)
STOP_REASONS = {
    STOPPED_GREEDY: "greedy",
    STOPPED_SOLVED: "solved",
    STOPPED_OPTIMAL: "optimal",
    STOPPED_COVERED: "covered",
    STOPPED_FRONTIER: "frontier_empty",
}


def worker_column(w: int, k: int) -> int:
    """run_i64's column (before the stride) of worker w's column k."""
    return RUN_I64_COLUMNS + WORKER_COLUMNS * w + k


def frontier_length_column(w: int) -> int:
    """run_i64's column (before the stride) of worker w's frontier entry count: FRONTIER_LEN for
    the first (a packed run's only one), then its SEGMENT_LEN."""
    return FRONTIER_LEN if w == 0 else worker_column(w, SEGMENT_LEN)


STRIDE = 8
"""The asynchronous engine's counters sit 64 bytes apart: the stop flag is read every move, the
others written often."""

BLOCK = 1024
"""A parallel range-for of fewer than ~1024 iterations runs on one thread, so the worker loop runs
over n_workers * BLOCK iterations and only every BLOCK-th one does work (with 512, two workers still
often shared one thread: measured)."""

QUANTUM = 64
"""Moves an agent takes per turn before the next agent of its run (packed) or its worker
(asynchronous) moves: part of a run's semantics."""

START_MODES = ("fixed", "varied", "frontier")
"""Where an episode starts (kernel code = index): the maze's start, uniform over the start cells,
or next to the learned region (tmaze.engine.frontier)."""
FIXED, VARIED, FRONTIER = range(3)

UNLEARNED = 0
"""Exact mode's values as the engines store them: D - UNKNOWN (tmaze.core.metrics), so a value
not learned is 0 and a new run's values are zero pages that nothing fills (the values of an 8001
x 8001 maze are 1 GB; tmaze.engine.pages maps their pages beside Taichi's start). The order of D
and its differences are kept, so the kernels' min and + 1 work on stored values as on D."""
GOAL_D = -int(UNKNOWN)
"""D = 0 (the value of a move into the goal), stored."""
WALL = UNLEARNED + 1
"""Exact mode without pruning (the mask never changes): the value of a non-action, worse than any
learned or unknown one, so a cell's four values alone give its mask and one cache line serves a
step."""
FLOAT_WALL = -1.0
"""The same in float mode (every Q is >= 0; 0 is not learned)."""


def stored(d: np.ndarray) -> np.ndarray:
    """Exact D values (UNKNOWN where not learned) as the engines store them."""
    return np.minimum(np.asarray(d, np.int32), UNKNOWN) - UNKNOWN


def reported(raw: np.ndarray, exact: bool) -> np.ndarray:
    """Stored values as the engines report them, walls (non-actions, pruned ones) as not
    learned: int32 D, UNKNOWN where not learned; or float Q, 0 where not learned."""
    if exact:
        return np.minimum(raw, UNLEARNED) + UNKNOWN
    return np.maximum(raw, 0.0)


class Compiled(NamedTuple):
    """What a kernel compiles in, as one static argument (each combination compiles once). The
    packed engine compiles in only the values' dtype and reads its switches from FLAGS."""

    exact: bool
    stride: int = 1
    """Spacing of run_i64's columns."""
    deadend: bool = False
    greedy: bool = False
    start_mode: int = FIXED
    tie_first: bool = False
    replay: bool = False
    respawn: bool = False
    track: bool = False
    """Frontier flags and valued cells kept (frontier starts, until covered)."""
    per_run: bool = False
    """deadend, replay, respawn and track are read from each run's FLAGS (the packed engine's loop
    for runs that replay or track), not compiled in."""
    extras: bool = False
    """The packed engine holds runs that replay, track or stop when optimal: its kernel holds
    the loop and the checks they need (a kernel without them is smaller and compiles sooner)."""
