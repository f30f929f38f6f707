"""The kernels' side of frontier starts (tmaze.engine.frontier): flag a newly valued cell and
queue its neighbours; draw an episode's start from the buffer.

Imported lazily by the kernels (after runtime.init), never at package import.
"""

from collections import namedtuple

from tmaze.engine import runtime
from tmaze.engine.frontier import LEN, QUEUED, TRIES, VALUED, VALUED_CELLS, WINDOW, WINDOW_TRIES
from tmaze.engine.funcs import next_random, step, uniform_index

ti = runtime.taichi()
i32, i64, u8, u64 = ti.i32, ti.i64, ti.u8, ti.u64

FrontierArrays = namedtuple("FrontierArrays", "cells state counts")
"""A kernel's three frontier arrays (tmaze.engine.frontier.Frontier), bundled at compile time
(`ti.static`) so that funcs take them as one template argument."""


@ti.func
def mark_valued(s, mask: ti.template(), fr: ti.template(), width):
    """Cell s has a value now. The one agent that flips its VALUED flag counts it and appends
    each neighbour that has an action into s and is neither valued nor queued yet."""
    if fr.state[s] & VALUED == 0:
        old = ti.atomic_or(fr.state[s], ti.cast(VALUED, u8))
        if old & VALUED == 0:
            ti.atomic_add(fr.counts[VALUED_CELLS], i64(1))
            for b in ti.static(range(4)):
                c = s + step(b, width)
                if 0 <= c < mask.shape[0]:
                    # mask bits of c hold its real neighbours only (never across a row's end)
                    if (ti.cast(mask[c], i32) >> (b ^ 1)) & 1 and fr.state[c] == 0:
                        if ti.atomic_or(fr.state[c], ti.cast(QUEUED, u8)) == 0:
                            fr.cells[ti.atomic_add(fr.counts[LEN], i64(1))] = c


@ti.func
def mark_trail(i, head, tlen, trail: ti.template(), mask: ti.template(), fr: ti.template(), width):
    """After a replay: every cell of the replayed moves (trail slots head .. head + tlen) has a
    value now."""
    K = trail.shape[1]
    for j in range(tlen):
        slot = head + j
        if slot >= K:
            slot -= K
        mark_valued(trail[i, slot] >> 2, mask, fr, width)


@ti.func
def frontier_start(z: ti.template(), fr: ti.template(), starts: ti.template()):
    """A frontier cell: drawn from the newest entries, then from the whole buffer, until one is
    still unvalued (else the last drawn: it was on the frontier during this chunk). With the
    buffer empty (nothing reachable left to learn) uniform over `starts`."""
    n = fr.counts[LEN]
    s = -1
    tries = 0
    while n > 0 and tries < TRIES:
        span = n
        if tries < WINDOW_TRIES:
            span = ti.min(n, i64(WINDOW))
        c = fr.cells[n - 1 - uniform_index(next_random(z) >> u64(32), span)]
        if c >= 0:  # -1: a slot being appended
            s = c
            if fr.state[c] & VALUED == 0:
                tries = TRIES
        tries += 1
    if s < 0:
        s = starts[uniform_index(next_random(z) >> u64(32), starts.shape[0])]
    return s
