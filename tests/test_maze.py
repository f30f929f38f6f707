"""Maze files: the paper's files, every accepted spelling, round trips, and every bad input."""

import os

import numpy as np
import pytest
from helpers import DATA, PAPER_FILES, TESTS
from hypothesis import example, given, settings
from hypothesis import strategies as st

from tmaze.core import maze as maze_module
from tmaze.core import maze_text
from tmaze.core.maze import MazeError, default_goal, dumps, from_grid, load, loads, save

GRID5 = np.array(
    [
        [0, 0, 0, 0, 0],
        [0, 1, 1, 1, 0],
        [0, 1, 0, 1, 0],
        [0, 1, 0, 1, 0],
        [0, 0, 0, 0, 0],
    ],
    dtype=np.uint8,
)


# --------------------------------------------------------------------------------------------------
# Reading what exists


@pytest.mark.parametrize("path", PAPER_FILES, ids=lambda p: p.name)
def test_paper_files_load_with_default_start_and_goal(path):
    text = path.read_text()
    assert not text.endswith("\n")  # the paper's files have no final newline: must still load
    m = load(path)
    rows = [list(map(int, line.split("\t"))) for line in text.splitlines()]
    assert np.array_equal(m.grid, np.array(rows))
    assert m.start == (1, 1)
    assert m.goal == (m.height - 2, m.width - 2)
    assert m.source == str(path)
    # The writer is numpy.savetxt(fmt="%d", delimiter="\t"): the same bytes plus the final newline.
    assert dumps(m) == text + "\n"


def test_writer_is_numpy_savetxt(tmp_path):
    m = load(DATA / "maze15x15MultiSol.txt")
    np.savetxt(tmp_path / "np.txt", m.grid, fmt="%d", delimiter="\t")
    assert dumps(m) == (tmp_path / "np.txt").read_text()


@pytest.mark.parametrize(
    "text",
    [
        "00000\n01110\n01010\n01010\n00000\n",
        "0\t0\t0\t0\t0\n0\t1\t1\t1\t0\n0\t1\t0\t1\t0\n0\t1\t0\t1\t0\n0\t0\t0\t0\t0",
        "0 0 0 0 0\n0 1 1 1 0\n0 1 0 1 0\n0 1 0 1 0\n0 0 0 0 0\n",
        "0,0,0,0,0\n0,1,1,1,0\n0,1,0,1,0\n0,1,0,1,0\n0,0,0,0,0\n",
        "0, 0, 0, 0, 0\r\n0, 1, 1, 1, 0\r\n0, 1, 0, 1, 0\r\n0, 1, 0, 1, 0\r\n0, 0, 0, 0, 0\r\n",
        "00000\n01110\n01010\n01010\n00000\n\n  \n\t\n",  # blank trailing lines
        "\ufeff00000\n01110\n01010\n01010\n00000",  # a byte-order mark
        "#####\n#   #\n# # #\n# # #\n#####\n",
        "#####\n#...#\n#.#.#\n#.#.#\n#####",
        "#####\r\n#   #\r\n# # #\r\n# # #\r\n#####\r\n\r\n",
    ],
    ids=[
        "paper-nosep",
        "paper-tab",
        "paper-space",
        "paper-comma",
        "paper-crlf",
        "blank-tail",
        "bom",
        "ascii-space",
        "ascii-dot",
        "ascii-crlf",
    ],
)
def test_every_spelling_reads_the_same_grid(text):
    m = loads(text, goal=(3, 3))
    assert np.array_equal(m.grid, GRID5)
    assert (m.start, m.goal) == ((1, 1), (3, 3))


def test_ascii_markers_set_start_and_goal_and_options_win():
    text = "#####\n#G  #\n# # #\n#S#E#\n#####\n"
    with pytest.raises(MazeError, match=r"second goal \(G or E\) marker"):
        loads(text)
    m = loads("#####\n#G  #\n# # #\n#S# #\n#####\n")
    assert (m.start, m.goal) == ((3, 1), (1, 1))
    m = loads("#####\n#E  #\n# # #\n#S# #\n#####\n", start=(1, 3), goal=(3, 3))
    assert (m.start, m.goal) == ((1, 3), (3, 3))


