"""The Taichi engine: the only package that imports taichi, and only when an Engine is made, so the
CLI, parsing and metrics start instantly.

  runtime       import and init Taichi once per process (kernel modules get taichi from it)
  layout        the asynchronous engine's array layout: agent columns, phases, counters, walls
  funcs         per-move @ti.func building blocks: RNG, action choice, updates, pruning, trail
  kernels       the asynchronous engine's kernels (imported lazily)
  async_engine  Engine: N agents racing over one shared value array (numpy in, copies out)
  view_kernels  one parallel pass reading the learned state for a live view (the TUI's frames)
  frontier, frontier_funcs   frontier starts: the buffer of cells next to the learned region
                (numpy side) and the funcs that keep it and draw starts from it
  packed, packed_kernels, packed_layout   the packed engine: many independent runs per launch
  carve         the maze generators' walks and braid as kernels (tmaze.core.generate's big mazes)
"""

from tmaze.engine.async_engine import Engine, EngineParams, EngineStats, agent_seeds

__all__ = ["Engine", "EngineParams", "EngineStats", "agent_seeds"]
