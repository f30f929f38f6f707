"""Timings of the maze tools: generating 1001 x 1001 mazes, parsing a 4096 x 4096 file, BFS on
1001 x 1001.

Run: .venv/bin/python bench/maze_tools_timings.py   (best of --repeat runs, wall seconds)
"""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from tmaze.core import metrics
from tmaze.core.generate import generate
from tmaze.core.maze import dumps, from_grid, load


def best_of(repeat, fn):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    repeat = ap.parse_args().repeat
    # start Taichi and compile the big-maze BFS outside the timings
    metrics.bfs_distances(np.ones((1024, 1024), np.uint8), (1, 1))
    for kind in ("perfect", "paper"):
        seconds = best_of(repeat, lambda k=kind: generate(1001, 1001, kind=k))
        print(f"generate 1001x1001 {kind:8}{seconds:8.3f} s")
    perfect = generate(1001, 1001, kind="perfect")
    seconds = best_of(repeat, lambda: metrics.bfs_distances(perfect.grid, perfect.goal))
    print(f"bfs_distances 1001x1001 perfect{seconds:8.3f} s")
    grid = (np.random.default_rng(0).random((4096, 4096)) < 0.6).astype(np.uint8)
    grid[1, 1] = grid[4094, 4094] = 1
    big = from_grid(grid)
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in ("paper", "ascii"):
            path = Path(tmp) / f"big-{fmt}.txt"
            path.write_text(dumps(big, fmt))
            seconds = best_of(repeat, lambda p=path: load(p))
            print(f"load 4096x4096 {fmt:13}{seconds:8.3f} s")


if __name__ == "__main__":
    main()
