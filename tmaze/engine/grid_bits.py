"""A grid's free cells as bits: what the compiled BFS visits (tmaze.engine.bfs); numpy only, so a
run makes them for a child process's BFS before Taichi starts (tmaze.learning.reach)."""

import numpy as np

BITS_BLOCK_ROWS = 1 << 10
"""Padded rows per block of open_bits (a multiple of 8: each block is whole bytes)."""


def open_bits(grid: np.ndarray) -> np.ndarray:
    """The free cells of `grid` padded with a ring of walls, as bits (little-endian in each byte):
    the compiled BFS's cells still to visit (tmaze.engine.bfs.reach_of_bits). Built a block of
    rows at a time: 1 bit a cell instead of a padded byte grid (32 MB, not 256 MB, at 16001 x
    16001)."""
    h, w = grid.shape
    blocks = []
    for r0 in range(0, h + 2, BITS_BLOCK_ROWS):  # padded rows r0 .. r1 - 1
        r1 = min(h + 2, r0 + BITS_BLOCK_ROWS)
        block = np.zeros((r1 - r0, w + 2), bool)
        lo, hi = max(r0, 1), min(r1, h + 1)  # its rows of the grid, padded numbering
        if lo < hi:
            np.not_equal(grid[lo - 1 : hi - 1], 0, out=block[lo - r0 : hi - r0, 1:-1])
        blocks.append(np.packbits(block, bitorder="little"))
    return np.concatenate(blocks)
