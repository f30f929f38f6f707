"""Compare mode: the variants `--compare` makes, learners that run as they would alone (same maze
and seed), every key acting on all panes and as it acts in the single view, and the size the
screen needs."""

import asyncio

import pytest
from helpers import ROOT, wait_for

from tmaze.core.config import HEURISTICS
from tmaze.core.errors import TmazeError
from tmaze.core.maze import load
from tmaze.learning.learner import Learner, make_config
from tui.app import TmazeApp, make_app
from tui.compare import CompareApp, parse_compare
from tui.help import HelpScreen
from tui.messages import Frame
from tui.run_control import SPEEDS

TIMEOUT_S = 180


def maze21():
    return load(ROOT / "mazes" / "maze21.txt")


def config(**overrides):
    options = dict(episodes=300, max_moves=3000, agents=1, threads=1, seed=3)
    return make_config(**{**options, **overrides})


def test_compare_heuristic_start_and_any_field():
    base = config()
    variants = parse_compare("heuristic", base)
    assert [label for label, _ in variants] == [f"heuristic {h}" for h in HEURISTICS]
    assert [c.heuristic for _, c in variants] == list(HEURISTICS)
    assert all(c.seed == 3 and c.episodes == 300 for _, c in variants)

    starts = parse_compare("start", config(heuristic="greedy-deadend"))
    # the greedy stop needs a fixed start: the varied and frontier variants keep dead ends only
    assert [(c.start, c.heuristic) for _, c in starts] == [
        ("fixed", "greedy-deadend"),
        ("varied", "deadend"),
        ("frontier", "deadend"),
    ]
    replays = parse_compare("replay=off,trail", base)
    assert [c.replay for _, c in replays] == ["off", "trail"]
    agents = parse_compare("agents=1,4,16", base)
    assert [c.agents for _, c in agents] == [1, 4, 16]
    gammas = parse_compare("gamma=0.8, 0.9", base)
    assert [c.gamma for _, c in gammas] == [0.8, 0.9]
    assert [label for label, _ in parse_compare("eps-min=0.01,0.1", base)] == [
        "eps_min 0.01",
        "eps_min 0.1",
    ]


@pytest.mark.parametrize(
    "spec, message",
    [
        ("colour", "expected heuristic, start or FIELD=v1,v2,..."),
        ("speed=1,2", "unknown field 'speed'"),
        ("agents=1", "2 to 4 values, not 1"),
        ("agents=1,2,3,4,5", "2 to 4 values, not 5"),
        ("agents=1,x", "expected int values, not 'x'"),
        ("agents=2,2", "a value is given twice"),
        ("gamma=0.5,1.5", "--compare gamma=1.5: gamma must be in (0, 1)"),
        ("heuristic=default,fast", "--compare heuristic=fast:"),
    ],
)
def test_bad_compare_specs_are_one_line(spec, message):
    with pytest.raises(TmazeError) as caught:
        parse_compare(spec, config())
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_varied_start_compare_of_heuristics_is_refused():
    with pytest.raises(TmazeError, match="heuristic=greedy"):
        parse_compare("heuristic", config(start="varied"))


def test_four_learners_side_by_side_learn_as_each_would_alone():
    """Same maze, same seed, one agent and one thread each: every pane's result is the result of
    that config's Learner run alone (the interleaving changes nothing), and keys act on all."""
    maze = maze21()
    variants = parse_compare("heuristic", config())

    async def run():
        app = CompareApp(maze, variants, show_timings=False)
        async with app.run_test(size=(160, 50)) as pilot:
            await wait_for(pilot, app, lambda: app.state == "done", "every learner's end")
            results = list(app.results)
            titles = [view.border_title for view in app.views]
            await pilot.press("r")  # restart: all of them again
            assert app.generation == 2
            await wait_for(pilot, app, lambda: app.state == "done", "the restarted learners")
            return results, titles

    results, titles = asyncio.run(asyncio.wait_for(run(), TIMEOUT_S))
    assert [t.split(" · ")[0] for t in titles] == [f"heuristic {h}" for h in HEURISTICS]
    for (_, variant), result in zip(variants, results, strict=True):
        alone = Learner(maze, variant)
        for _ in alone.run():
            pass
        expected = alone.result()
        assert (result.episodes, result.moves, result.path_length, result.stop_reason) == (
            expected.episodes,
            expected.moves,
            expected.path_length,
            expected.stop_reason,
        )
        assert result.coverage_pct == pytest.approx(expected.coverage_pct)


def test_pause_and_step_act_on_every_pane():
    maze = maze21()
    variants = parse_compare("agents=1,2", config(episodes=10**9))

    async def run():
        app = CompareApp(maze, variants, show_timings=False, autostart=False)
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.press("s")  # one chunk of each
            await wait_for(
                pilot, app, lambda: all(p is not None for p in app.progress), "a step of each"
            )
            moves = [p.moves for p in app.progress]
            await pilot.pause(0.5)
            assert [p.moves for p in app.progress] == moves  # paused after the step
            await pilot.press("space")
            await wait_for(
                pilot,
                app,
                lambda: all(p.moves > m for p, m in zip(app.progress, moves, strict=True)),
                "every learner to run on",
            )
            await pilot.press("space")
            assert app.state == "paused" and not app.control.running

    asyncio.run(asyncio.wait_for(run(), TIMEOUT_S))


