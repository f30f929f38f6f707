"""Frontier starts: the cells next to the learned region, kept by the kernels as they learn.

A cell is on the frontier when it is free, has no value yet, and one of its available actions
leads into a valued cell (the goal counts as valued). Episodes of the `frontier` start mode begin
there, so the learned region grows outward from the goal (a reverse curriculum). The frontier
comes from the learner's own values, never from BFS, and is kept incrementally:

  state[s]   u8 flags: VALUED once some action of s has a value (the goal from the outset),
             QUEUED once s has been appended to the buffer (a cell is appended at most once)
  cells[k]   i32 buffer: the agent whose update first values a cell appends that cell's unvalued
             neighbours with an action into it (an atomic counter gives the slot)
  counts     i64: [LEN] entries in the buffer, [VALUED_CELLS] cells but the goal flagged VALUED

Between chunks, `compact()` drops the entries valued meanwhile: the buffer is then exactly the
frontier, and an empty one means no cell can learn anything more (what is left cannot reach the
goal). Until then an episode may meet an entry valued during the chunk: it tries others first.
Numpy only: the kernels' side is tmaze.engine.frontier_funcs.
"""

import numpy as np

VALUED, QUEUED = 1, 2
LEN, VALUED_CELLS = 0, 8
"""Slots in `counts`, a cache line apart (LEN is claimed by every append)."""
WINDOW = 64
"""An episode start draws from the newest WINDOW entries first: those are the least often valued
already (measured on perfect mazes: the live frontier is a few cells among thousands of entries
appended in a chunk, so uniform draws over the buffer mostly met valued cells)."""
WINDOW_TRIES, TRIES = 12, 16
"""Draws in the window, then over the whole buffer, before starting at the last entry drawn."""


class Frontier:
    """The frontier buffers of one engine (1-element placeholders when the start mode is not
    frontier: the kernels take them either way)."""

    def __init__(self, mask: np.ndarray, goal: int, width: int, enabled: bool):
        self.enabled = enabled
        n = mask.size if enabled else 1
        self.state = np.zeros(n, np.uint8)
        self.cells = np.full(n, -1, np.int32)
        self.counts = np.zeros(16, np.int64)
        self.live = 0
        if enabled:
            self.state[goal] = VALUED | QUEUED
            first = [
                goal + d
                for a, d in enumerate((-width, width, -1, 1))
                if 0 <= goal + d < n and (int(mask[goal + d]) >> (a ^ 1)) & 1
            ]
            self.cells[: len(first)] = first
            self.state[first] |= QUEUED
            self.counts[LEN] = self.live = len(first)

    def compact(self) -> int:
        """Drop the entries valued since the last call (between chunks: no kernel runs); returns
        the frontier's size."""
        n = int(self.counts[LEN])
        entries = self.cells[:n]
        live = entries[(self.state[entries] & VALUED) == 0]
        self.cells[: live.size] = live
        self.cells[live.size : n] = -1  # a start drawing a slot being appended skips it
        self.counts[LEN] = self.live = int(live.size)
        return self.live

    @property
    def valued_cells(self) -> int:
        """Cells but the goal with a value (kept by the kernels: no scan)."""
        return int(self.counts[VALUED_CELLS])
