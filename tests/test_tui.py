"""The Textual app: the maze view's drawing (pure numpy), and Pilot tests of the live app driving
the real Learner on tiny mazes with tiny budgets."""

import asyncio
import functools
import time

import numpy as np
import pytest
from helpers import DATA, wait_for

from tmaze.core.config import STARTS
from tmaze.core.maze import from_grid, load
from tmaze.learning.learner import UNBOUNDED_EPISODES, Learner, Snapshot, make_config
from tui import raster as mv
from tui.app import make_app
from tui.help import HelpScreen, PathPrompt
from tui.run_control import SPEEDS

SIZE = (120, 40)
TIMEOUT_S = 30.0


def sync(test):
    """Run an async test body with asyncio.run (no asyncio plugin needed); fixtures still work."""

    @functools.wraps(test)
    def run(*args, **kwargs):
        asyncio.run(asyncio.wait_for(test(*args, **kwargs), 3 * TIMEOUT_S))

    return run


# -- the maze view, pure ---------------------------------------------------------------------------


def corridor():
    """5x7, one corridor: start (1,1), goal (1,5); row 3 a dead-end branch off (1,3)."""
    grid = np.zeros((5, 7), dtype=np.uint8)
    grid[1, 1:6] = 1
    grid[2:4, 3] = 1
    return from_grid(grid, start=(1, 1), goal=(1, 5))


def snapshot_of(maze, value=None, agents=(), pruned=(), path=()):
    pruned_mask = np.zeros(maze.grid.shape, dtype=bool)
    for cell in pruned:
        pruned_mask[cell] = True
    return Snapshot(
        agents=np.array(agents, dtype=np.int32).reshape(-1, 2),
        value=np.zeros(maze.grid.shape) if value is None else value,
        mask=np.zeros(maze.grid.shape, dtype=np.uint8),
        pruned=pruned_mask,
        greedy_path=np.array(path, dtype=np.int32).reshape(-1, 2),
    )


def test_cell_codes_layers_and_priorities():
    maze = corridor()
    value = np.zeros(maze.grid.shape)
    value[1, 2], value[1, 3], value[1, 4] = 100 * 0.9**3, 100 * 0.9**2, 100 * 0.9
    snap = snapshot_of(maze, value, agents=[(1, 2)], pruned=[(3, 3)], path=[(1, 1), (1, 2), (1, 3)])
    codes = mv.cell_codes(maze, snap)
    assert codes[0, 0] == mv.WALL and codes[2, 3] == mv.FREE
    assert codes[1, 1] == mv.START and codes[1, 5] == mv.GOAL
    assert codes[1, 2] == mv.AGENT  # agent over path over heat
    assert codes[1, 3] == mv.PATH
    assert codes[3, 3] == mv.PRUNED
    # heat: nearer the goal is a higher level, the extremes span the scale
    assert codes[1, 4] == mv.HEAT0 + mv.HEAT_LEVELS - 1
    plain = mv.cell_codes(maze, snap, heat=False, path=False, agents=False)
    assert plain[1, 2] == plain[1, 3] == plain[1, 4] == mv.FREE
    heat_only = mv.cell_codes(maze, snap, path=False, agents=False)
    assert heat_only[1, 2] == mv.HEAT0 < heat_only[1, 3] < heat_only[1, 4]
    # a pruned cell with a value keeps its heat level, dimmed
    value[3, 3] = 100 * 0.9**4
    dim = mv.cell_codes(maze, snapshot_of(maze, value, pruned=[(3, 3)]))
    assert dim[3, 3] == mv.DIM_HEAT0 and dim[1, 2] == mv.HEAT0 + 2


def test_heat_levels_are_linear_in_moves_to_goal():
    d = np.arange(15, dtype=float)
    value = (100 * 0.9**d).reshape(3, 5)
    levels = mv.heat_codes(value, np.ones((3, 5), np.uint8)).ravel() - mv.HEAT0
    assert levels[0] == mv.HEAT_LEVELS - 1 and levels[-1] == 0
    assert np.all(np.diff(levels.astype(int)) <= 0)
    assert mv.heat_codes(np.zeros((2, 2)), np.ones((2, 2), np.uint8)).max() == mv.WALL


