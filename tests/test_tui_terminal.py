"""Drawing for any terminal: the colour level read from the environment, every segment styled,
and the glyph drawing under NO_COLOR."""

import asyncio
import re

import pytest
from conftest import ROOT

from tmaze.core.maze import load
from tmaze.learning.learner import make_config
from tui.app import make_app
from tui.maze_view import MazeView
from tui.plots import human, nice_ticks, plot_text
from tui.terminal import colour_level

ANSI = re.compile(r"\x1b\[[0-9;]*m")


@pytest.mark.parametrize(
    "env, level",
    [
        ({"NO_COLOR": "1", "TERM": "xterm-256color"}, "mono"),
        ({"NO_COLOR": "", "COLORTERM": "truecolor"}, "mono"),  # present is enough
        ({"TERM": "xterm-mono"}, "mono"),
        ({"TERM": "vt100"}, "mono"),
        ({"TERM": "dumb"}, "mono"),
        ({"TERM": "xterm-16color"}, "16"),
        ({"TERM": "xterm"}, "16"),
        ({"TERM": "linux"}, "16"),
        ({"TERM": "xterm-256color"}, "full"),
        ({"TERM": "tmux-256color"}, "full"),
        ({"TERM": "xterm", "COLORTERM": "truecolor"}, "full"),
    ],
)
def test_colour_level_from_the_environment(env, level):
    assert colour_level(env) == level


def tiny():
    return make_config(episodes=200, max_moves=2000, agents=1, threads=1, seed=3)


async def wait_for_paint(pilot, app, plots, timeout_s: float = 30.0) -> None:
    """Until the screen has drawn each plot's newest version (through the app's line filters)."""
    deadline = asyncio.get_running_loop().time() + timeout_s
    while any(plot._drawn is None or plot._drawn[0][1] != plot._version for plot in plots):
        assert app.return_code is None, "the app died drawing"
        assert asyncio.get_running_loop().time() < deadline, "the plots were never drawn"
        await pilot.pause(0.02)


@pytest.mark.parametrize("colours", ["full", "16", "mono"])
def test_every_segment_of_the_maze_carries_a_style(colours):
    """Textual's monochrome filter reads every segment's style: None crashed it."""
    maze = load(ROOT / "mazes" / "maze21.txt")

    async def run():
        app = make_app(maze, tiny(), colours=colours, show_timings=False)
        async with app.run_test(size=(100, 34)) as pilot:
            while app.state != "done":
                assert app.return_code is None and app.state != "error"
                await pilot.pause(0.05)
            view = app.query_one(MazeView)
            lines = [view.render_line(y) for y in range(view.content_size.height)]
            for strip in lines:
                assert all(segment.style is not None for segment in strip), strip
            return "\n".join(strip.text for strip in lines)

    text = asyncio.run(asyncio.wait_for(run(), 120))
    if colours != "full":  # glyphs: every row of the maze, walls as '#'
        rows = [line for line in text.splitlines() if "#####" in line or "#S" in line]
        assert any("#S" in line for line in rows) and any("G#" in line for line in text.split())
    else:
        assert "#" not in text


def test_no_color_runs_with_the_plots_and_draws_glyphs(monkeypatch):
    """NO_COLOR=1 at a size where the plots show: no AttributeError from the filter."""
    monkeypatch.setenv("NO_COLOR", "1")
    maze = load(ROOT / "mazes" / "maze21.txt")

    async def run():
        app = make_app(maze, tiny())
        async with app.run_test(size=(100, 34)) as pilot:
            while app.state != "done":
                assert app.return_code is None and app.state != "error"
                await pilot.pause(0.05)
            assert app.colours == "mono" and app.plots and app.layout_plan.plots
            for plot in app.plots.values():
                plot.redraw()
            await wait_for_paint(pilot, app, list(app.plots.values()))
            return app.view.scale_text

    assert asyncio.run(asyncio.wait_for(run(), 120)) == "1:1 ascii"


