"""Readings of a learned state, one rule for both engines: the greedy path from a cell and the
coverage. The asynchronous engine reads its arrays through these functions (and so the Learner);
the packed engine reads the runs that a launch finished in place, in one launch of the same
funcs (PackedEngine.outcomes, for tmaze.learning.many_runs), and its `until optimal` check
walks the same greedy path.

  greedy path   from a cell, follow the first best available action with a value (ties to the
                lowest action index, tmaze.engine.episodes.greedy_next) until the goal, a cell
                without one, or `max_moves` moves; it reaches the goal or it does not (a cycle
                never does: it walks on to `max_moves`)
  coverage      % of free cells other than the goal whose greedy path reaches the goal. In exact
                mode each greedy step goes to a strictly smaller D, so these are the cells with a
                valued available action: a parallel count (or the count a run with frontier
                tracking keeps as it learns, equal by construction). In float mode a serial walk
                that visits each cell at most twice.

Values are the engine's (int32 D in exact mode, float64 Q otherwise; tmaze.engine.funcs), raw
or as the engines hand them out (walls read as not learned): the rules look only at available
actions, so both give the same readings. This module is numpy only; its kernels
(tmaze.engine.reading_kernels, compiled once per values' dtype) are imported at the first
reading, which starts Taichi with one thread if nothing in the process did yet.
"""

import numpy as np

from tmaze.engine import runtime


def is_exact(value: np.ndarray) -> bool:
    """Exact-mode values are int32 D; float mode's are float64 Q."""
    return value.dtype == np.int32


def greedy_path(value, mask, start: int, goal: int, width: int, path: np.ndarray) -> np.ndarray:
    """Cells of the greedy path from `start` (start included), at most len(path) - 1 moves,
    walked into the int32 buffer `path`; a view of it (it ends at the goal when the policy leads
    there)."""
    n = _kernels().greedy_walk(value, mask, path, start, goal, width, is_exact(value))
    return path[:n]


def path_length(path: np.ndarray, goal: int) -> int | None:
    """Moves of a greedy path, None when it does not end at the goal."""
    return path.size - 1 if path[-1] == goal else None


def covered_cells(value, mask, goal: int, width: int, counted: int | None = None) -> int:
    """Free cells other than the goal whose greedy path reaches it; `counted`: the exact mode's
    count of valued cells where the run keeps it (no pass over the maze then)."""
    if is_exact(value):
        return int(_kernels().count_valued(value, mask, goal)) if counted is None else counted
    state = np.zeros(mask.size, np.uint8)
    return int(_kernels().count_covered(value, mask, state, goal, width, False))


def coverage_pct(covered: int, free_cells: int) -> float:
    """% of the free cells other than the goal that are covered (0.0 when there are none)."""
    others = free_cells - 1
    return 100.0 * covered / others if others > 0 else 0.0


def compile_readings(exact: bool, counted: bool = False) -> None:
    """Compile (or load from Taichi's offline cache) the readings' kernels for one value mode,
    on a one-cell state with no action, so that no reading compiles inside a timed run;
    `counted`: the run counts its valued cells, so exact coverage needs no kernel."""
    value = np.zeros(4, np.int32 if exact else np.float64)
    mask = np.zeros(1, np.uint8)
    greedy_path(value, mask, 0, 0, 1, np.empty(1, np.int32))
    if not (exact and counted):
        covered_cells(value, mask, 0, 1)


def _kernels():
    """The kernels' module, Taichi started (with one thread unless something did already)."""
    runtime.ensure(1)
    from tmaze.engine import reading_kernels

    return reading_kernels
