"""Screenshots of deterministic states (pytest-textual-snapshot; `--snapshot-update` to accept).

Only states with no wall-time text: before learning starts, the help screen, and a finished run of
one agent on one thread with `show_timings=False` (no elapsed, moves/s or plots over time). The
sizes the issue names: 80 x 24 and 170 x 55, with maze41 (half blocks at 1:1) and a generated
201 x 201 maze (braille at 1:1 in 170 x 55, downscaled braille in 80 x 24).
"""

import time

import pytest
from conftest import DATA, ROOT

from tmaze.core.generate import generate
from tmaze.core.maze import load
from tmaze.learning.learner import make_config
from tui.app import make_app

SIZE = (110, 34)
SMALL, LARGE = (80, 24), (170, 55)
TIMEOUT_S = 60.0


def config():
    return make_config(
        episodes=400, max_moves=5000, agents=1, threads=1, seed=7, heuristic="deadend"
    )


def app_for(maze=None, **options):
    maze = maze or load(DATA / "maze15x15.txt")
    return make_app(maze, config(), show_timings=False, **options)


def maze41():
    return load(ROOT / "mazes" / "maze41.txt")


def until(predicate, what):
    async def run_before(pilot):
        app = pilot.app
        deadline = time.monotonic() + TIMEOUT_S
        while not predicate(app):
            assert app.return_code is None and app.state != "error", f"app died waiting for {what}"
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            await pilot.pause(0.02)
        await pilot.pause(0.1)

    return run_before


OPTIMUM_KNOWN = until(lambda app: app.shortest is not None and app.learner, "the BFS optimum")
DONE = until(lambda app: app.state == "done", "the end of learning")


def test_before_learning(snap_compare):
    assert snap_compare(app_for(autostart=False), terminal_size=SIZE, run_before=OPTIMUM_KNOWN)


def test_help_screen(snap_compare):
    assert snap_compare(
        app_for(autostart=False),
        terminal_size=SIZE,
        press=["question_mark"],
        run_before=OPTIMUM_KNOWN,
    )


def test_finished_run(snap_compare):
    assert snap_compare(app_for(), terminal_size=SIZE, run_before=DONE)


def test_finished_run_ascii(snap_compare):
    assert snap_compare(app_for(ascii=True), terminal_size=SIZE, run_before=DONE)


@pytest.mark.parametrize("size", [SMALL, LARGE], ids=["80x24", "170x55"])
def test_maze41_finished(snap_compare, size):
    assert snap_compare(app_for(maze41()), terminal_size=size, run_before=DONE)


@pytest.mark.parametrize("size", [SMALL, LARGE], ids=["80x24", "170x55"])
def test_maze201_before_learning(snap_compare, size):
    maze = generate(201, 201, kind="perfect", seed=0)
    assert snap_compare(
        app_for(maze, autostart=False), terminal_size=size, run_before=OPTIMUM_KNOWN
    )


def test_maze41_80x24_panel_hidden(snap_compare):
    assert snap_compare(
        app_for(maze41(), autostart=False),
        terminal_size=SMALL,
        press=["i"],
        run_before=OPTIMUM_KNOWN,
    )


def test_inspector_on_a_finished_run(snap_compare):
    """The cursor at (3, 5) of the 15x15 maze: the panel's values, distance and path, and the
    cell's greedy path drawn."""
    assert snap_compare(
        app_for(),
        terminal_size=SIZE,
        press=["c", "right", "right", "right", "right", "down", "down"],
        run_before=DONE,
    )


def test_compare_heuristics_finished(snap_compare):
    """Four heuristics on the 15x15 maze, one agent and one thread each, at their end (the plot
    follows wall time: not shown here)."""
    from tui.compare import CompareApp, parse_compare

    app = CompareApp(
        load(DATA / "maze15x15.txt"), parse_compare("heuristic", config()), show_timings=False
    )
    assert snap_compare(app, terminal_size=(120, 40), run_before=DONE)
