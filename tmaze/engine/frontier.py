"""Frontier starts: the cells next to the learned region, kept by the kernels as they learn.

A cell is on the frontier when it is free, has no value yet, and one of its available actions
leads into a valued cell (the goal counts as valued). Episodes of the `frontier` start mode begin
there, so the learned region grows outward from the goal (a reverse curriculum). The frontier
comes from the learner's own values, never from BFS, and is kept incrementally:

  seen[s]    u8 flags: VALUED once some action of s has a value (the goal from the outset),
             QUEUED once s has been appended to the buffer (a cell is appended at most once)
  buffer     i32 cells: the agent whose update first values a cell appends that cell's unvalued
             neighbours with an action into it (an atomic counter gives the slot)
  counts     the run's FRONTIER_LEN (entries in the buffer) and VALUED_CELLS (cells but the goal
             flagged VALUED) counters (tmaze.engine.layout)

Between the asynchronous engine's chunks, `compact()` drops the entries valued meanwhile: the
buffer is then exactly the frontier, and an empty one means no cell can learn anything more (what
is left cannot reach the goal). Until then an episode may meet an entry valued during the chunk:
it tries others first. The packed engine compacts in its kernel, after every round of its agents'
turns (a point of the run's own schedule, so its result stays one). Numpy only: the kernels' side
is tmaze.engine.frontier_funcs.
"""

import numpy as np

from tmaze.engine.layout import FRONTIER_LEN, VALUED_CELLS

VALUED, QUEUED = 1, 2
WINDOW = 64
"""An episode start draws from the newest WINDOW entries first: those are the least often valued
already (measured on perfect mazes: the live frontier is a few cells among thousands of entries
appended in a chunk, so uniform draws over the buffer mostly met valued cells)."""
WINDOW_TRIES, TRIES = 12, 16
"""Draws in the window, then over the whole buffer, before starting at the last entry drawn."""


def first_entries(mask: np.ndarray, goal: int, width: int) -> list:
    """The initial frontier: the goal's neighbours with an action into it."""
    n = mask.size
    return [
        goal + d
        for a, d in enumerate((-width, width, -1, 1))
        if 0 <= goal + d < n and (int(mask[goal + d]) >> (a ^ 1)) & 1
    ]


def start_frontier(seen: np.ndarray, buffer: np.ndarray, mask, goal: int, width: int) -> int:
    """Flag the goal and queue its neighbours into a run's fresh `seen` and `buffer`; returns the
    entries written."""
    seen[goal] = VALUED | QUEUED
    first = first_entries(mask, goal, width)
    buffer[: len(first)] = first
    seen[first] |= QUEUED
    return len(first)


class Frontier:
    """The frontier of the asynchronous engine's run, started (start_frontier) when `enabled`:
    `seen` (a 1-element placeholder when the start mode is not frontier: the kernels take it
    either way), `buffer` (a view of the run's frontier buffer) and the run's counters `counts`
    (a view of its run_i64 row, `stride` apart)."""

    def __init__(self, seen, buffer, counts, stride: int, enabled: bool):
        self.enabled = enabled
        self.seen, self.cells, self.counts, self.stride = seen, buffer, counts, stride
        self.live = int(counts[FRONTIER_LEN * stride])

    def compact(self) -> int:
        """Drop the entries valued since the last call (between chunks: no kernel runs); returns
        the frontier's size."""
        n = int(self.counts[FRONTIER_LEN * self.stride])
        entries = self.cells[:n]
        live = entries[(self.seen[entries] & VALUED) == 0]
        self.cells[: live.size] = live
        self.cells[live.size : n] = -1  # a start drawing a slot being appended skips it
        self.counts[FRONTIER_LEN * self.stride] = self.live = int(live.size)
        return self.live

    @property
    def valued_cells(self) -> int:
        """Cells but the goal with a value (kept by the kernels: no scan)."""
        return int(self.counts[VALUED_CELLS * self.stride])
