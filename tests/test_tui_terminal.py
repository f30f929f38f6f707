"""Drawing for any terminal: the colour level read from the environment, every segment styled,
and the glyph drawing under NO_COLOR."""

import asyncio

import pytest
from conftest import ROOT

from tmaze.learn import make_config
from tmaze.maze import load
from tui.app import make_app
from tui.maze_view import MazeView
from tui.terminal import colour_level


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
            await pilot.pause(0.3)
            return app.view.scale_text

    assert asyncio.run(asyncio.wait_for(run(), 120)) == "1:1 ascii"
