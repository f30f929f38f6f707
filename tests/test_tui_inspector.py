"""The cell inspector: the cursor (c, arrows, a click, Escape), and a panel whose numbers are the
engine's own values, mask and greedy path and the maze's BFS distance."""

import asyncio

from conftest import ROOT

from tmaze.core import metrics
from tmaze.core.generate import generate
from tmaze.core.maze import load
from tmaze.learning.learner import make_config
from tui.app import make_app
from tui.inspector import value_text

TIMEOUT_S = 120


def maze21():
    return load(ROOT / "mazes" / "maze21.txt")


def config(**overrides):
    options = dict(episodes=300, max_moves=3000, agents=1, threads=1, seed=3)
    return make_config(**{**options, **overrides})


async def wait_for(pilot, app, predicate, what):
    deadline = asyncio.get_running_loop().time() + TIMEOUT_S
    while not predicate():
        assert app.return_code is None and app.state != "error", f"app died waiting for {what}"
        assert asyncio.get_running_loop().time() < deadline, f"timed out waiting for {what}"
        await pilot.pause(0.02)


def expected_rows(app, cell):
    """What the panel must say for `cell`: the learner's values and the BFS distance."""
    r, c = cell
    values = app.learner.values()[r, c]
    distance = metrics.bfs_distances(app.maze.grid, app.maze.goal)[r, c]
    return values, int(distance)


