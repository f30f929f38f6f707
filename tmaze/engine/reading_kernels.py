"""The readings' kernels (tmaze.engine.readings says what they read and why): the greedy walk,
exact mode's count of valued cells, float mode's count of covered cells, and the same readings
of finished packed runs in place, in their slices of the packed engine's buffers.

Imported lazily by tmaze.engine.readings (after runtime.init), never at package import.
"""

from tmaze.engine import runtime
from tmaze.engine.episodes import greedy_moves, greedy_next
from tmaze.engine.funcs import is_valued
from tmaze.engine.layout import BASE, CELLS, GOAL, N_STARTS, START, WIDTH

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


@ti.func
def valued_count(value: ti.template(), mask: ti.template(), base, cells, goal):
    """Cells base .. base + cells - 1 but the goal with a learned available action (exact mode):
    in exact mode these are exactly the cells whose greedy path reaches the goal. A parallel
    loop where it is a kernel's outermost."""
    n = i64(0)
    for s in range(base, base + cells):
        if s != goal and is_valued(value, mask, s, True, False):
            n += 1
    return n


@ti.func
def covered_count(
    value: ti.template(),
    mask: ti.template(),
    state: ti.template(),
    base,
    cells,
    goal,
    width,
    exact: ti.template(),
):
    """Cells base .. base + cells - 1 but the goal whose greedy walk reaches the goal (serial).
    `state[s - base]` (zero at first) says per cell whether that is known: a walk from each cell
    not known yet marks its cells ON_WALK until it meets the goal, a known cell, a cell without a
    valued action or one of its own (a cycle); a second walk from the same cell gives them the
    outcome. Each cell is walked at most twice."""
    n = i64(0)
    state[goal - base] = u8(REACHES)
    for first in range(base, base + cells):
        if state[first - base] == 0 and mask[first] != 0:
            s = first
            while state[s - base] == 0:
                state[s - base] = u8(ON_WALK)
                nxt = greedy_next(value, mask, s, width, exact)
                if nxt < 0:
                    break
                s = nxt
            outcome = u8(FAILS)
            if state[s - base] == REACHES:
                outcome = u8(REACHES)
            s = first
            while s >= 0:
                if state[s - base] != ON_WALK:
                    break
                state[s - base] = outcome
                if outcome == REACHES:
                    n += 1
                s = greedy_next(value, mask, s, width, exact)
    return n


@ti.kernel
def count_valued(value: nd(dtype=i32, ndim=1), mask: nd(dtype=u8, ndim=1), goal_cell: i32) -> i64:
    """valued_count over every cell (in parallel)."""
    return valued_count(value, mask, 0, mask.shape[0], goal_cell)


@ti.kernel
def count_covered(
    value: nd(),
    mask: nd(dtype=u8, ndim=1),
    state: nd(dtype=u8, ndim=1),
    goal_cell: i32,
    width: i32,
    exact: ti.template(),
) -> i64:
    """covered_count over every cell; `state` zeroed by the caller."""
    n = i64(0)
    for _ in range(1):  # serial: a walk uses what the walks before it learned
        n = covered_count(value, mask, state, 0, mask.shape[0], goal_cell, width, exact)
    return n


@ti.kernel
def packed_outcomes(
    value: nd(),
    mask: nd(dtype=u8, ndim=1),
    state: nd(dtype=u8, ndim=1),
    run_i32: nd(dtype=i32, ndim=2),
    rows: nd(dtype=i32, ndim=1),
    out: nd(dtype=i64, ndim=2),
    exact: ti.template(),
):
    """For the packed runs in `rows` (rows of run_i32, tmaze.engine.layout), in their slices of
    the flat buffers: out[k] = (greedy path moves from the start within the free cells, -1 when
    it does not reach the goal; covered cells), the covered cells only where out[k, 1] < 0 on
    entry (else a count the run kept). `state`: as large as the largest run, any content."""
    for _ in range(1):  # serial: the runs that one launch finished are few
        for k in range(rows.shape[0]):
            r = rows[k]
            base = run_i32[r, BASE]
            cells = run_i32[r, CELLS]
            goal = base + run_i32[r, GOAL]
            width = run_i32[r, WIDTH]
            free = run_i32[r, N_STARTS] + 1
            start = base + run_i32[r, START]
            out[k, 0] = greedy_moves(value, mask, start, goal, width, free, exact)
            if out[k, 1] < 0:
                if ti.static(exact):
                    out[k, 1] = valued_count(value, mask, base, cells, goal)
                else:
                    for i in range(cells):
                        state[i] = u8(0)
                    out[k, 1] = covered_count(value, mask, state, base, cells, goal, width, False)