@pytest.mark.parametrize(
    "value, label",
    [(8, "8"), (1700, "1.7k"), (3300, "3.3k"), (65_000, "65k"), (1_500_000, "1.5M"), (0, "0")]
    + [(0.5, "0.5"), (250, "250"), (100, "100"), (12_345, "12k"), (2e9, "2G")],
)
def test_plot_tick_labels_read_like_people_write_them(value, label):
    assert human(value) == label


def test_ticks_are_round_steps_inside_the_range():
    assert nice_ticks(8, 3258, 5, whole=True) == [1000, 2000, 3000]
    assert nice_ticks(0, 100, 4) == [0, 25, 50, 75, 100]
    assert nice_ticks(5, 6, 5, whole=True) == [5, 6]  # counts: whole steps
    text = ANSI.sub("", plot_text("moves", "episode", "moves", [8, 3300], [160, 65_000], 40, 12))
    assert "e+" not in text and "e3" not in text and "e4" not in text
    assert "1k" in text and "3k" in text and "25k" in text and "50k" in text


def test_m_and_p_take_their_layer_out_of_the_legend():
    maze = load(ROOT / "mazes" / "maze21.txt")

    async def run():
        app = make_app(maze, tiny(), autostart=False, show_timings=False)
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.pause()
            seen = [app.view.subtitle.plain]
            await pilot.press("m")
            seen.append(app.view.subtitle.plain)
            await pilot.press("p")
            seen.append(app.view.subtitle.plain)
            await pilot.press("m", "p")
            seen.append(app.view.subtitle.plain)
            return seen

    full, no_heat, neither, again = asyncio.run(asyncio.wait_for(run(), 60))
    assert full == "far ████████ near  █ path  █ agents  █ pruned  █ start  █ goal"
    assert "far" not in no_heat and "path" in no_heat
    assert "far" not in neither and "path" not in neither and "goal" in neither
    assert again == full


def test_no_color_compare_mode_and_the_help_screen_draw_without_a_traceback(monkeypatch):
    """The monochrome filter over compare mode's panes, plot and legend, and the help screen."""
    from tui.compare import CompareApp, parse_compare

    monkeypatch.setenv("NO_COLOR", "1")
    maze = load(ROOT / "mazes" / "maze21.txt")

    async def run():
        app = CompareApp(maze, parse_compare("heuristic", tiny()))
        async with app.run_test(size=(120, 40)) as pilot:
            while app.state != "done":
                assert app.return_code is None and app.state != "error"
                await pilot.pause(0.05)
            app.plot.redraw()
            await wait_for_paint(pilot, app, [app.plot])
            legend = app.plot.lines()[-1].text
            await pilot.press("question_mark")
            await pilot.pause()
            return app.colours, legend, [view.scale.mode for view in app.views]

    colours, legend, modes = asyncio.run(asyncio.wait_for(run(), 120))
    assert colours == "mono" and set(modes) == {"ascii"}
    assert "• heuristic default" in legend and "o heuristic greedy-deadend" in legend

    async def help_screen():
        app = make_app(maze, tiny(), autostart=False)
        async with app.run_test(size=(100, 34)) as pilot:
            await pilot.press("question_mark")
            await pilot.pause()
            return type(app.screen).__name__

    assert asyncio.run(asyncio.wait_for(help_screen(), 60)) == "HelpScreen"


@pytest.mark.parametrize("shrink", [2, 3, 7, 22])
def test_downscale_is_the_block_rule_at_every_shrink(shrink):
    """Two passes (columns, then rows) give what the rule says block by block: WALL where more
    than half of the block's cells are wall and nothing of PATH or above is in it, else its
    largest code."""
    import numpy as np

    from tui.raster import PATH, WALL, downscale

    rng = np.random.default_rng(shrink)
    codes = rng.choice([WALL, WALL, 2, 5, PATH, PATH + 2], size=(173, 151)).astype(np.uint8)
    out = downscale(codes, shrink)
    for r in range(out.shape[0]):
        for c in range(out.shape[1]):
            block = codes[r * shrink : (r + 1) * shrink, c * shrink : (c + 1) * shrink]
            wall = 2 * np.count_nonzero(block == WALL) > block.size and block.max() < PATH
            assert out[r, c] == (WALL if wall else block.max()), (r, c)
