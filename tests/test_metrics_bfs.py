"""BFS reference metrics against brute force on small random grids."""

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from tmaze.core import metrics
from tmaze.core.generate import generate
from tmaze.core.maze import from_grid
from tmaze.engine import grid_bits


def compiled_bfs():
    from tmaze.engine import bfs

    return bfs


def neighbours(grid, r, c):
    h, w = grid.shape
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        if 0 <= r + dr < h and 0 <= c + dc < w and grid[r + dr, c + dc]:
            yield r + dr, c + dc


def brute_distances(grid, goal):
    """Relax d(s) = 1 + min d(neighbour) until nothing changes (Bellman-Ford, no queue)."""
    h, w = grid.shape
    inf = h * w + 1
    d = [[inf] * w for _ in range(h)]
    d[goal[0]][goal[1]] = 0
    changed = True
    while changed:
        changed = False
        for r in range(h):
            for c in range(w):
                if grid[r, c] and (r, c) != goal:
                    best = min((d[a][b] + 1 for a, b in neighbours(grid, r, c)), default=inf)
                    if best < d[r][c]:
                        d[r][c], changed = best, True
    out = np.array(d, dtype=np.int64)
    out[out >= inf] = -1
    out[grid == 0] = -1
    return out


grids = arrays(
    np.uint8, st.tuples(st.integers(1, 9), st.integers(1, 9)), elements=st.integers(0, 1)
)


@settings(max_examples=300, deadline=None)
@given(grids, st.data())
def test_bfs_matches_brute_force(grid, data):
    free = np.argwhere(grid)
    if len(free) == 0:
        goal = (0, 0)  # on a wall: nothing reaches it
    else:
        goal = tuple(int(x) for x in free[data.draw(st.integers(0, len(free) - 1))])
    expected = brute_distances(grid, goal) if grid[goal] else -np.ones(grid.shape, np.int64)
    # small grids take the Python walk; the compiled one (big grids) must agree with it
    for bfs in (metrics.bfs_distances, metrics._bfs_python, compiled_bfs().distances):
        d = bfs(grid, goal)
        assert d.dtype == np.int32 and d.shape == grid.shape
        assert np.array_equal(d, expected)
    # the walk that keeps only the start's distance and the count, from any start
    start = tuple(
        int(x) for x in np.unravel_index(data.draw(st.integers(0, grid.size - 1)), grid.shape)
    )
    assert compiled_bfs().reach(grid, goal, start) == (expected[start], int((expected >= 0).sum()))


@settings(max_examples=200, deadline=None)
@given(grids)
def test_shape_metrics_match_brute_force(grid):
    free = [tuple(x) for x in np.argwhere(grid)]
    nb = {cell: list(neighbours(grid, *cell)) for cell in free}
    assert metrics.dead_ends(grid) == sum(len(v) == 1 for v in nb.values())
    edges = sum(len(v) for v in nb.values()) // 2
    assert metrics.edge_count(grid) == edges
    # Parts by flood fill from each cell not yet seen.
    seen, parts = set(), 0
    for first in free:
        if first in seen:
            continue
        parts += 1
        stack = [first]
        while stack:
            cell = stack.pop()
            if cell not in seen:
                seen.add(cell)
                stack.extend(nb[cell])
    connected = parts == 1
    assert metrics.components(grid) == parts
    assert metrics.is_connected(grid) == connected
    assert metrics.graph_shape(grid) == (parts, edges - len(free) + parts)
    assert metrics.is_perfect(grid) == (connected and edges == len(free) - 1)


