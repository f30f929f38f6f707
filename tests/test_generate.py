"""Generators: both kinds, any size from 5, seeded, braided; the committed mazes/ reproduce."""

import re
import shlex

import numpy as np
import pytest
from conftest import ROOT

from tmaze.core import metrics
from tmaze.core.generate import generate
from tmaze.core.maze import MazeError, load

SIZES = [(5, 5), (6, 6), (7, 7), (10, 10), (11, 15), (12, 9), (21, 35), (35, 21), (8, 13)]


def loops(grid) -> int:
    """Independent cycles of the free-cell graph (0 for a tree)."""
    return metrics.edge_count(grid) - int(np.count_nonzero(grid)) + 1


@pytest.mark.parametrize("kind", ["perfect", "paper"])
@pytest.mark.parametrize("h,w", SIZES)
def test_shape_border_and_connectivity(kind, h, w):
    m = generate(h, w, kind=kind, seed=3)
    g = m.grid
    assert g.shape == (h, w)
    assert not g[0].any() and not g[-1].any() and not g[:, 0].any() and not g[:, -1].any()
    assert metrics.is_connected(g)
    assert m.start == (1, 1) and g[1, 1]
    assert metrics.shortest_path_length(m) is not None
    # Every room (odd row, odd column inside the carved part) is carved; no even-even cell is.
    carved_h, carved_w = h - 1 - (h % 2 == 0), w - 1 - (w % 2 == 0)
    assert g[1:carved_h:2, 1:carved_w:2].all()
    assert not g[0::2, 0::2].any()
    if h % 2 == 0:  # even sizes carve only the (n-1) part: the last two rows are wall
        assert not g[-2].any()
    if w % 2 == 0:
        assert not g[:, -2].any()


@pytest.mark.parametrize("h,w", SIZES + [(41, 41)])
def test_perfect_is_a_tree(h, w):
    g = generate(h, w, kind="perfect", seed=1).grid
    assert metrics.edge_count(g) == np.count_nonzero(g) - 1
    assert metrics.is_perfect(g)


def test_paper_kind_has_loops_as_the_authors_mazes():
    # DESIGN.md: about 0.3 cycles per room, shortest paths near the Manhattan distance.
    m = generate(61, 61, kind="paper", seed=0)
    rooms = 30 * 30
    assert 0.2 < loops(m.grid) / rooms < 0.4
    manhattan = (m.goal[0] - m.start[0]) + (m.goal[1] - m.start[1])
    assert manhattan <= metrics.shortest_path_length(m) < 1.3 * manhattan


@pytest.mark.parametrize("kind", ["perfect", "paper"])
def test_deterministic_per_seed(kind):
    a = generate(31, 25, kind=kind, seed=42)
    b = generate(31, 25, kind=kind, seed=42)
    c = generate(31, 25, kind=kind, seed=43)
    assert np.array_equal(a.grid, b.grid) and a.digest() == b.digest()
    assert not np.array_equal(a.grid, c.grid)
    assert a.source == f"generated:{kind}:31x25:seed=42"


def test_braid_makes_loops_and_removes_dead_ends():
    plain = generate(41, 41, kind="perfect", seed=5)
    half = generate(41, 41, kind="perfect", seed=5, braid=0.5)
    full = generate(41, 41, kind="perfect", seed=5, braid=1.0)
    ends = metrics.dead_ends(plain.grid)
    assert loops(plain.grid) == 0
    assert 0 < loops(half.grid) < loops(full.grid)
    assert metrics.dead_ends(full.grid) == 0
    # About half removed (a knock that joins two dead ends removes both, so at least half).
    assert metrics.dead_ends(half.grid) <= ends - round(0.5 * ends) + 1
    assert metrics.dead_ends(half.grid) > 0
    # Braiding only adds free cells (knocks walls down), never closes the tree's passages.
    assert np.all(half.grid >= plain.grid)
    assert metrics.is_connected(half.grid)
    assert "braid=0.5" in half.source
    assert np.array_equal(half.grid, generate(41, 41, kind="perfect", seed=5, braid=0.5).grid)


@pytest.mark.parametrize(
    "args,words",
    [
        ((4, 9), "at least 5x5"),
        ((9, 3), "at least 5x5"),
        ((9, 9, "kruskal"), "unknown maze kind"),
        ((9, 9, "perfect", 0, 1.5), "between 0 and 1"),
        ((9, 9, "paper", 0, -0.1), "between 0 and 1"),
        ((9, 9, "paper", 0, 0.0, "numba"), "unknown carver"),
    ],
)
def test_bad_arguments(args, words):
    with pytest.raises(MazeError, match=words):
        generate(*args)


