"""The kernels' side of frontier starts (tmaze.engine.frontier): flag a newly valued cell and
queue its neighbours; draw an episode's start from the buffer; drop the entries valued meanwhile.

Every func takes the kernel's arrays `b` (tmaze.engine.episodes.Arrays), the run's parameters and
the kernel's Compiled `m`: a run's flags are b.seen at its global cells, its buffer holds cells
local to the run at b.lists[run.frontier_at:], its counts are columns of its run_i64 row.
Imported lazily by the kernels (after runtime.init), never at package import.
"""

from tmaze.engine import runtime
from tmaze.engine.frontier import QUEUED, TRIES, VALUED, WINDOW, WINDOW_TRIES
from tmaze.engine.funcs import next_random, step, uniform_index
from tmaze.engine.layout import FRONTIER_LEN, VALUED_CELLS

ti = runtime.taichi()
i32, i64, u8, u64 = ti.i32, ti.i64, ti.u8, ti.u64


@ti.func
def mark_valued(s, b: ti.template(), run: ti.template(), m: ti.template()):
    """Cell s has a value now. The one agent that flips its VALUED flag counts it and appends
    each neighbour that has an action into s and is neither valued nor queued yet."""
    if b.seen[s] & VALUED == 0:
        old = ti.atomic_or(b.seen[s], ti.cast(VALUED, u8))
        if old & VALUED == 0:
            ti.atomic_add(b.run_i64[run.row, VALUED_CELLS * m.stride], i64(1))
            for a in ti.static(range(4)):
                c = s + step(a, run.width)
                if run.base <= c < run.base + run.cells:
                    # mask bits of c hold its real neighbours only (never across a row's end)
                    if (ti.cast(b.mask[c], i32) >> (a ^ 1)) & 1 and b.seen[c] == 0:
                        if ti.atomic_or(b.seen[c], ti.cast(QUEUED, u8)) == 0:
                            at = ti.atomic_add(b.run_i64[run.row, FRONTIER_LEN * m.stride], i64(1))
                            b.lists[run.frontier_at + at] = c - run.base


@ti.func
def frontier_start(z: ti.template(), b: ti.template(), run: ti.template(), m: ti.template()):
    """A frontier cell: drawn from the newest entries, then from the whole buffer, until one is
    still unvalued (else the last drawn: it was on the frontier lately). With the buffer empty
    (nothing reachable left to learn) uniform over the run's start cells."""
    n = b.run_i64[run.row, FRONTIER_LEN * m.stride]
    s = -1
    tries = 0
    while n > 0 and tries < TRIES:
        span = n
        if tries < WINDOW_TRIES:
            span = ti.min(n, i64(WINDOW))
        c = b.lists[run.frontier_at + n - 1 - uniform_index(next_random(z) >> u64(32), span)]
        if c >= 0:  # -1: a slot being appended
            s = run.base + c
            if b.seen[s] & VALUED == 0:
                tries = TRIES
        tries += 1
    if s < 0:
        pick = uniform_index(next_random(z) >> u64(32), run.n_starts)
        s = run.base + b.lists[run.starts_at + pick]
    return s


@ti.func
def compact_frontier(b: ti.template(), run: ti.template(), m: ti.template()):
    """Drop the entries valued since the last compaction (by the one thread that holds the run);
    returns the frontier's size. tmaze.engine.frontier.Frontier.compact is the same between the
    asynchronous engine's chunks."""
    at = run.frontier_at
    n = b.run_i64[run.row, FRONTIER_LEN * m.stride]
    live = i64(0)
    for j in range(ti.cast(n, i32)):  # a run's buffer holds at most its cells
        c = b.lists[at + j]
        if b.seen[run.base + c] & VALUED == 0:
            b.lists[at + live] = c
            live += 1
    b.run_i64[run.row, FRONTIER_LEN * m.stride] = live
    return live