@pytest.mark.parametrize("size, fits", [((80, 24), True), ((120, 40), True), ((70, 20), False)])
def test_small_screens_shrink_the_mazes_or_say_the_size_needed(size, fits):
    async def run():
        app = CompareApp(maze21(), parse_compare("heuristic", config()), autostart=False)
        async with app.run_test(size=size) as pilot:
            await pilot.pause()
            return (
                app.grid.display,
                app.too_small.display,
                app.too_small.render().plain,
                [view.scale for view in app.views],
            )

    grid, small, text, scales = asyncio.run(asyncio.wait_for(run(), TIMEOUT_S))
    assert grid is fits and small is not fits
    if fits:
        assert all(scale.mode in ("half", "braille") for scale in scales)
    else:
        assert "at least 80x24" in text and "70x20" in text


def test_a_queued_frame_gives_way_only_to_the_next_frame_of_its_own_pane_and_run():
    """Textual drops a queued message when message.can_replace(the one after it) holds."""

    class Step:  # what can_replace reads of a Progress
        def __init__(self, done: bool) -> None:
            self.done = done

    queued = Frame(1, Step(done=False), index=0)
    assert queued.can_replace(Frame(1, Step(done=False), index=0))
    assert not queued.can_replace(Frame(1, Step(done=False), index=1))  # another pane's
    assert not queued.can_replace(Frame(2, Step(done=False), index=0))  # a restarted run's
    last = Frame(1, Step(done=True), index=0)
    assert not last.can_replace(Frame(1, Step(done=False), index=0))  # always shown


def single_view(autostart: bool, **overrides):
    return make_app(maze21(), config(**overrides), show_timings=False, autostart=autostart)


def compare_view(autostart: bool, **overrides):
    variants = parse_compare("agents=1,2", config(**overrides))
    return CompareApp(maze21(), variants, show_timings=False, autostart=autostart)


def moves_shown(app) -> int:
    """The moves of the frames shown so far (of every pane in compare mode)."""
    progress = app.progress if isinstance(app.progress, list) else [app.progress]
    return sum(p.moves for p in progress if p is not None)


def test_compare_mode_binds_its_keys_as_the_single_view_does():
    single = {b.action: (b.key, b.description, b.show) for b in TmazeApp.BINDINGS}
    compare = [(b.action, (b.key, b.description, b.show)) for b in CompareApp.BINDINGS]
    assert len(compare) == len(CompareApp.HELP_TEXT)  # every key it explains is bound
    assert all(single[action] == key for action, key in compare)


@pytest.mark.parametrize("make", [single_view, compare_view], ids=["single", "compare"])
def test_each_run_key_acts_the_same_in_the_single_and_the_compare_view(make):
    """Step, run/pause, faster/slower, restart and help move the same state the same way; a
    step does nothing once the run is done, and space then starts it again."""

    async def paused_run():
        app = make(autostart=False, episodes=10**9)
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.pause(0.3)
            assert app.state == "paused" and moves_shown(app) == 0
            await pilot.press("s")
            assert app.state == "paused" and not app.control.running
            await wait_for(pilot, app, lambda: moves_shown(app) > 0, "the stepped chunk")
            await pilot.press("space")
            assert app.state == "running" and app.control.running
            await pilot.press("space")
            assert app.state == "paused" and not app.control.running
            speed = app.speed
            await pilot.press("minus")
            assert app.speed == speed - 1
            await pilot.press("plus", "plus", "plus", "plus")
            assert app.speed == len(SPEEDS) - 1  # capped
            generation = app.generation
            await pilot.press("r")  # a new run, still paused
            assert app.generation == generation + 1 and app.state == "paused"
            await pilot.press("question_mark")
            assert isinstance(app.screen, HelpScreen)
            await pilot.press("escape")
            assert not isinstance(app.screen, HelpScreen)

    async def finished_run():
        app = make(autostart=True, episodes=20)
        async with app.run_test(size=(120, 40)) as pilot:
            await wait_for(pilot, app, lambda: app.state == "done", "the end of the run")
            assert not app.control.running
            generation = app.generation
            await pilot.press("s")  # nothing left to step
            assert app.state == "done" and app.generation == generation
            await pilot.press("space")  # runs again from scratch
            assert app.generation == generation + 1
            await wait_for(pilot, app, lambda: app.state == "done", "the run started again")

    asyncio.run(asyncio.wait_for(paused_run(), TIMEOUT_S))
    asyncio.run(asyncio.wait_for(finished_run(), TIMEOUT_S))
