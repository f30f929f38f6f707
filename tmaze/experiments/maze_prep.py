"""The mazes of a bench sweep: each made from its run spec (generated, or loaded from the user's
file), with its record metadata and its shortest path length. Many are made in a child process
while this one starts Taichi and compiles (both single-threaded Python: another core makes the
mazes meanwhile).

    later = sweep_mazes.prepare(specs)   # one spec per maze
    ...                                  # warm up the engine here
    for maze, meta, shortest in later(): ...
"""

import functools

from tmaze.core import background, metrics
from tmaze.core.generate import generate
from tmaze.core.maze import load
from tmaze.records import record as rec

IN_BACKGROUND = 32
"""From this many mazes on they are made in a child process (starting one costs about as much
as making 30 small mazes)."""


def make_maze(spec):
    """The spec's maze: generated (paper kind by default) or loaded from the user's file."""
    if spec.path is not None:
        return load(spec.path)
    return generate(spec.size, spec.size, kind=spec.kind, seed=spec.maze_seed)


def maze_meta(spec, maze) -> dict:
    if spec.path is not None:
        return rec.maze_info(maze, path=spec.path)
    return rec.maze_info(maze, generator=spec.kind, seed=spec.maze_seed)


def made(specs) -> list:
    """(maze, meta, shortest path length) of each spec."""
    out = []
    for spec in specs:
        maze = make_maze(spec)
        out.append((maze, maze_meta(spec, maze), metrics.shortest_path_length(maze)))
    return out


def prepare(specs):
    """Start making the mazes of `specs`; returns a function that waits for made(specs)."""
    specs = list(specs)
    if len(specs) >= IN_BACKGROUND:
        return background.start(made, specs)
    return functools.partial(made, specs)