def test_1001_square_maze_generates():
    # Speed is measured in bench/; here a 1001 x 1001 maze is built and is a tree.
    m = generate(1001, 1001, kind="perfect", seed=0)
    assert metrics.is_perfect(m.grid)
    assert m.free_cells == 2 * 500 * 500 - 1


# (h, w) for the compiled carve and braid: odd and even sides, and two that take several draw
# batches (more than 65,536 steps), so the paper walk's refill and stack growth run too.
COMPILED_SIZES = [(5, 5), (6, 6), (7, 12), (21, 35), (40, 41), (100, 101), (341, 341), (521, 520)]


@pytest.mark.parametrize("kind", ["perfect", "paper"])
@pytest.mark.parametrize("h,w", COMPILED_SIZES)
def test_taichi_carve_gives_the_python_walks_maze_bit_for_bit(kind, h, w):
    # The big ones braid every dead end: more than one refill of the braid kernel's draws.
    seeds_braids = [(0, 0.0), (7, 0.0), (3, 0.5)] if h * w < 20_000 else [(11, 1.0)]
    for seed, braid in seeds_braids:
        ref = generate(h, w, kind=kind, seed=seed, braid=braid, carver="python")
        fast = generate(h, w, kind=kind, seed=seed, braid=braid, carver="taichi")
        # Equal grids with braid also mean the carve left the generator in the same state.
        assert np.array_equal(ref.grid, fast.grid), (seed, braid)
        assert ref.digest() == fast.digest()


def test_taichi_carve_after_taichi_was_initialised_again():
    # As in a sweep or bench process: the engine may init Taichi with another thread count after
    # (or before) a carve; the carve kernels then recompile and still give the same maze.
    from tmaze.engine import runtime

    generate(21, 21, carver="taichi")
    runtime.init(2 if runtime.threads() == 1 else 1)  # another thread count: a ti.reset
    ref = generate(31, 41, kind="paper", seed=4, braid=0.5, carver="python")
    assert np.array_equal(
        generate(31, 41, kind="paper", seed=4, braid=0.5, carver="taichi").grid, ref.grid
    )
    assert np.array_equal(
        generate(31, 41, seed=4, carver="taichi").grid, generate(31, 41, seed=4).grid
    )


def test_auto_carver_uses_the_kernels_from_the_room_threshold(monkeypatch):
    from tmaze.core import generate as gen

    used, real = [], gen._carve_compiled
    monkeypatch.setattr(gen, "_carve_compiled", lambda *a: used.append(a) or real(*a))
    reference = generate(21, 23, kind="paper", seed=2, carver="python")  # 10 x 11 rooms
    for threshold, compiled in ((10 * 11 + 1, False), (10 * 11, True)):
        monkeypatch.setattr(gen, "KERNEL_MIN_ROOMS", threshold)
        used.clear()
        assert np.array_equal(generate(21, 23, kind="paper", seed=2).grid, reference.grid)
        assert len(used) == compiled


def committed_mazes():
    """(file, argv) for every `tmaze generate ... -o mazes/F` line of mazes/README.md."""
    text = (ROOT / "mazes" / "README.md").read_text()
    out = []
    for cmd in re.findall(r"`(tmaze generate [^`]*)`", text):
        argv = shlex.split(cmd)[1:]
        out.append((argv[argv.index("-o") + 1], argv))
    return out


def test_readme_lists_every_committed_maze():
    listed = {f for f, _ in committed_mazes()}
    on_disk = {f"mazes/{p.name}" for p in (ROOT / "mazes").glob("*.txt")}
    assert listed == on_disk
    sizes = {load(ROOT / f).height for f in listed}
    assert {7, 10, 11, 15, 21, 31, 41, 55, 77} <= sizes


@pytest.mark.parametrize(
    "file,argv", committed_mazes(), ids=lambda x: x if isinstance(x, str) else ""
)
def test_committed_maze_is_reproduced_by_its_readme_command(tmp_path, file, argv):
    from tmaze.cli import main

    argv = list(argv)
    argv[argv.index("-o") + 1] = str(tmp_path / "m.txt")
    assert main(argv) == 0
    assert (tmp_path / "m.txt").read_bytes() == (ROOT / file).read_bytes()


def test_generate_refuses_a_maze_that_would_not_fit_in_memory(monkeypatch, capsys, tmp_path):
    from tmaze.cli import main
    from tmaze.core import config
    from tmaze.core import generate as gen

    out = tmp_path / "m.txt"
    need = gen.GENERATE_BYTES_PER_CELL * 101 * 101
    monkeypatch.setattr(config, "available_memory", lambda: need - 1)
    assert main(["generate", "101", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "101x101 maze needs" in err and "GiB" in err and err.count("\n") == 1
    assert not out.exists()
    monkeypatch.setattr(config, "available_memory", lambda: need)
    assert main(["generate", "101", "-o", str(out)]) == 0
    assert load(out).height == 101
