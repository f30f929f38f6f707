"""The Textual app: the maze view's drawing (pure numpy), and Pilot tests of the live app driving
the real Learner on tiny mazes with tiny budgets."""

import asyncio
import functools
import time

import numpy as np
import pytest
from conftest import DATA

from tmaze.learn import UNBOUNDED_EPISODES, Learner, Snapshot, make_config
from tmaze.maze import from_grid, load
from tui import maze_view as mv
from tui.app import SPEEDS, make_app
from tui.help import HelpScreen, PathPrompt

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
    return Snapshot(agents=np.array(agents, dtype=np.int32).reshape(-1, 2),
                    value=np.zeros(maze.grid.shape) if value is None else value,
                    mask=np.zeros(maze.grid.shape, dtype=np.uint8), pruned=pruned_mask,
                    greedy_path=list(path))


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


@pytest.mark.parametrize("h, w, cols, rows, half, expected", [
    (7, 7, 70, 20, True, (5, 1)),     # 35 pixel rows fit 40
    (55, 55, 118, 36, True, (1, 1)),
    (201, 201, 118, 36, True, (1, 3)),  # 72 pixel rows: 201 / 72 -> 3
    (201, 201, 118, 36, False, (1, 6)),
    (7, 7, 70, 20, False, (1, 1)),    # ASCII never zooms
])
def test_fit_scale(h, w, cols, rows, half, expected):
    zoom, shrink = mv.fit_scale(h, w, cols, rows, half_blocks=half)
    assert (zoom, shrink) == expected
    pixel_rows = rows * (2 if half else 1)
    assert -(-h // shrink) * zoom <= pixel_rows and -(-w // shrink) * zoom <= cols


def test_shrink_keeps_markers_visible():
    codes = np.full((9, 9), mv.FREE, dtype=np.uint8)
    codes[0, :] = mv.WALL
    codes[4, 4] = mv.GOAL
    codes[8, 8] = mv.AGENT
    small = mv.scale_pixels(codes, 1, 3)
    assert small.shape == (3, 3)
    assert small[1, 1] == mv.GOAL and small[2, 2] == mv.AGENT and small[0, 0] == mv.FREE
    big = mv.scale_pixels(codes, 2, 1)
    assert big.shape == (18, 18) and big[8:10, 8:10].tolist() == [[mv.GOAL] * 2] * 2


# -- the app ---------------------------------------------------------------------------------------

class CountingLearner(Learner):
    """The real Learner, counting the chunks its run() generator hands out."""

    def __init__(self, maze, config):
        super().__init__(maze, config)
        self.chunks = 0

    def run(self, *args, **kwargs):
        for progress in super().run(*args, **kwargs):
            self.chunks += 1
            yield progress


class FailingLearner:
    def __init__(self, maze, config):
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


async def wait_for(pilot, app, predicate, what: str, timeout_s: float = TIMEOUT_S):
    """Pause the pilot until predicate() holds; fail (never spin) if the app died or time is up."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert app.return_code is None, f"the app exited ({app.return_code}) waiting for {what}"
        assert app.state != "error", f"learning failed waiting for {what}"
        assert time.monotonic() < deadline, f"timed out after {timeout_s} s waiting for {what}"
        await pilot.pause(0.02)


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
        assert app.state == "done" and f"{result.coverage_pct:.1f} %" in str(
            app.stats.render())
        snapshot = app.view.snapshot
        assert snapshot is not None and snapshot.greedy_path[-1] == app.maze.goal
    # The same learner headless, one agent and one thread: the same run, whatever the chunking.
    learner = Learner(maze7(), config)
    for _ in learner.run(chunk_s=0.05):
        pass
    headless = learner.result()
    for name in ("episodes", "moves", "path_length", "coverage_pct", "pruned_actions",
                 "stop_reason"):
        assert getattr(result, name) == getattr(headless, name), name


@sync
async def test_pause_really_pauses_and_space_resumes():
    app = make_app(maze31(), endless_config(), learner_factory=CountingLearner, fps=50)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, app, lambda: app.learner is not None and app.learner.chunks >= 3,
                       "a few chunks")
        await pilot.press("space")
        assert app.state == "paused"
        await pilot.pause(0.3)  # the chunk under way ends
        chunks, moves = app.learner.chunks, app.progress.moves
        await pilot.pause(0.5)
        assert app.learner.chunks == chunks, "chunks were learned while paused"
        assert app.progress.moves == moves
        assert "paused" in str(app.status.render())
        await pilot.press("space")
        assert app.state == "running"
        await wait_for(pilot, app, lambda: app.progress.moves > moves, "learning to resume")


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
    app = make_app(maze31(), endless_config(heuristic="default"), learner_factory=CountingLearner,
                   fps=50)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, app, lambda: app.progress is not None and app.progress.episode > 0,
                       "progress")
        first, generation = app.learner, app.generation
        await pilot.press("h")
        assert app.config.heuristic == "greedy" and app.generation == generation + 1
        await wait_for(pilot, app, lambda: app.learner not in (None, first)
                       and app.progress is not None, "the restarted learner")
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
        await pilot.press("v")
        assert app.config.start == "fixed"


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


@sync
async def test_every_footer_binding_does_what_it_says(tmp_path):
    app = make_app(maze7(), tiny_config(), autostart=False, maze_seed=5, kind="perfect")
    other = tmp_path / "other.txt"
    other.write_text("#######\n#S    #\n# ### #\n#    G#\n#######\n")
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        shown = footer_keys(app)
        expected = {"space": "Run/Pause", "s": "Step", "r": "Restart", "h": "Heuristic",
                    "v": "Start", "+": "Faster", "-": "Slower", "m": "Heat", "p": "Path",
                    "n": "New", "o": "Open", "w": "Save", "?": "Help", "q": "Quit"}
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

        grid = app.maze.grid.copy()
        await pilot.press("n")  # a new random maze of the same size
        assert app.maze.grid.shape == grid.shape and not np.array_equal(app.maze.grid, grid)
        assert app.maze_seed == 6

        await pilot.press("o")
        assert isinstance(app.screen, PathPrompt)
        await pilot.press(*str(other), "enter")
        assert app.maze.source == str(other) and app.maze.height == 5

        await wait_for(pilot, app, lambda: app.learner is not None and app.state == "done",
                       "learning the opened maze")
        await pilot.press("w")
        assert isinstance(app.screen, PathPrompt)
        target = tmp_path / "saved.npz"
        app.screen.query_one("#path").value = str(target)
        await pilot.press("enter")
        from tmaze.policy import load as load_policy

        assert load_policy(target, app.maze).mask.shape == (5, 7)

        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        await pilot.press("escape")
        assert not isinstance(app.screen, HelpScreen)

        await pilot.press("q")
    assert app.return_code == 0


@sync
async def test_open_a_bad_file_is_a_notification(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("#####\n#S x#\n#####\n")
    app = make_app(maze7(), tiny_config(), autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("o")
        app.screen.query_one("#path").value = str(bad)
        await pilot.press("enter")
        assert app.maze.source.endswith("maze7x7.txt")
        messages = [n.message for n in app._notifications]
        assert any("bad.txt:2:" in m for m in messages), messages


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
async def test_big_maze_is_scaled_down_and_says_so():
    from tmaze.generate import generate

    app = make_app(generate(201, 201, seed=2), tiny_config(), autostart=False)
    async with app.run_test(size=SIZE):
        assert app.view.shrink > 1
        assert f"scaled down 1:{app.view.shrink}" in app.view.border_title
        rows = [app.view.render_line(y) for y in range(app.view.content_size.height)]
        assert all(strip.cell_length == app.view.content_size.width for strip in rows)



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
        await pilot.pause(0.1)
        view = app.view
        lines = [view.render_line(y).text for y in range(view.content_size.height)]
        rows = [line.strip() for line in lines if line.strip()]
        assert len(rows) == 21 and view.scale_text == "1:1"
        assert rows[0] == rows[-1] == "#" * 21
        assert rows[1].startswith("#S") and rows[-2].endswith("G#")
