"""The asynchronous engine's arrays: agent columns, phases, counters, wall values, start modes.

Private to the engine package: the Learner reads state through Engine methods only.
"""

from tmaze.core.metrics import UNKNOWN

# agent_i32 columns
POS, PREV, PHASE, TRAIL_HEAD, TRAIL_LEN = range(5)
AGENT_I32_COLUMNS = 5
# agent phases
NEEDS_EPISODE, IN_EPISODE, FINISHED = 0, 1, 2
# agent_i64 columns
EP_MOVES, EPISODE = range(2)
AGENT_I64_COLUMNS = 2
# counters
NEXT_EPISODE, MOVES, EPISODES_ENDED, PRUNED, STOP, AT_MAX_MOVES, REACHED_GOAL = range(7)
N_COUNTERS = 8
STRIDE = 8
"""Counters sit 64 bytes apart: the stop flag is read every move, the others written often."""

BLOCK = 1024
"""A parallel range-for of fewer than ~1024 iterations runs on one thread, so the worker loop runs
over n_workers * BLOCK iterations and only every BLOCK-th one does work (with 512, two workers still
often shared one thread: measured)."""

START_MODES = ("fixed", "varied", "frontier")
"""Where an episode starts (kernel code = index): the maze's start, uniform over `starts`, or next
to the learned region (tmaze.engine.frontier)."""
FIXED, VARIED, FRONTIER = range(3)

WALL = int(UNKNOWN) + 1
"""Exact mode without pruning (the mask never changes): the value of a non-action, worse than any
learned or unknown one, so a cell's four values alone give its mask and one cache line serves a
step."""
FLOAT_WALL = -1.0
"""The same in float mode (every Q is >= 0)."""