def test_free_cells_on_the_edge_are_allowed():
    m = loads("1 1 1\n0 0 1\n", start=(0, 0), goal=(1, 2))
    assert m.free_cells == 4
    assert m.start == (0, 0)


def test_detection_and_override():
    # A paper file read as ASCII: '0' is not an ASCII-art character.
    with pytest.raises(MazeError, match=r"^<string>:1: unknown character '0' in column 1"):
        loads("00000\n01110\n", fmt="ascii")
    # An ASCII file read as paper.
    with pytest.raises(MazeError, match=r"^<string>:1: unknown character '#' in column 1"):
        loads("#####\n#S G#\n#####\n", fmt="paper")
    with pytest.raises(MazeError, match="unknown maze format"):
        loads("0", fmt="png")


def test_default_goal_steps_up_left_until_free():
    g = np.ones((6, 6), dtype=np.uint8)
    g[4, 4] = 0
    assert default_goal(g) == (3, 3)
    g[1:5, 1:5] = 0
    assert default_goal(g) is None
    with pytest.raises(MazeError, match="default goal"):
        from_grid(g)


def test_save_writes_atomically_and_reads_back(tmp_path, maze7):
    path = tmp_path / "out.txt"
    save(maze7, path, "ascii")
    back = load(path)
    assert np.array_equal(back.grid, maze7.grid) and back.goal == maze7.goal
    assert os.listdir(tmp_path) == ["out.txt"]  # no temporary file left beside it


@pytest.mark.slow
def test_reading_a_4096_square_file_is_vectorised(tmp_path):
    # Not a timing test (benchmarks measure speed): it proves a big file parses at all, quickly
    # enough to sit in the unit tests, which a per-character Python loop could not.
    g = (np.random.default_rng(1).random((4096, 4096)) < 0.6).astype(np.uint8)
    g[1, 1] = g[4094, 4094] = 1
    path = tmp_path / "big.txt"
    path.write_text(dumps(from_grid(g)))  # what numpy.savetxt writes (test above), only faster
    m = load(path)
    assert np.array_equal(m.grid, g)


# --------------------------------------------------------------------------------------------------
# Round trips


@st.composite
def mazes(draw):
    h = draw(st.integers(1, 12))
    w = draw(st.integers(1, 12))
    cells = draw(st.lists(st.booleans(), min_size=h * w, max_size=h * w))
    grid = np.array(cells, dtype=np.uint8).reshape(h, w)
    free = np.argwhere(grid)
    if len(free) < 2:
        grid[0, 0] = 1
        grid[-1, -1] = 1
        if h * w < 2:
            grid = np.ones((1, 2), dtype=np.uint8)
        free = np.argwhere(grid)
    i = draw(st.integers(0, len(free) - 1))
    j = draw(st.integers(0, len(free) - 2))
    j += j >= i
    return from_grid(grid, start=tuple(free[i]), goal=tuple(free[j]))


@settings(max_examples=200, deadline=None)
@given(mazes())
def test_round_trip_ascii_keeps_grid_start_goal(m):
    text = dumps(m, "ascii")
    assert not any(line.endswith(" ") for line in text.splitlines())
    back = loads(text)  # detected, markers give start and goal
    assert np.array_equal(back.grid, m.grid)
    assert (back.start, back.goal) == (m.start, m.goal)
    assert back.digest() == m.digest()


@settings(max_examples=200, deadline=None)
@given(mazes())
def test_round_trip_paper_keeps_grid(m):
    text = dumps(m, "paper")
    back = loads(text, fmt="paper", start=m.start, goal=m.goal)
    assert np.array_equal(back.grid, m.grid)
    assert back.digest() == m.digest()


def test_round_trip_paper_defaults_through_a_file(tmp_path, maze7):
    save(maze7, tmp_path / "m.txt")
    back = load(tmp_path / "m.txt")
    assert back.digest() == maze7.digest()


# --------------------------------------------------------------------------------------------------
# The row check's two ways: uniform rows at a glance, anything else line by line


def _without_the_glance(call):
    """`call()` with the uniform-rows check and the writer's layout refused, so every row goes
    through row_lengths."""
    with pytest.MonkeyPatch.context() as m:
        m.setattr(maze_text, "uniform_rows", lambda cells, fmt: None)
        m.setattr(maze_text, "savetxt_grid", lambda data: None)
        return call()


