"""The readings' kernels (tmaze.engine.readings says what they read and why): the greedy walk,
exact mode's count of valued cells, float mode's count of covered cells.

Imported lazily by tmaze.engine.readings (after runtime.init), never at package import.
"""

from tmaze.engine import runtime
from tmaze.engine.episodes import greedy_next
from tmaze.engine.funcs import is_valued

ti = runtime.taichi()
i32, i64, u8 = ti.i32, ti.i64, ti.u8
nd = ti.types.ndarray

ON_WALK, REACHES, FAILS = 1, 2, 3
"""count_covered's cell states (0: not walked yet)."""


@ti.kernel
def greedy_walk(
    value: nd(),
    mask: nd(dtype=u8, ndim=1),
    path: nd(dtype=i32, ndim=1),
    start_cell: i32,
    goal_cell: i32,
    width: i32,
    exact: ti.template(),
) -> i32:
    """Follow the first best action from start_cell into `path` (start included) until the
    goal, a cell without a valued action, or len(path) cells; returns the cells written."""
    n = 0
    for _ in range(1):  # one serial walk
        s = start_cell
        path[0] = s
        n = 1
        while s != goal_cell and n < path.shape[0]:
            s = greedy_next(value, mask, s, width, exact)
            if s < 0:
                break
            path[n] = s
            n += 1
    return n


@ti.kernel
def count_valued(value: nd(dtype=i32, ndim=1), mask: nd(dtype=u8, ndim=1), goal_cell: i32) -> i64:
    """Cells other than the goal with a learned available action (exact mode): in exact mode
    these are exactly the cells whose greedy path reaches the goal."""
    n = i64(0)
    for s in range(mask.shape[0]):
        if s != goal_cell and is_valued(value, mask, s, True, False):
            n += 1
    return n


@ti.kernel
def count_covered(
    value: nd(),
    mask: nd(dtype=u8, ndim=1),
    state: nd(dtype=u8, ndim=1),
    goal_cell: i32,
    width: i32,
    exact: ti.template(),
) -> i64:
    """Cells other than the goal whose greedy walk reaches the goal. `state` (zeroed by the
    caller) says per cell whether that is known: a walk from each cell not known yet marks its
    cells ON_WALK until it meets the goal, a known cell, a cell without a valued action or one
    of its own (a cycle); a second walk from the same cell gives them the outcome."""
    n = i64(0)
    for _ in range(1):  # serial: a walk uses what the walks before it learned
        state[goal_cell] = u8(REACHES)
        for first in range(mask.shape[0]):
            if state[first] == 0 and mask[first] != 0:
                s = first
                while state[s] == 0:
                    state[s] = u8(ON_WALK)
                    nxt = greedy_next(value, mask, s, width, exact)
                    if nxt < 0:
                        break
                    s = nxt
                outcome = u8(FAILS)
                if state[s] == REACHES:
                    outcome = u8(REACHES)
                s = first
                while s >= 0:
                    if state[s] != ON_WALK:
                        break
                    state[s] = outcome
                    if outcome == REACHES:
                        n += 1
                    s = greedy_next(value, mask, s, width, exact)
    return n
