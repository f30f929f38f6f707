"""The kernels' side of frontier starts (tmaze.engine.frontier): flag a newly valued cell and
queue its neighbours; draw an episode's start from the buffer; drop the entries valued meanwhile.

Every func takes the kernel's arrays `b` (tmaze.engine.episodes.Arrays), the run's parameters and
the kernel's Compiled `m`: a run's flags are b.seen at its global cells, its buffer holds cells
local to the run at b.lists[run.frontier_at:], one segment of run.cells slots per worker (the
packed engine's runs have one), its counts are columns of its run_i64 row.
Imported lazily by the kernels (after runtime.init), never at package import.
"""

from tmaze.engine import runtime
from tmaze.engine.frontier import QUEUED, TRIES, VALUED, WINDOW, WINDOW_TRIES
from tmaze.engine.funcs import next_random, step, uniform_index
from tmaze.engine.layout import FRONTIER_LEN, RUN_I64_COLUMNS, SEGMENT_LEN, WORKER_COLUMNS

ti = runtime.taichi()
i32, i64, u8, u64 = ti.i32, ti.i64, ti.u8, ti.u64


@ti.func
def worker_column(w, k, m: ti.template()):
    """run_i64's column of worker w's column k (tmaze.engine.layout.worker_column, strided)."""
    return (RUN_I64_COLUMNS + WORKER_COLUMNS * w + k) * m.stride


@ti.func
def length_column(w, m: ti.template()):
    """run_i64's column of worker w's entry count (tmaze.engine.layout.frontier_length_column)."""
    return ti.select(w == 0, FRONTIER_LEN * m.stride, worker_column(w, SEGMENT_LEN, m))


@ti.func
def mark_valued(s, ag: ti.template(), b: ti.template(), run: ti.template(), m: ti.template()):
    """Cell s has a value now. The one agent that flips its VALUED flag counts it (ag.valued) and
    appends each neighbour that has an action into s and is neither valued nor queued yet to its
    worker's segment of the buffer (only that worker's agents append there: no atomic, no cache
    line shared)."""
    if b.seen[s] & VALUED == 0:
        old = ti.atomic_or(b.seen[s], ti.cast(VALUED, u8))
        if old & VALUED == 0:
            ag.valued += 1
            w = ag.w
            column = length_column(w, m)
            for a in ti.static(range(4)):
                c = s + step(a, run.width)
                if run.base <= c < run.base + run.cells:
                    # mask bits of c hold its real neighbours only (never across a row's end)
                    if (ti.cast(b.mask[c], i32) >> (a ^ 1)) & 1 and b.seen[c] == 0:
                        if ti.atomic_or(b.seen[c], ti.cast(QUEUED, u8)) == 0:
                            at = b.run_i64[run.row, column]
                            b.lists[run.frontier_at + w * run.cells + at] = c - run.base
                            b.run_i64[run.row, column] = at + 1


@ti.func
def draw(z: ti.template(), w, b: ti.template(), run: ti.template(), m: ti.template()):
    """A cell of worker w's segment: drawn from its newest entries, then from all of them, until
    one is still on the frontier (else the last drawn, valued lately; -1 when the segment is
    empty). Another worker's segment may be rewritten meanwhile: an entry is taken only for a
    cell queued, so a slot read mid-rewrite gives some queued cell, never a wrong one."""
    n = b.run_i64[run.row, length_column(w, m)]
    at = run.frontier_at + w * run.cells
    s = -1
    tries = 0
    while n > 0 and tries < TRIES:
        span = n
        if tries < WINDOW_TRIES:
            span = ti.min(n, i64(WINDOW))
        c = b.lists[at + n - 1 - uniform_index(next_random(z) >> u64(32), span)]
        if c >= 0:  # -1: an emptied slot
            flags = b.seen[run.base + c]
            if flags & QUEUED:
                s = run.base + c
                if flags & VALUED == 0:
                    tries = TRIES
        tries += 1
    return s


@ti.func
def frontier_start(z: ti.template(), w, b: ti.template(), run: ti.template(), m: ti.template()):
    """A frontier cell for an agent of worker w: from w's segment, or when that is empty from the
    other workers' (in turn), else (nothing reachable left to learn) uniform over the start
    cells."""
    s = draw(z, w, b, run, m)
    j = 1
    while s < 0 and j < run.workers:
        s = draw(z, (w + j) % run.workers, b, run, m)
        j += 1
    if s < 0:
        pick = uniform_index(next_random(z) >> u64(32), run.n_starts)
        s = run.base + b.lists[run.starts_at + pick]
    return s


@ti.func
def compact_frontier(w, b: ti.template(), run: ti.template(), m: ti.template()):
    """Drop the entries of worker w's segment valued since its last compaction (by the thread of
    worker w, the segment's one writer); returns the entries left.
    tmaze.engine.frontier.Frontier.compact does the same for every segment between the
    asynchronous engine's chunks."""
    at = run.frontier_at + w * run.cells
    column = length_column(w, m)
    n = b.run_i64[run.row, column]
    live = i64(0)
    for j in range(ti.cast(n, i32)):  # a segment holds at most the run's cells
        c = b.lists[at + j]
        if b.seen[run.base + c] & VALUED == 0:
            b.lists[at + live] = c
            live += 1
    b.run_i64[run.row, column] = live
    return live
