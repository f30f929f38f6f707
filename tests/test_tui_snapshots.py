"""Screenshots of deterministic states (pytest-textual-snapshot; `--snapshot-update` to accept).

Only states with no wall-time text: before learning starts, the help screen, and a finished run of
one agent on one thread with `show_timings=False` (no elapsed, moves/s or plots over time).
"""

import time

from conftest import DATA

from tmaze.learn import make_config
from tmaze.maze import load
from tui.app import make_app

SIZE = (110, 34)
TIMEOUT_S = 30.0


def config():
    return make_config(episodes=400, max_moves=5000, agents=1, threads=1, seed=7,
                       heuristic="deadend")


def app_for(**options):
    return make_app(load(DATA / "maze15x15.txt"), config(), show_timings=False, **options)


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


def test_before_learning(snap_compare):
    assert snap_compare(app_for(autostart=False), terminal_size=SIZE,
                        run_before=until(lambda app: app.shortest is not None, "the BFS optimum"))


def test_help_screen(snap_compare):
    assert snap_compare(app_for(autostart=False), terminal_size=SIZE, press=["question_mark"],
                        run_before=until(lambda app: app.shortest is not None, "the BFS optimum"))


def test_finished_run(snap_compare):
    assert snap_compare(app_for(), terminal_size=SIZE,
                        run_before=until(lambda app: app.state == "done", "the end of learning"))


def test_finished_run_ascii(snap_compare):
    assert snap_compare(app_for(ascii=True), terminal_size=SIZE,
                        run_before=until(lambda app: app.state == "done", "the end of learning"))