@pytest.mark.parametrize(
    "h, w, cols, rows, ascii, expected",
    [
        (7, 7, 70, 20, False, mv.Scale("half", 5, 1)),  # 35 pixel rows fit 40
        (41, 41, 42, 21, False, mv.Scale("half", 1, 1)),  # maze41 in an 80x24 screen
        (55, 55, 118, 36, False, mv.Scale("half", 1, 1)),
        (201, 201, 122, 51, False, mv.Scale("braille", 1, 1)),  # 101 x 51 characters
        (201, 201, 118, 36, False, mv.Scale("braille", 1, 2)),  # 144 dot rows: 201 / 144 -> 2
        (1001, 1001, 46, 21, False, mv.Scale("braille", 1, 12)),  # 84 dot rows
        (201, 201, 118, 36, True, mv.Scale("ascii", 1, 6)),
        (7, 7, 70, 20, True, mv.Scale("ascii", 1, 1)),  # ASCII never zooms
    ],
)
def test_fit_scale_prefers_half_blocks_then_braille_at_one_to_one(
    h, w, cols, rows, ascii, expected
):
    scale = mv.fit_scale(h, w, cols, rows, ascii=ascii)
    assert scale == expected
    across, down = {"half": (1, 2), "braille": (2, 4), "ascii": (1, 1)}[scale.mode]
    assert -(-h // scale.shrink) * scale.zoom <= rows * down
    assert -(-w // scale.shrink) * scale.zoom <= cols * across


def test_scale_labels_say_ratio_and_mode():
    assert mv.Scale("braille").label == "1:1 braille"
    assert mv.Scale("braille", 1, 3).label == "1:3 braille"
    assert mv.Scale("half", 2).label == "zoom 2x half blocks"
    assert mv.Scale("ascii", 1, 2).label == "1:2 ascii"


def test_braille_has_a_dot_for_every_open_cell_and_one_colour_per_character():
    codes = np.full((4, 4), mv.WALL, dtype=np.uint8)
    codes[0, 0] = mv.FREE  # left character: dots (0,0) and (3,1)
    codes[3, 1] = mv.PATH
    codes[1, 3] = mv.FREE  # right character: dot (1,1) only
    keys = mv.braille_rows(codes)
    assert keys.shape == (1, 2)
    assert keys[0, 0] & 0xFF == 0x01 | 0x80 and keys[0, 0] >> 8 == mv.PATH  # the larger code
    assert keys[0, 1] & 0xFF == 0x10 and keys[0, 1] >> 8 == mv.FREE
    # a 5x3 maze pads to 8x4 with BLANK: the padding has no dots; all-padding characters are BLANK
    keys = mv.braille_rows(np.full((5, 3), mv.FREE, dtype=np.uint8))
    assert keys.shape == (2, 2)
    assert keys[0, 0] & 0xFF == 0xFF and keys[0, 1] & 0xFF == 0x01 | 0x02 | 0x04 | 0x40
    assert keys[1, 0] & 0xFF == 0x01 | 0x08 and keys[1, 1] & 0xFF == 0x01


def test_braille_at_one_to_one_is_the_maze_cell_for_cell():
    from tmaze.core.generate import generate

    maze = generate(41, 41, seed=4)
    keys = mv.braille_rows(mv.cell_codes(maze, None))
    dots = np.zeros((keys.shape[0] * 4, keys.shape[1] * 2), dtype=bool)
    for r in range(4):
        for c in range(2):
            dots[r::4, c::2] = (keys & 0xFF) & int(mv.BRAILLE_BITS[r, c]) != 0
    assert np.array_equal(dots[:41, :41], maze.grid != 0)
    assert not dots[41:].any() and not dots[:, 41:].any()


def test_downscale_wall_wins_where_the_block_is_mostly_wall():
    codes = np.full((6, 6), mv.WALL, dtype=np.uint8)
    codes[0:3, 0] = mv.FREE  # 3 of 9: wall
    codes[0:3, 3:5] = mv.FREE  # 6 of 9: free
    codes[3, 4] = mv.HEAT0 + 2
    codes[4:6, 3:6] = mv.FREE  # 7 of 9, with heat: the heat shows
    codes[5, 1] = mv.AGENT  # 1 of 9 but an agent: always shown
    small = mv.downscale(codes, 3)
    assert small.tolist() == [[mv.WALL, mv.FREE], [mv.AGENT, mv.HEAT0 + 2]]
    # a tie is free (corridors never vanish at a tie); padding does not count as wall
    tie = np.array([[mv.FREE, mv.WALL], [mv.FREE, mv.WALL]], dtype=np.uint8)
    assert mv.downscale(tie, 2).tolist() == [[mv.FREE]]
    edge = np.full((3, 3), mv.WALL, dtype=np.uint8)
    edge[2, 2] = mv.FREE
    assert mv.downscale(edge, 2)[1, 1] == mv.FREE  # 1 real cell, free
    assert mv.downscale(codes, 1) is codes
    big = mv.zoomed(codes, 2)
    assert big.shape == (12, 12) and big[10:12, 2:4].tolist() == [[mv.AGENT] * 2] * 2


def test_layout_gives_the_maze_priority():
    from textual.geometry import Size

    from tui.layout import SIDE_MAX, plan_layout
    from tui.maze_view import MazeView

    def needed_for(h, w):
        return MazeView(
            from_grid(np.ones((h, w), np.uint8), start=(0, 0), goal=(h - 1, w - 1))
        ).needed_size

    plan = plan_layout(80, 24, needed_for(41, 41))  # maze41 at 1:1 in half blocks: 41 + border
    assert plan.side_width == 80 - 43 and not plan.below and not plan.plots
    plan = plan_layout(170, 55, needed_for(201, 201))  # 101 braille columns + border
    assert plan.side_width == SIDE_MAX and plan.plots
    assert 170 - plan.side_width >= 103
    plan = plan_layout(80, 24, needed_for(201, 201))  # downscaled: the maze gets half
    assert plan.side_width == 40
    plan = plan_layout(50, 40, needed_for(41, 41))  # too narrow for a panel beside: below
    assert plan.below and plan.side_width == 0 and plan.side_height >= 6
    assert plan_layout(170, 55, needed_for(41, 41), panel=False).side_width == 0
    assert needed_for(201, 201)(200, 60) == Size(101, 51)


# -- the app ---------------------------------------------------------------------------------------


class CountingLearner(Learner):
    """The real Learner, counting the chunks its run() generator hands out; `learning` is true
    while the worker is inside one (the count goes up before it turns false)."""

    def __init__(self, maze, config, **options):
        super().__init__(maze, config, **options)
        self.chunks = 0
        self.learning = False

    def run(self, *args, **kwargs):
        chunks = super().run(*args, **kwargs)
        while True:
            self.learning = True
            progress = next(chunks, None)
            if progress is not None:
                self.chunks += 1
            self.learning = False
            if progress is None:
                return
            yield progress


class FailingLearner:
    def __init__(self, maze, config, **options):
        self.config = config

    def run(self, **kwargs):
        raise RuntimeError("engine exploded")
        yield  # a generator, like the real one


def tiny_config(**overrides):
    values = dict(episodes=300, max_moves=2000, agents=1, threads=1, seed=3, heuristic="deadend")
    values.update(overrides)
    return make_config(**values)


def endless_config(**overrides):
    return tiny_config(episodes=10**9, max_moves=10**6, **overrides)


def maze7():
    return load(DATA / "maze7x7.txt")


def maze31():
    return load(DATA / "maze31x31.txt")


@sync
async def test_learning_runs_to_the_end_and_shows_the_learners_result():
    config = tiny_config()
    app = make_app(maze7(), config, fps=50)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, app, lambda: app.state == "done", "the end of learning")
        result = app.result
        assert result is app.learner.result()
        shown = str(app.stats.render())
        assert f"{result.coverage_pct:.1f} %" in shown
        assert f"{result.episodes} / {config.episodes}" in shown
        assert f"{result.path_length} (optimum {result.shortest_path_length})" in shown
        assert f"{result.pruned_actions} actions" in shown
        assert app.progress.done and app.progress.coverage_pct == result.coverage_pct
        # the final state stays on screen
        await pilot.pause(0.2)
        assert app.state == "done" and f"{result.coverage_pct:.1f} %" in str(app.stats.render())
        snapshot = app.view.snapshot
        assert snapshot is not None and tuple(snapshot.greedy_path[-1]) == app.maze.goal
    # The same learner headless, one agent and one thread: the same run, whatever the chunking.
    learner = Learner(maze7(), config)
    for _ in learner.run(chunk_s=0.05):
        pass
    headless = learner.result()
    for name in (
        "episodes",
        "moves",
        "path_length",
        "coverage_pct",
        "pruned_actions",
        "stop_reason",
    ):
        assert getattr(result, name) == getattr(headless, name), name


@sync
async def test_pause_really_pauses_and_space_resumes():
    app = make_app(maze31(), endless_config(), learner_factory=CountingLearner, fps=50)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(
            pilot, app, lambda: app.learner is not None and app.learner.chunks >= 3, "a few chunks"
        )
        await pilot.press("space")
        assert app.state == "paused"
        learner = app.learner
        await wait_for(pilot, app, lambda: not learner.learning, "the chunk under way to end")
        chunks = learner.chunks
        await pilot.pause(0.5)  # a while in which no chunk may start
        assert learner.chunks == chunks, "chunks were learned while paused"
        assert "paused" in str(app.status.render())
        moves = app.progress.moves
        await pilot.press("space")
        assert app.state == "running"
        await wait_for(pilot, app, lambda: learner.chunks > chunks, "learning to resume")
        await wait_for(pilot, app, lambda: app.progress.moves > moves, "the resumed frames")


@sync
async def test_step_learns_exactly_one_chunk():
    app = make_app(maze31(), endless_config(), learner_factory=CountingLearner, autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause(0.5)
        assert app.progress is None and (app.learner is None or app.learner.chunks == 0)
        await pilot.press("s")
        await wait_for(pilot, app, lambda: app.progress is not None, "the stepped chunk")
        await pilot.pause(0.3)
        assert app.learner.chunks == 1 and app.state == "paused"
        assert app.view.snapshot is not None  # a stepped chunk always shows its frame
        await pilot.press("s", "s")
        await wait_for(pilot, app, lambda: app.learner.chunks == 3, "two more chunks")
        await pilot.pause(0.3)
        assert app.learner.chunks == 3


@sync
async def test_switching_heuristic_restarts_learning():
    app = make_app(
        maze31(), endless_config(heuristic="default"), learner_factory=CountingLearner, fps=50
    )
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(
            pilot, app, lambda: app.progress is not None and app.progress.episode > 0, "progress"
        )
        first, generation = app.learner, app.generation
        await pilot.press("h")
        assert app.config.heuristic == "greedy" and app.generation == generation + 1
        await wait_for(
            pilot,
            app,
            lambda: app.learner not in (None, first) and app.progress is not None,
            "the restarted learner",
        )
        assert app.learner.config.heuristic == "greedy"
        await wait_for(pilot, app, lambda: app.state == "done", "the greedy stop")
        assert app.result.stop_reason == "greedy" and app.result.config.heuristic == "greedy"


@sync
async def test_heuristics_cycle_and_a_restart_keeps_the_pause():
    app = make_app(maze7(), tiny_config(heuristic="default"), autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        seen = []
        for _ in range(4):
            await pilot.press("h")
            seen.append(app.config.heuristic)
        assert seen == ["greedy", "deadend", "greedy-deadend", "default"]
        assert app.generation == 5 and app.state == "paused" and app.progress is None


@sync
async def test_varied_start_leaves_greedy_heuristics_out():
    app = make_app(maze7(), tiny_config(heuristic="greedy-deadend"), autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("v")
        assert app.config.start == "varied" and app.config.heuristic == "deadend"
        await pilot.press("h", "h")
        assert app.config.heuristic == "deadend"  # default, deadend: greedy ones skipped
        seen = ["fixed", "varied"]
        for _ in STARTS[2:]:  # every other start mode (frontier), then back to fixed
            await pilot.press("v")
            seen.append(app.config.start)
            assert app.config.heuristic == "deadend"
        await pilot.press("v")
        assert app.config.start == "fixed" and seen == list(STARTS)


@sync
async def test_v_reaches_the_frontier_start_and_it_learns():
    app = make_app(maze7(), tiny_config(), autostart=False, fps=50)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("v", "v")
        assert app.config.start == "frontier"
        await pilot.press("space")
        await wait_for(pilot, app, lambda: app.state == "done", "the frontier run")
        assert app.result.config.start == "frontier"
        assert "(frontier start)" in str(app.stats.render())


@sync
async def test_learner_errors_become_a_notification():
    app = make_app(maze7(), tiny_config(), learner_factory=FailingLearner)
    async with app.run_test(size=SIZE) as pilot:
        deadline = time.monotonic() + TIMEOUT_S
        while app.state != "error":
            assert time.monotonic() < deadline and app.return_code is None
            await pilot.pause(0.02)
        assert any("engine exploded" in n.message for n in app._notifications)
        assert app.return_code is None  # still running: no crash
        await pilot.press("q")
    assert app.return_code == 0


def footer_keys(app) -> dict[str, str]:
    """key display -> description, read from the footer's widgets."""
    from textual.widgets._footer import FooterKey

    return {key.key_display: key.description for key in app.query(FooterKey)}


@pytest.mark.slow
@sync
async def test_every_footer_binding_does_what_it_says(tmp_path):
    app = make_app(maze7(), tiny_config(), autostart=False, maze_seed=5, kind="perfect")
    other = tmp_path / "other.txt"
    other.write_text("#######\n#S    #\n# ### #\n#    G#\n#######\n")
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        shown = footer_keys(app)
        expected = {
            "space": "Run/Pause",
            "s": "Step",
            "r": "Restart",
            "h": "Heuristic",
            "v": "Start",
            "+": "Faster",
            "-": "Slower",
            "m": "Heat",
            "p": "Path",
            "i": "Panel",
            "n": "New",
            "o": "Open",
            "w": "Save",
            "c": "Cell",
            "?": "Help",
            "q": "Quit",
        }
        assert shown == expected

        await pilot.press("space")  # run
        await wait_for(pilot, app, lambda: app.state == "done", "the run")
        await pilot.press("r")  # restart: a new generation, back to running
        assert app.generation == 2
        await wait_for(pilot, app, lambda: app.state == "done", "the restarted run")

        speed = app.speed
        await pilot.press("minus")
        assert app.speed == speed - 1
        await pilot.press("plus")
        assert app.speed == speed
        await pilot.press("plus", "plus", "plus", "plus")
        assert app.speed == len(SPEEDS) - 1  # capped

        for key, layer in (("m", "heat"), ("p", "path"), ("a", "agents")):
            before = getattr(app.view, f"show_{layer}")
            await pilot.press(key)
            assert getattr(app.view, f"show_{layer}") is not before

        await pilot.press("c")  # the cell inspector, at the start; escape leaves it
        assert app.inspect_cell == app.maze.start and app.inspector.display
        await pilot.press("escape")
        assert app.inspect_cell is None and not app.inspector.display

        await pilot.press("i")  # the side panel hides, the maze gets the screen
        await pilot.pause()
        assert not app.side.display and app.view.region.width == SIZE[0]
        await pilot.press("i")
        await pilot.pause()
        assert app.side.display and app.view.region.width == SIZE[0] - 44

        grid = app.maze.grid.copy()
        await pilot.press("n")  # a new random maze of the same size, made by the maze worker
        assert app.maze_seed == 6
        await wait_for(pilot, app, lambda: app.loading is None, "the new maze")
        assert app.maze.grid.shape == grid.shape and not np.array_equal(app.maze.grid, grid)

        await pilot.press("o")
        assert isinstance(app.screen, PathPrompt)
        await pilot.press(*str(other), "enter")
        await wait_for(pilot, app, lambda: app.maze.source == str(other), "the opened maze")
        assert app.maze.height == 5

        await wait_for(
            pilot,
            app,
            lambda: app.learner is not None and app.state == "done",
            "learning the opened maze",
        )
        await pilot.press("w")
        assert isinstance(app.screen, PathPrompt)
        target = tmp_path / "saved.npz"
        app.screen.query_one("#path").value = str(target)
        await pilot.press("enter")
        from tmaze.learning.policy import load as load_policy

        assert load_policy(target, app.maze).mask.shape == (5, 7)

        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        await pilot.press("escape")
        assert not isinstance(app.screen, HelpScreen)

        await pilot.press("q")
    assert app.return_code == 0


@sync
async def test_the_policy_is_not_saved_over_the_maze_file(tmp_path):
    """`w` refuses the maze's own file (by name or through a symlink), as `tmaze train --save`
    does: the file is still the maze afterwards."""
    maze_file = tmp_path / "m7.txt"
    maze_file.write_text((DATA / "maze7x7.txt").read_text())
    (tmp_path / "link.npz").symlink_to(maze_file)
    app = make_app(load(maze_file), tiny_config(), autostart=True)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, app, lambda: app.state == "done", "the learning")
        for target in (maze_file, tmp_path / "link.npz"):
            await pilot.press("w")
            app.screen.query_one("#path").value = str(target)
            await pilot.press("enter")

            def refused():
                return any("would overwrite the maze file" in n.message for n in app._notifications)

            await wait_for(pilot, app, refused, "the refusal")
            app._notifications.clear()
        await pilot.press("q")
    assert load(maze_file).grid.shape == (7, 7)


@sync
async def test_open_a_bad_file_is_a_notification(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("#####\n#S x#\n#####\n")
    app = make_app(maze7(), tiny_config(), autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("o")
        app.screen.query_one("#path").value = str(bad)
        await pilot.press("enter")

        def refused():
            return any("bad.txt:2:" in n.message for n in app._notifications)

        await wait_for(pilot, app, refused, "the maze worker's refusal")
        assert app.maze.source.endswith("maze7x7.txt") and app.loading is None
        assert app.generation == 1  # the run goes on


@sync
async def test_speed_keys_reach_the_running_learner():
    app = make_app(maze31(), endless_config(), learner_factory=CountingLearner, autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("s")
        await wait_for(pilot, app, lambda: app.progress is not None, "a first chunk")
        assert app.learner.chunk_s == SPEEDS[app.speed][0]
        await pilot.press("minus", "minus")
        level = app.speed
        await pilot.press("s")
        await wait_for(pilot, app, lambda: app.learner.chunks == 2, "the next chunk")
        assert app.learner.chunk_s == SPEEDS[level][0] != SPEEDS[level + 2][0]


@sync
async def test_big_maze_is_drawn_in_braille_and_the_title_says_so():
    from tmaze.core.generate import generate

    app = make_app(generate(201, 201, seed=2), tiny_config(), autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        scale = app.view.scale
        assert scale.mode == "braille" and scale.shrink == 2
        assert app.view.border_title == "201x201 · 1:2 braille"
        rows = [app.view.render_line(y) for y in range(app.view.content_size.height)]
        assert all(strip.cell_length == app.view.content_size.width for strip in rows)
        assert any("\u2800" < ch <= "\u28ff" for strip in rows for ch in strip.text)


@pytest.mark.parametrize(
    "size, maze_size, title, box_width",
    [
        ((80, 24), 41, "41x41 · 1:1 half blocks", 43),  # 1:1, and at least half the width
        ((170, 55), 41, "41x41 · zoom 2x half blocks", 126),
        ((80, 24), 201, "201x201 · 1:3 braille", 40),
        ((170, 55), 201, "201x201 · 1:1 braille", 126),  # 101 x 51 characters
    ],
)
def test_layout_and_scale_at_the_issue_sizes(size, maze_size, title, box_width):
    @sync
    async def run():
        from tmaze.core.generate import generate

        maze = (
            load(DATA.parent.parent / "mazes" / "maze41.txt")
            if maze_size == 41
            else generate(201, 201, seed=0)
        )
        app = make_app(maze, tiny_config(), autostart=False)
        async with app.run_test(size=size) as pilot:
            await pilot.pause()
            view = app.view
            assert view.border_title == title
            assert view.region.width == box_width and box_width >= size[0] / 2
            assert app.side.region.x == box_width  # beside the maze, taking the rest
            strips = [view.render_line(y) for y in range(view.content_size.height)]
            drawn = [
                strip
                for strip in strips
                if any(seg.style.color or seg.style.bgcolor for seg in strip)
            ]
            expected_rows = {
                "half": -(-maze_size * view.scale.zoom // 2),
                "braille": -(-maze_size // (4 * view.scale.shrink)),
            }
            assert len(drawn) == expected_rows[view.scale.mode]
            await pilot.press("i")  # the panel hides: the maze box takes the screen
            await pilot.pause()
            assert view.region.width == size[0] and not app.side.display

    run()


@sync
async def test_command_palette_lists_the_actions():
    app = make_app(maze7(), tiny_config(), autostart=False)
    async with app.run_test(size=SIZE):
        titles = {command.title for command in app.get_system_commands(app.screen)}
        for binding in app.BINDINGS:
            if binding.action != "quit":
                assert binding.description in titles, binding.description


@sync
async def test_until_covered_without_budget_shows_coverage_on_the_bar():
    config = tiny_config(episodes=UNBOUNDED_EPISODES, until="covered", start="varied")
    app = make_app(maze7(), config, fps=50)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, app, lambda: app.state == "done", "coverage to reach 100 %")
        assert app.result.stop_reason == "covered" and app.result.coverage_pct == 100.0
        assert app.bar.total == 100 and app.bar.progress == 100.0
        assert "(until covered)" in str(app.stats.render())


@sync
async def test_save_before_learning_and_an_unreachable_goal_are_notifications(tmp_path):
    grid = np.zeros((5, 7), dtype=np.uint8)
    grid[1, 1:3] = grid[1, 4:6] = 1  # two pieces: the start's and the goal's
    maze = from_grid(grid, start=(1, 1), goal=(1, 5))
    app = make_app(maze, tiny_config(), autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, app, lambda: app._notifications, "a warning", timeout_s=10)
        await pilot.press("w")
        assert not isinstance(app.screen, PathPrompt)
        messages = [n.message for n in app._notifications]
        assert any("cannot reach the goal" in m for m in messages), messages
        assert any("nothing learned yet" in m for m in messages), messages


@sync
async def test_ascii_view_fits_a_small_terminal_exactly():
    # 80x24: 21 content rows for a 21x21 maze, so every row must land (no stale size, no offset)
    maze = load(DATA.parent.parent / "mazes" / "maze21.txt")
    app = make_app(maze, tiny_config(), ascii=True, autostart=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await wait_for(pilot, app, lambda: app.view.content_size.height > 0, "the first layout")
        view = app.view
        lines = [view.render_line(y).text for y in range(view.content_size.height)]
        rows = [line.strip() for line in lines if line.strip()]
        assert len(rows) == 21 and view.scale_text == "1:1 ascii"
        assert rows[0] == rows[-1] == "#" * 21
        assert rows[1].startswith("#S") and rows[-2].endswith("G#")


@sync
async def test_a_plot_is_drawn_again_only_when_its_redraw_is_due():
    """Textual renders every widget on each layout refresh (every frame): plotext runs only on a
    timed redraw or a new size."""
    app = make_app(maze7(), tiny_config(), autostart=False)
    async with app.run_test(size=(170, 55)) as pilot:
        await pilot.pause()
        plot = app.plots["coverage"]
        plot.append(1, 10.0)
        plot.redraw()
        first = plot.lines()
        assert plot.lines() is first and "now 10 %" in strips_text(first)
        assert len(first) == plot.content_size.height
        assert all(strip.cell_length == plot.content_size.width for strip in first)
        plot.append(2, 20.0)
        assert plot.lines() is first  # until the timed redraw
        plot.redraw()
        second = plot.lines()
        assert second is not first and "now 20 %" in strips_text(second)


def strips_text(strips) -> str:
    return "\n".join("".join(segment.text for segment in strip) for strip in strips)


@sync
async def test_a_frames_rows_come_with_their_lines_made_off_the_ui_thread():
    """frame_rows (the worker's side) makes the strips too: drawing that frame makes none."""
    maze = maze31()
    app = make_app(maze, tiny_config(), autostart=False)
    async with app.run_test(size=(170, 55)) as pilot:
        await pilot.pause()
        view = app.view
        value = np.where(maze.grid != 0, 50.0, 0.0)
        snap = snapshot_of(maze, value=value, agents=[(1, 1)], path=[(1, 1), (1, 2)])
        rows = view.frame_rows(snap)
        made = []
        real = view._render_row
        view._render_row = lambda *args: made.append(args) or real(*args)
        view.update_snapshot(snap, rows)
        lines = [view.render_line(y) for y in range(view.content_size.height)]
        assert made == [] and len(lines) == view.content_size.height
        assert any(segment.style is not None for line in lines for segment in line)
