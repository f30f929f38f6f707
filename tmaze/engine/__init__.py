"""The Taichi engine: the only package that imports taichi, and only when an Engine is made, so the
CLI, parsing and metrics start instantly.

  runtime       import and init Taichi once per process (kernel modules get taichi from it)
  layout        both engines' array layout: runs' tables, agent columns, counters, flags, walls,
                and Compiled, the one static struct of what a kernel compiles in
  funcs         per-move @ti.func building blocks: RNG, action choice, the Bellman target and
                update, pruning, trail
  episodes      the episode protocol both engines share: run and agent structs, claim, start,
                epsilon, a move's update with replay and frontier marks, episode end, greedy check
  kernels       the asynchronous engine's scheduling (all threads on one run)
  packed_kernels  the packed engine's scheduling (one thread per run, agents in turn)
  advance       the one kernel both engines launch (imported lazily, as every kernel module)
  async_engine  Engine: N agents racing over one shared value array (numpy in, copies out)
  packed        PackedEngine: many independent runs per launch, reproducible (numpy side)
  readings, reading_kernels   the greedy path from a cell and the coverage of a learned state,
                one rule for both engines (a run's path length and coverage %): numpy side, kernels
  view_kernels  one parallel pass reading the learned state for a live view (the TUI's frames)
  frontier, frontier_funcs   frontier starts: the buffer of cells next to the learned region
                (numpy side) and the funcs that keep it and draw starts from it
  carve         the maze generators' walks and braid as serial kernels (big mazes of
                tmaze.core.generate)
  bfs           BFS distances as one serial kernel (big mazes of tmaze.core.metrics)
  pages         a big array's memory pages mapped in a background thread (a new run's values)
"""

from tmaze.engine.async_engine import Engine, EngineParams, EngineStats, agent_seeds

__all__ = ["Engine", "EngineParams", "EngineStats", "agent_seeds"]