def _outcome(call):
    try:
        m = call()
    except MazeError as e:
        return str(e)
    return m.grid.tobytes(), m.grid.shape, m.start, m.goal


REPO_MAZES = sorted((TESTS.parent / "mazes").glob("*.txt"))


@pytest.mark.parametrize("path", PAPER_FILES + REPO_MAZES, ids=lambda p: p.name)
def test_shipped_mazes_take_the_glance_and_read_as_line_by_line(path):
    data = path.read_bytes()
    fmt = maze_module.detect_format(data)
    cells = data.translate(None, b"\t ,") if fmt == "paper" else data
    assert maze_text.uniform_rows(cells, fmt) is not None
    direct = _outcome(lambda: load(path))
    assert direct == _outcome(lambda: _without_the_glance(lambda: load(path)))
    assert isinstance(direct, tuple)


@st.composite
def maze_texts(draw):
    """Texts near the valid ones: either format, any separator and line end, with or without
    the final newline, blank tails, and now and then a short, long, empty or blank row."""
    h, w = draw(st.integers(1, 7)), draw(st.integers(1, 7))
    grid = np.array(draw(st.lists(st.booleans(), min_size=h * w, max_size=h * w)), np.uint8)
    grid = grid.reshape(h, w)
    ascii_art = draw(st.booleans())
    if ascii_art:
        rows = ["".join(draw(st.sampled_from("# .SG")) if c else "#" for c in row) for row in grid]
    else:
        sep = draw(st.sampled_from(["", "\t", " ", ",", ", "]))
        rows = [sep.join(str(c) for c in row) for row in grid]
    damage = draw(st.sampled_from(["none"] * 4 + ["short", "long", "empty", "blank"]))
    if damage != "none":
        i = draw(st.integers(0, h - 1))
        rows[i] = {
            "short": rows[i][:-1],
            "long": rows[i] + rows[i][-1],
            "empty": "",
            "blank": " " * len(rows[i]),
        }[damage]
    end = draw(st.sampled_from(["\n", "\r\n"]))
    text = end.join(rows) + draw(st.sampled_from(["", end, end + end, end + "  " + end]))
    return text.encode()


@settings(max_examples=400, deadline=None)
@given(maze_texts())
@example(b"#####\n#S G#\n     \n")  # a blank last line as wide as the rows: not a row
@example(b"#####\n#S G#\n     ")
@example(b"01\n10\n\n")
def test_the_glance_and_the_line_by_line_check_read_every_text_alike(text):
    read = lambda: loads(text, source="t")  # noqa: E731
    assert _outcome(read) == _outcome(lambda: _without_the_glance(read))


@st.composite
def savetxt_texts(draw):
    """The writer's layout (a cell, a separator, ..., a newline), with now and then one byte
    changed: another separator, a CR, a byte that is no cell, no last newline."""
    h, w = draw(st.integers(1, 6)), draw(st.integers(1, 6))
    grid = np.array(draw(st.lists(st.booleans(), min_size=h * w, max_size=h * w)), np.uint8)
    sep = draw(st.sampled_from(["\t", " ", ","]))
    text = bytearray(
        "".join(sep.join(str(c) for c in row) + "\n" for row in grid.reshape(h, w)).encode()
    )
    if draw(st.booleans()):
        text[draw(st.integers(0, len(text) - 1))] = ord(draw(st.sampled_from("\t ,\r\n012#S.")))
    if draw(st.integers(0, 5)) == 0:
        text = text[:-1]
    return bytes(text)


@settings(max_examples=400, deadline=None)
@given(savetxt_texts())
@example(b"0\n1\n")
@example(b"1\t0\n0,1\n")  # two separators
def test_the_writers_layout_reads_as_the_general_parse_reads_it(text):
    read = lambda: loads(text, source="t")  # noqa: E731
    assert _outcome(read) == _outcome(lambda: _without_the_glance(read))


def test_the_writers_own_text_is_read_in_its_layout():
    """What dumps writes (and numpy.savetxt) takes the strided reading, not the general parse."""
    grid = (np.random.default_rng(3).random((9, 14)) < 0.5).astype(np.uint8)
    grid[1, 1] = grid[7, 12] = 1
    text = dumps(from_grid(grid, start=(1, 1), goal=(7, 12))).encode()
    for sep in b"\t ,":
        read = maze_text.savetxt_grid(text.replace(b"\t", bytes([sep])))
        assert read is not None and np.array_equal(read, grid)


