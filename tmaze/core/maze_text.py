"""Where a maze text's cells are: the byte tables and whole-buffer views that
tmaze.core.maze.loads builds a grid from (the file formats are described there). Nothing here
raises: loads names any problem, with the file and line."""

import numpy as np

NL, TAB, SPACE, COMMA = 10, 9, 32, 44
ASCII_FREE = b" .SGE"


def byte_table(chars: bytes) -> np.ndarray:
    t = np.zeros(256, dtype=bool)
    t[list(chars)] = True
    return t


PAPER_BYTES = b"01\t ,\n"
ASCII_BYTES = b"#" + ASCII_FREE + b"\n"
PAPER_OK = byte_table(PAPER_BYTES)
ASCII_OK = byte_table(ASCII_BYTES)
ASCII_FREE_T = byte_table(ASCII_FREE)


def line_of(data: bytes, pos: int) -> int:
    """1-based line number of byte offset `pos`."""
    return data.count(b"\n", 0, pos) + 1


# A paper text in the writer's layout is read in place (savetxt_grid). Any other text is parsed
# from `cells`: the text with paper separators deleted, so that every byte but a newline is one
# cell. Whole-buffer bytes methods (translate, find, count) and one numpy view do the work: no
# per-byte temporaries, so a 32 MB file costs little more than itself and its grid in memory.


def row_lengths(cells: bytes, fmt: str) -> tuple[np.ndarray, int]:
    """(cells per line, number of maze rows): lines after the last non-blank one are dropped
    (blank: empty once separators are gone; for ascii, spaces only)."""
    nl = np.flatnonzero(np.frombuffer(cells, dtype=np.uint8) == NL)
    starts = np.concatenate([[0], nl + 1])
    counts = np.concatenate([nl, [len(cells)]]) - starts
    last = len(cells.rstrip(b" \n" if fmt == "ascii" else b"\n")) - 1  # the last cell that counts
    return counts, int(np.searchsorted(nl, last)) + 1


def uniform_rows(cells: bytes, fmt: str) -> tuple[int, int] | None:
    """(rows, cells per row) when every line holds as many cells and the last line is a maze row
    (what writers write), from byte counts and one strided read; None: row_lengths tells."""
    width, newlines = cells.find(b"\n"), cells.count(b"\n")
    rows = newlines + (len(cells) != newlines * (width + 1))
    if width <= 0 or len(cells) != rows * (width + 1) - (rows > newlines):
        return None
    ends = np.frombuffer(cells, np.uint8, count=newlines * (width + 1))[width :: width + 1]
    last = cells[(rows - 1) * (width + 1) :].strip(b" \n" if fmt == "ascii" else b"\n")
    return (rows, width) if last and (ends == NL).all() else None  # a blank last line: no row


def cell_view(cells: bytes, n_rows: int, width: int) -> np.ndarray:
    """(n_rows, width) uint8 view of the cell bytes, once every row is known to hold `width`."""
    need = n_rows * (width + 1)
    if len(cells) < need:  # the last row has no newline
        cells += b"\n"
    return np.frombuffer(cells, dtype=np.uint8, count=need).reshape(n_rows, width + 1)[:, :width]


def savetxt_grid(data: bytes) -> np.ndarray | None:
    """The grid of a paper text laid out as the writer and numpy.savetxt lay it out: on every
    line each cell followed by one separator (tab, space or comma, the same throughout), the
    last by a newline. None when the text is not so laid out: the general parse then reads it,
    and names any problem.

    Each cell and the byte after it are read as one little-endian 16-bit number, the cell's
    "0" or "1" plus 256 times that byte: one subtraction of the expected pair tells the cell's
    value, and anything but the expected bytes gives more than 1 (no copy of the text without
    its separators, a block of rows at a time)."""
    line = data.find(b"\n") + 1
    if line < 2 or line % 2 or len(data) % line:
        return None
    rows, width = len(data) // line, line // 2
    sep = data[1]
    if width > 1 and sep not in (TAB, SPACE, COMMA):
        return None
    zero = np.full(width, sep * 256 + ord("0"), np.uint16)
    zero[-1] = NL * 256 + ord("0")
    pairs = np.frombuffer(data, "<u2").reshape(rows, width)
    grid = np.empty((rows, width), np.uint8)
    block = max(1, PARSE_BLOCK_BYTES // line)
    step = np.empty((min(block, rows), width), np.uint16)
    for r in range(0, rows, block):
        d = step[: min(block, rows - r)]
        np.subtract(pairs[r : r + block], zero, out=d)  # wraps below the expected pair
        if d.max() > 1:
            return None
        grid[r : r + block] = d
    return grid


PARSE_BLOCK_BYTES = 1 << 22
"""Bytes of text savetxt_grid checks at a time: its comparison's temporary stays in the cache."""