def test_arrow_keys_and_a_click_pick_cells_whose_numbers_are_the_engines():
    async def run():
        app = make_app(maze21(), config(heuristic="deadend"), show_timings=False)
        async with app.run_test(size=(120, 40)) as pilot:
            await wait_for(pilot, app, lambda: app.state == "done", "the end of learning")
            await pilot.press("c")
            assert app.inspect_cell == app.maze.start and app.inspector.display
            assert not app.stats.display
            await pilot.press("right", "right", "down", "down")
            assert app.inspect_cell == (3, 3)
            info = app.inspection
            values, distance = expected_rows(app, (3, 3))
            assert info.values == tuple(values.tolist()) and info.distance == distance
            assert info.exact  # learning rate 1: D, the moves to the goal after the action
            text = app.inspector.render().plain
            assert "(3, 3)" in text and f"BFS distance {distance}" in text
            names = ("up", "down", "left", "right")
            for name, value, state in zip(names, values, info.states, strict=True):
                shown = "-" if state == "wall" else value_text(value, True)
                assert f"{name:<8}{shown:<10}{state}" in text, text
            # the states: walls from the grid, pruned from the engine's mask
            mask = int(app.learner.mask()[3, 3])
            initial = int(metrics.initial_mask(app.maze.grid).reshape(21, 21)[3, 3])
            for a, state in enumerate(info.states):
                assert state == (
                    "wall"
                    if not (initial >> a) & 1
                    else "pruned"
                    if not (mask >> a) & 1
                    else "available"
                )
            # the greedy path from the cell: the learner's, drawn, its length told against BFS
            path = app.learner.greedy_path_from((3, 3))
            assert (info.path == path).all() and info.reaches_goal
            assert f"greedy path  {len(path) - 1} moves" in text
            # a click on a drawn cell picks it (half blocks zoomed: x // zoom, 2y // zoom)
            view = app.view
            zoom = view.scale.zoom
            left = (view.content_size.width - view._rows.shape[1]) // 2
            top = (view.content_size.height - len(view._rows)) // 2
            # a terminal row whose two pixel rows are both maze row 5
            y = next(y for y in range(40) if (2 * y) // zoom == 5 == (2 * y + 1) // zoom)
            await pilot.click("#maze", offset=(left + 7 * zoom + 1, top + y + 1))  # +1: border
            assert app.inspect_cell == (5, 7)
            await pilot.press("escape")
            assert app.inspect_cell is None and app.stats.display and not app.inspector.display

    asyncio.run(asyncio.wait_for(run(), TIMEOUT_S))


def test_the_panel_follows_the_learning_live_and_when_paused():
    async def run():
        endless = config(episodes=10**6)
        app = make_app(maze21(), endless, show_timings=False, speed=3)
        async with app.run_test(size=(120, 40)) as pilot:
            await wait_for(pilot, app, lambda: app.progress is not None, "a first frame")
            await pilot.press("c")
            goal_side = (19, 18)
            app.set_cursor(goal_side)
            await wait_for(
                pilot,
                app,
                lambda: app.inspection.values is not None and app.inspection.cell == goal_side,
                "the values from the running learner",
            )
            await wait_for(
                pilot, app, lambda: app.inspection.reaches_goal, "the cell's path to the goal"
            )
            await pilot.press("space")  # pause: moving the cursor still reads the learner
            await wait_for(pilot, app, lambda: app.state == "paused", "the pause")
            await pilot.press("left")
            assert app.inspection.cell == (19, 17)
            await wait_for(
                pilot,
                app,
                lambda: app.inspection.cell == (19, 17) and app.inspection.values is not None,
                "the paused learner's values of the next cell",
            )
            values, distance = expected_rows(app, (19, 17))
            assert app.inspection.values == tuple(values.tolist())
            assert app.inspection.distance == distance

    asyncio.run(asyncio.wait_for(run(), TIMEOUT_S))


def test_on_a_scaled_down_maze_the_cursor_moves_by_one_dot_and_names_its_block():
    async def run():
        maze = generate(401, 401, seed=1)
        app = make_app(maze, config(), autostart=False, show_timings=False)
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.pause()
            shrink = app.view.scale.shrink
            assert app.view.scale.mode == "braille" and shrink > 1
            await pilot.press("c", "right", "down")
            info = app.inspection
            r0, r1, c0, c1 = info.block
            assert (r1 - r0 + 1, c1 - c0 + 1) == (shrink, shrink)
            assert r0 == shrink and c0 == shrink  # one dot right and down from the start's
            assert r0 <= info.cell[0] <= r1 and c0 <= info.cell[1] <= c1
            block = maze.grid[r0 : r1 + 1, c0 : c1 + 1]
            assert maze.grid[info.cell] != 0 or not block.any()  # an open cell of the block
            text = app.inspector.render().plain
            assert f"rows {r0}-{r1}, cols {c0}-{c1}" in text
            distances = metrics.bfs_distances(maze.grid, maze.goal)
            assert info.distance == int(distances[info.cell])

    asyncio.run(asyncio.wait_for(run(), TIMEOUT_S))


def test_the_cursor_and_its_path_are_drawn():
    async def run():
        app = make_app(maze21(), config(heuristic="deadend"), show_timings=False, ascii=True)
        async with app.run_test(size=(120, 40)) as pilot:
            await wait_for(pilot, app, lambda: app.state == "done", "the end of learning")
            await pilot.press("c", "right", "right", "down", "down")
            view = app.view
            lines = [view.render_line(y).text for y in range(view.content_size.height)]
            rows = [line.strip() for line in lines if line.strip()]
            assert rows[3][3] == "X"  # the cursor
            path = app.inspection.path
            drawn = {(int(r), int(c)) for r, c in path[1:-1]}
            assert all(rows[r][c] in "o@S" for r, c in drawn)

    asyncio.run(asyncio.wait_for(run(), TIMEOUT_S))


def test_the_inspector_stays_on_through_a_restart_and_a_new_maze():
    async def run():
        maze = generate(15, 15, seed=4)
        app = make_app(maze, config(), show_timings=False, kind="perfect", maze_seed=4)
        async with app.run_test(size=(120, 40)) as pilot:
            await wait_for(pilot, app, lambda: app.state == "done", "the end of learning")
            await pilot.press("c", "right", "right")
            assert app.inspect_cell == (1, 3)
            await pilot.press("r")  # the same cell on the new run; its values come back
            await wait_for(pilot, app, lambda: app.state == "done", "the restarted run")
            await wait_for(
                pilot,
                app,
                lambda: app.inspection is not None and app.inspection.values is not None,
                "the new run's values",
            )
            assert app.inspect_cell == (1, 3) and app.inspector.display
            await pilot.press("n")
            await wait_for(pilot, app, lambda: app.loading is None, "the new maze")
            await wait_for(pilot, app, lambda: app.state == "done", "learning the new maze")
            await wait_for(
                pilot,
                app,
                lambda: app.inspection is not None and app.inspection.values is not None,
                "the new maze's values",
            )
            info = app.inspection
            distances = metrics.bfs_distances(app.maze.grid, app.maze.goal)
            expected = int(distances[info.cell]) if distances[info.cell] >= 0 else None
            assert info.distance == (expected if info.free else None)
            assert info.values == tuple(app.learner.values()[info.cell].tolist())

    asyncio.run(asyncio.wait_for(run(), TIMEOUT_S))
