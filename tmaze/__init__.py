"""tmaze: learn to navigate grid mazes with tabular Q-learning (Taichi kernels on the CPU).

The Python API, in the order of use:

    import tmaze

    maze = tmaze.load_maze("mazes/maze21.txt")        # or tmaze.generate_maze(21, 21, seed=1)
    result = tmaze.train(maze, preset="table1", heuristic="deadend", seed=1)
    print(result)                                      # solved, path, coverage, episodes, time
    result.q, result.path, result.policy               # numpy Q (H, W, 4), cells, Policy
    result.policy.save("policy.npz")                   # tmaze.Policy.load(file, maze) reads it
    records = tmaze.figure3(sizes=[7, 17], repeats=1)  # the paper's experiments as records

Names are imported on first use (module `__getattr__`), so `import tmaze` stays light: Taichi
starts only when something learns.
"""

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    # mazes
    "Maze": "tmaze.core.maze",
    "Action": "tmaze.core.maze",
    "MazeError": "tmaze.core.maze",
    "load_maze": ("tmaze.core.maze", "load"),
    "loads_maze": ("tmaze.core.maze", "loads"),
    "save_maze": ("tmaze.core.maze", "save"),
    "from_grid": "tmaze.core.maze",
    "generate_maze": (
        "tmaze.core.generate",
        "generate",
    ),  # not "generate": that is a submodule's name
    # learning
    "LearnConfig": "tmaze.core.config",
    "PRESETS": "tmaze.core.config",
    "make_config": "tmaze.core.config",
    "train": "tmaze.learning.training",
    "Result": "tmaze.learning.training",
    "Learner": "tmaze.learning.learner",
    "Progress": "tmaze.learning.learner",
    "Policy": "tmaze.learning.policy",
    # experiments and their reports
    "EXPERIMENTS": "tmaze.experiments.paper",
    "run_experiment": "tmaze.batch.experiment_runs",
    "figure3": "tmaze.batch.experiment_runs",
    "figure4": "tmaze.batch.experiment_runs",
    "scale": "tmaze.batch.experiment_runs",
    "render_tables": "tmaze.records.checked",
    "render_plots": "tmaze.records.checked",
    "table_rows": "tmaze.records.checked",
    "paper_findings": "tmaze.experiments.findings",
    "read_records": "tmaze.records.record",
    "write_records": "tmaze.records.record",
    # errors
    "TmazeError": "tmaze.core.errors",
}
"""Public name -> the module that defines it (or (module, name there))."""

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    target = _EXPORTS.get(name)
    if target is None:
        raise AttributeError(f"module 'tmaze' has no attribute {name!r}")
    module, attr = target if isinstance(target, tuple) else (target, name)
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value  # the next access skips this function
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
