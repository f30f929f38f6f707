"""Frontier starts: the cells next to the learned region, kept by the kernels as they learn.

A cell is on the frontier when it is free, has no value yet, and one of its available actions
leads into a valued cell (the goal counts as valued). Episodes of the `frontier` start mode begin
there, so the learned region grows outward from the goal (a reverse curriculum). The frontier
comes from the learner's own values, never from BFS, and is kept incrementally:

  seen[s]    u8 flags: VALUED once some action of s has a value (the goal from the outset),
             QUEUED once s has been appended to the buffer (a cell is appended at most once)
  buffer     i32 cells, one segment of a run's cells per worker of the asynchronous engine (a
             packed run has one): the agent whose update first values a cell appends that
             cell's unvalued neighbours with an action into it to its own worker's segment, so
             only that worker's thread writes a segment and its count
  counts     the run's VALUED_CELLS (cells but the goal flagged VALUED) counter and each
             segment's entry count (tmaze.engine.layout.frontier_length_column)

An episode starts at a cell drawn from its worker's segment, or from the other workers' when that
one is empty. Each worker compacts its own segment after every round of its agents' turns (the
packed engine's run likewise, a point of the run's own schedule, so its result stays one), and
between the asynchronous engine's chunks `compact()` drops the entries valued meanwhile from every
segment: the buffer is then exactly the frontier, and an empty one means no cell can learn
anything more (what is left cannot reach the goal). Numpy only: the kernels' side
is tmaze.engine.frontier_funcs.
"""

import numpy as np

from tmaze.engine.layout import VALUED_CELLS, frontier_length_column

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
    either way), `buffer` (a view of the run's frontier buffer: `segments` equal
    segments, one per worker) and the run's counters `counts` (a view of its run_i64 row,
    `stride` apart)."""

    def __init__(self, seen, buffer, counts, stride: int, enabled: bool, segments: int = 1):
        self.enabled = enabled
        self.seen, self.counts, self.stride = seen, counts, stride
        capacity = buffer.size // segments if enabled else 0
        self.segments = [buffer[w * capacity : (w + 1) * capacity] for w in range(segments)]
        self.columns = [frontier_length_column(w) * stride for w in range(segments)]
        self.live = sum(int(counts[c]) for c in self.columns)

    def compact(self) -> int:
        """Drop the entries valued since the last call from every segment (between chunks: no
        kernel is appending); returns the frontier's size."""
        self.live = 0
        for segment, column in zip(self.segments, self.columns, strict=True):
            n = int(self.counts[column])
            entries = segment[:n]
            live = entries[(self.seen[entries] & VALUED) == 0]
            segment[: live.size] = live
            segment[live.size : n] = -1
            self.counts[column] = live.size
            self.live += int(live.size)
        return self.live

    def cells(self) -> np.ndarray:
        """The cells in the segments (after compact: the frontier), a copy."""
        parts = [
            seg[: int(self.counts[c])] for seg, c in zip(self.segments, self.columns, strict=True)
        ]
        return np.concatenate(parts)

    @property
    def valued_cells(self) -> int:
        """Cells but the goal with a value (kept by the kernels: no scan)."""
        return int(self.counts[VALUED_CELLS * self.stride])
