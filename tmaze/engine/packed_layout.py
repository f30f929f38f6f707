"""The packed engine's arrays: per-run columns and flags, shared by its kernel and its numpy side.

A packed run's cells, agents and start cells are slices of flat buffers; its row of `run_i32` says
where they begin. Agent columns and counters are the asynchronous engine's (tmaze.engine.layout),
one row of N_COUNTERS counters per run.
"""

from tmaze.engine.layout import N_COUNTERS

QUANTUM = 64
"""Moves an agent takes per turn before the next agent of its run: part of a run's semantics."""

DONE = N_COUNTERS - 1
"""Counter slot set once no agent of the run has an episode left (unused by the async engine)."""

# run_i32 columns
CELL_OFF, START_OFF, N_STARTS, AGENT_OFF, N_AGENTS, WIDTH, START, GOAL, FLAGS = range(9)
# run_i64 columns
EPISODES, MAX_MOVES = range(2)
# run_f64 columns
GAMMA, ALPHA, REWARD, EPS_MIN, EPS_MAX, DECAY = range(6)
# FLAGS bits: per-run switches (a predictable branch each, so not compiled in)
DEADEND, GREEDY, VARIED, TIE_FIRST, STOP_SOLVED = 1, 2, 4, 8, 16
# STOP values
STOPPED_GREEDY, STOPPED_SOLVED = 1, 2