@settings(max_examples=200, deadline=None)
@given(grids, st.sampled_from([1, 2, 3, 5, 8, 1 << 22]))
def test_the_initial_mask_is_each_cells_free_neighbours_whatever_the_block(grid, block):
    """initial_mask works a block of rows at a time: with blocks of one row, of a few rows or
    partial rows, or the whole grid, bit a of a free cell is set exactly when Action a leads
    into a free cell (walls have no bits)."""
    h, w = grid.shape
    expected = np.zeros((h, w), np.uint8)
    for r, c in np.argwhere(grid):
        for a, (dr, dc) in enumerate(((-1, 0), (1, 0), (0, -1), (0, 1))):
            if 0 <= r + dr < h and 0 <= c + dc < w and grid[r + dr, c + dc]:
                expected[r, c] |= 1 << a
    old = metrics.MASK_BLOCK_CELLS
    try:
        metrics.MASK_BLOCK_CELLS = block
        got = metrics.initial_mask(grid * np.uint8(3))  # any nonzero byte is free
    finally:
        metrics.MASK_BLOCK_CELLS = old
    assert got.dtype == np.uint8 and np.array_equal(got, expected.ravel())


def test_path_length_and_reachability_on_a_split_maze():
    grid = np.array(
        [
            [1, 1, 1, 0, 1],
            [0, 0, 1, 0, 1],
            [1, 1, 1, 0, 1],
        ],
        dtype=np.uint8,
    )
    m = from_grid(grid, start=(0, 0), goal=(2, 0))
    assert metrics.shortest_path_length(m) == 6
    assert metrics.reachable_mask(m).sum() == 7  # the left part, goal included
    assert metrics.reachable_pct(m) == pytest.approx(100 * 6 / 9)
    cut = from_grid(grid, start=(0, 4), goal=(2, 0))
    assert metrics.shortest_path_length(cut) is None


@pytest.mark.slow
def test_bfs_on_a_big_perfect_maze_is_consistent():
    # 1001 x 1001: every free cell reaches the goal; neighbours' distances differ by exactly 1 (a
    # tree).
    m = generate(1001, 1001, kind="perfect", seed=2)
    d = metrics.bfs_distances(m.grid, m.goal)
    assert (d[m.grid == 1] >= 0).all() and (d[m.grid == 0] == -1).all()
    assert metrics.reachable_pct(m) == 100.0
    both = (d[:, :-1] >= 0) & (d[:, 1:] >= 0)
    assert (np.abs(d[:, :-1] - d[:, 1:])[both] == 1).all()
    assert metrics.shortest_path_length(m) == d[m.start]
    assert np.array_equal(metrics._bfs_python(m.grid, m.goal), d)


def random_grid(rng, h, w):
    """A generated maze of either kind, braided or not, with a share of its free cells walled up
    again (cut-off parts and dead ends), or plain noise: what the two walks must agree on."""
    kind = rng.choice(["noise", "perfect", "paper"])
    if kind == "noise" or min(h, w) < 5:
        return (rng.random((h, w)) < rng.uniform(0.4, 0.9)).astype(np.uint8)
    braid = float(rng.choice([0.0, 0.5]))
    grid = generate(h, w, kind=kind, seed=int(rng.integers(1 << 30)), braid=braid).grid.copy()
    grid[rng.random((h, w)) < rng.uniform(0, 0.05)] = 0
    return grid


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_bfs_equals_the_python_walk_on_random_mazes(seed):
    # the big-maze BFS (a compiled kernel) against the small-maze walk, up to 600 x 600: any goal,
    # free or wall, with parts that cannot reach it
    rng = np.random.default_rng(seed)
    sizes = [(1, 1), (1, 7), (9, 1)] + [tuple(rng.integers(2, 601, 2)) for _ in range(3)]
    sizes.append((600, 600) if seed == 0 else tuple(rng.integers(2, 60, 2)))
    for h, w in sizes:
        grid = random_grid(rng, int(h), int(w))
        free = np.argwhere(grid)
        pick = free[rng.integers(len(free))] if len(free) and rng.random() < 0.9 else (0, 0)
        goal = (int(pick[0]), int(pick[1]))
        expected = metrics._bfs_python(grid, goal)
        got = compiled_bfs().distances(grid, goal)
        assert got.dtype == np.int32 and got.shape == grid.shape
        assert np.array_equal(got, expected), (h, w, goal)
        for start in (
            [goal, *map(tuple, free[rng.integers(len(free), size=3)])] if len(free) else []
        ):
            start = (int(start[0]), int(start[1]))
            counts = (int(expected[start]), int((expected >= 0).sum()))
            assert compiled_bfs().reach(grid, goal, start) == counts, (h, w, goal, start)