# --------------------------------------------------------------------------------------------------
# Bad input: one line naming file and line


BAD = [
    # (content, load options, line, words in the message)
    (b"", {}, 1, "empty file"),
    (b"\n  \n\n", {}, 1, "empty file"),
    (b"0 0 0\n0 1 1\n0 \xff 0\n", {}, 3, "not UTF-8"),
    (b"0 0 0\n0 1\x00 1\n", {}, 2, "binary data"),
    (b"00000\n01110\n0110\n01110\n", {}, 3, "line 3 has 4 cells, line 1 has 5"),
    (b"#####\n#S  #\n#   \n#  G#\n", {}, 3, "line 3 has 4 cells, line 1 has 5"),
    (b"00000\n01110\n\n01110\n00000\n", {}, 3, "empty line inside the maze"),
    (b"0 0 0 0\n0 1 1 0\n0 1 2 0\n", {}, 3, "unknown character '2' in column 5"),
    (b"#####\n#S  #\n# x #\n#  G#\n", {}, 3, "unknown character 'x' in column 3"),
    ("#####\n#S é#\n#  G#\n#####\n".encode(), {}, 2, "unknown character 'é' in column 4"),
    (b"#####\n#S G#\n#\t  #\n#####\n", {}, 3, "unknown character '\\t' in column 2"),
    (b"000\n000\n000\n", {}, 1, "no free cell"),
    (b"#####\n#   #\n#####\n", {"start": (0, 2), "goal": (1, 3)}, 1, "start (0,2) is on a wall"),
    (b"00000\n01110\n01110\n00000\n", {"goal": (3, 2)}, 4, "goal (3,2) is on a wall"),
    (
        b"00000\n01110\n01110\n00000\n",
        {"goal": (2, 2), "start": (2, 2)},
        3,
        "start and goal are the same cell (2,2)",
    ),
    (b"#####\n#S S#\n#  G#\n#####\n", {}, 2, "a second S marker in column 4"),
    (b"#####\n#S G#\n# E #\n#####\n", {}, 3, "a second goal (G or E) marker in column 3"),
    (b"00000\n01110\n01110\n01110\n00000\n", {"max_cells": 12}, 3, "more than --max-cells 12"),
    (b"0\t0\t0\n0\t1\t0\n0\t1\t0\n0\t0\t0\n", {"max_cells": 7}, 3, "more than --max-cells 7"),
]


@pytest.mark.parametrize("content,options,line,words", BAD, ids=[b[3] for b in BAD])
def test_bad_input_names_file_and_line(write_maze, content, options, line, words):
    path = write_maze(content)
    with pytest.raises(MazeError) as e:
        load(path, **options)
    msg = str(e.value)
    assert msg.startswith(f"{path}:{line}: "), msg
    assert words in msg
    assert "\n" not in msg


@pytest.mark.parametrize(
    "options,words",
    [
        ({"start": (9, 1)}, "start (9,1) is outside the 4x5 grid"),
        ({"goal": (-1, 1)}, "goal (-1,1) is outside the 4x5 grid"),
    ],
)
def test_cells_outside_the_grid(write_maze, options, words):
    path = write_maze("00000\n01110\n01110\n00000\n")
    with pytest.raises(MazeError, match=rf"^{path}: ") as e:
        load(path, **options)
    assert words in str(e.value)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(MazeError, match=rf"^{tmp_path}/nope.txt: no such file$"):
        load(tmp_path / "nope.txt")
    with pytest.raises(MazeError, match=rf"^{tmp_path}: is a directory"):
        load(tmp_path)


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root reads any file")
def test_unreadable_file(write_maze):
    path = write_maze("00000\n01110\n00000\n")
    path.chmod(0)
    with pytest.raises(MazeError, match=rf"^{path}: cannot read"):
        load(path)


def test_huge_file_is_refused_before_reading(write_maze):
    path = write_maze("1" * 2_000_000)
    with pytest.raises(MazeError, match=rf"^{path}:1: .*more than --max-cells 1000"):
        load(path, max_cells=1000)