@pytest.mark.parametrize("slots, block_rows", [(8, 8), (16, 24), (1 << 16, 8)])
def test_reach_with_a_queue_that_outgrows_its_slots_walks_again_and_agrees(
    monkeypatch, slots, block_rows
):
    """reach's queue wraps round a few slots and its bits are built a block of rows at a time:
    with queues too small for open rooms (the walk starts again with a slot per free cell) and
    blocks of a few rows, it still equals the Python walk, and the small queues did start
    again."""
    bfs = compiled_bfs()
    monkeypatch.setattr(bfs, "QUEUE_SLOTS", slots)
    monkeypatch.setattr(grid_bits, "BITS_BLOCK_ROWS", block_rows)
    walks = []
    walk = bfs._reach_walk
    monkeypatch.setattr(bfs, "_reach_walk", lambda *a: walks.append(a[1].size) or walk(*a))
    rng = np.random.default_rng(slots + block_rows)
    restarted = 0
    for h, w in [(1, 1), (2, 9), (9, 2), (40, 40), (7, 130), (130, 7), (61, 77)]:
        grid = random_grid(rng, h, w)
        grid[rng.random((h, w)) < 0.5] = 1  # rooms: wide levels
        free = np.argwhere(grid)
        goal, start = (tuple(int(x) for x in free[i]) for i in rng.integers(len(free), size=2))
        expected = metrics._bfs_python(grid, goal)
        walks.clear()
        assert bfs.reach(grid, goal, start) == (int(expected[start]), int((expected >= 0).sum()))
        assert walks[0] == slots and len(walks) <= 2
        restarted += len(walks) == 2
    assert (restarted > 0) == (slots < 1 << 16)


def test_a_run_s_reach_is_the_distances_shortest_path_and_reachable_share():
    # both sides of PYTHON_BFS_CELLS: the Python walk's distances and the compiled count walk
    rng = np.random.default_rng(7)
    for h, w in ((31, 31), (513, 600), (600, 513)):
        grid = random_grid(rng, h, w)
        free = np.argwhere(grid)
        goal, start = (tuple(int(x) for x in free[i]) for i in rng.integers(len(free), size=2))
        if goal == start:
            continue
        m = from_grid(grid, start=start, goal=goal)
        d = metrics._bfs_python(m.grid, m.goal)
        expected = (metrics.shortest_path_length(m, d), metrics.reachable_pct(m, d))
        assert metrics.reach(m) == expected, (h, w)


def test_a_small_maze_s_bfs_imports_neither_scipy_nor_taichi():
    # importing either costs more than the walk: a sweep's maze maker and `tmaze train` skip them
    code = (
        "import sys; from tmaze.core import metrics; from tmaze.core.generate import generate; "
        "m = generate(201, 201, kind='paper', seed=1); metrics.shortest_path_length(m); "
        "assert 'scipy' not in sys.modules, 'scipy imported'; "
        "assert 'taichi' not in sys.modules, 'taichi imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_precomputed_distances_give_the_same_answers():
    m = generate(21, 21, kind="paper", seed=9)
    d = metrics.bfs_distances(m.grid, m.goal)
    assert metrics.shortest_path_length(m, d) == metrics.shortest_path_length(m) == d[m.start]
    assert metrics.reachable_pct(m, d) == metrics.reachable_pct(m) == 100.0
    assert np.array_equal(metrics.reachable_mask(m, d), m.grid == 1)
