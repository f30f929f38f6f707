"""`tmaze tui` from the command line: refusal without a terminal, bad input before the screen
opens, and a smoke test of the installed command in a real terminal (tmux)."""

import itertools
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import DATA, ROOT

from tmaze.cli import main

TMAZE = str(Path(sys.executable).with_name("tmaze"))


def test_refuses_without_a_terminal(capsys):
    # Under pytest stdout is captured, not a TTY: exactly `ssh host tmaze tui` without -t.
    assert main(["tui", str(DATA / "maze7x7.txt")]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith("tmaze: error: ") and err.count("\n") == 1
    assert "ssh -t" in err and "tmaze train" in err


@pytest.mark.parametrize("stream", ["stdin", "stdout", "stderr"])
def test_refuses_unless_every_standard_stream_is_a_terminal(monkeypatch, capsys, stream):
    """Textual draws on stderr: `tmaze tui M 2>log` would fill the log with escape codes."""
    for name in ("stdin", "stdout", "stderr"):
        monkeypatch.setattr(getattr(sys, name), "isatty", lambda n=name: n != stream, raising=False)
    assert main(["tui", str(DATA / "maze7x7.txt")]) == 2
    assert "needs a terminal" in capsys.readouterr().err


def test_installed_command_in_a_pipe_writes_no_escape_codes():
    run = subprocess.run(
        [TMAZE, "tui"], capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL
    )
    assert run.returncode == 2
    assert run.stdout == ""
    assert "\x1b" not in run.stderr and "ssh -t" in run.stderr


@pytest.mark.parametrize("content", ["#####\n#S x#\n#####\n", "0\t1\n1\t0\t1\n"])
def test_bad_maze_file_gives_the_same_error_as_other_commands(write_maze, capsys, content):
    path = str(write_maze(content))
    assert main(["info", path]) == 2
    expected = capsys.readouterr().err
    assert main(["tui", path]) == 2
    assert capsys.readouterr().err == expected
    assert expected.startswith(f"tmaze: error: {path}:") and expected.count("\n") == 1


def test_impossible_options_are_refused_before_the_screen(capsys):
    assert main(["tui", "--heuristic", "greedy", "--start", "varied"]) == 2
    assert "fixed start" in capsys.readouterr().err


# -- a real terminal -------------------------------------------------------------------------------


def screen(tmux, target) -> str:
    return subprocess.run(
        [*tmux, "capture-pane", "-p", "-t", target], capture_output=True, text=True, timeout=10
    ).stdout


def wait_screen(tmux, target, predicate, what, timeout_s=30.0) -> str:
    deadline = time.monotonic() + timeout_s
    while True:
        text = screen(tmux, target)
        if predicate(text):
            return text
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}; screen:\n{text}")
        time.sleep(0.2)


@pytest.mark.slow
@pytest.mark.skipif(
    shutil.which("tmux") is None,
    reason="tmux is not installed (Debian package tmux; .ci/run installs it)",
)
def test_installed_tui_in_tmux(tmp_path):
    tmux = ["tmux", "-L", f"tmaze-test-{os.getpid()}", "-f", "/dev/null"]
    exit_file = tmp_path / "exit"
    command = (
        f"{TMAZE} tui {DATA / 'maze15x15.txt'} --ascii --heuristic deadend "
        f"--episodes 3000 --agents 2 --threads 1; echo $? > {exit_file}; sleep 30"
    )
    env = {**os.environ, "TERM": "xterm-256color"}
    try:
        subprocess.run(
            [*tmux, "new-session", "-d", "-s", "t", "-x", "120", "-y", "40", command],
            check=True,
            timeout=20,
            env=env,
            cwd=ROOT,
        )
        text = wait_screen(tmux, "t", lambda s: "done" in s and "coverage" in s, "the run to end")
        lines = text.splitlines()
        rows = [line for line in lines if re.search(r"#[# ~.o@SG]{13}#", line)]
        assert len(rows) == 15, text  # the 15x15 maze, one ASCII row per maze row
        assert "#S" in rows[1] and "G#" in rows[-2], text
        coverage = next(line for line in lines if "coverage" in line)
        assert "%" in coverage, text
        assert "3000 / 3000" in text
        assert "space Run/Pause" in text and "q Quit" in text
        subprocess.run([*tmux, "send-keys", "-t", "t", "q"], check=True, timeout=10)
        deadline = time.monotonic() + 20
        while not exit_file.exists() or not exit_file.read_text().strip():
            assert time.monotonic() < deadline, "q did not quit: " + screen(tmux, "t")
            time.sleep(0.1)
        assert exit_file.read_text().strip() == "0"
        after = screen(tmux, "t")
        assert "coverage" in after and "after 3000 episodes" in after  # the summary line
    finally:
        subprocess.run([*tmux, "kill-server"], capture_output=True, timeout=10)


BRAILLE_DOTS = [
    (0, 0, 0x01),
    (1, 0, 0x02),
    (2, 0, 0x04),
    (0, 1, 0x08),
    (1, 1, 0x10),
    (2, 1, 0x20),
    (3, 0, 0x40),
    (3, 1, 0x80),
]


def braille_grid(lines: list[str]):
    """The dots of a block of braille text as a bool array (4 rows, 2 columns per character)."""
    import numpy as np

    width = max(len(line) for line in lines)
    dots = np.zeros((4 * len(lines), 2 * width), dtype=bool)
    for y, line in enumerate(lines):
        for x, ch in enumerate(line):
            bits = ord(ch) - 0x2800 if "\u2800" <= ch <= "\u28ff" else 0
            for r, c, bit in BRAILLE_DOTS:
                dots[4 * y + r, 2 * x + c] = bool(bits & bit)
    return dots


@pytest.mark.slow
@pytest.mark.skipif(
    shutil.which("tmux") is None,
    reason="tmux is not installed (Debian package tmux; .ci/run installs it)",
)
def test_big_maze_in_tmux_is_braille_cell_for_cell():
    from tmaze.core.generate import generate

    tmux = ["tmux", "-L", f"tmaze-braille-{os.getpid()}", "-f", "/dev/null"]
    env = {**os.environ, "TERM": "xterm-256color"}
    command = f"{TMAZE} tui --size 201 --kind perfect --paused; sleep 30"
    try:
        subprocess.run(
            [*tmux, "new-session", "-d", "-s", "t", "-x", "170", "-y", "55", command],
            check=True,
            timeout=20,
            env=env,
            cwd=ROOT,
        )
        text = wait_screen(tmux, "t", lambda s: "optimum 5600" in s, "the maze and its optimum")
        assert "201x201 · 1:1 braille" in text, text
        # the maze box: between the first two vertical borders of each line
        inside = [line.split("│")[1] for line in text.splitlines() if line.count("│") >= 2]
        first = next(
            i for i, line in enumerate(inside) if any("\u2800" <= ch <= "\u28ff" for ch in line)
        )
        rows = inside[first : first + 51]  # 201 rows, 4 per character (the last one all wall)
        left = min(len(line) - len(line.lstrip(" ")) for line in rows)
        dots = braille_grid([line[left : left + 101] for line in rows])
        maze = generate(201, 201, kind="perfect", seed=0)
        assert (dots[:201, :201] == (maze.grid != 0)).all(), "the braille is not the maze"
        assert not dots[201:].any() and not dots[:, 201:].any()
    finally:
        subprocess.run([*tmux, "kill-server"], capture_output=True, timeout=10)


@pytest.fixture
def captured_app(monkeypatch):
    """Pretend to have a terminal and capture the app `tmaze tui` would run."""
    import tui.app
    import tui.compare

    seen = {}

    def fake_run(app, *args, **kwargs):
        seen["app"] = app

    for stream in (sys.stdin, sys.stdout, sys.stderr):
        monkeypatch.setattr(stream, "isatty", lambda: True, raising=False)
    monkeypatch.setattr(tui.app.TmazeApp, "run", fake_run)
    monkeypatch.setattr(tui.compare.CompareApp, "run", fake_run)
    return seen


def test_training_options_reach_the_app(captured_app):
    argv = [
        "tui",
        str(DATA / "maze15x15.txt"),
        "--heuristic",
        "greedy-deadend",
        "--start",
        "fixed",
        "--agents",
        "64",
        "--episodes",
        "123",
        "--gamma",
        "0.8",
        "--ascii",
        "--paused",
        "--speed",
        "2",
    ]
    assert main(argv) == 0
    app = captured_app["app"]
    c = app.config
    assert (c.heuristic, c.start, c.agents, c.episodes, c.gamma) == (
        "greedy-deadend",
        "fixed",
        64,
        123,
        0.8,
    )
    assert app.ascii and not app.control.running and app.speed == 1
    assert app.maze.height == 15


def test_compare_mode_gets_the_single_views_display_options(captured_app, capsys, monkeypatch):
    """--ascii, --paused, --speed and --fps reach compare mode as they reach the single view;
    after the screen closes compare mode says of each variant whether it finished, the single
    view says nothing without a finished run."""
    for stream in (sys.stdout, sys.stderr):  # capsys' streams
        monkeypatch.setattr(stream, "isatty", lambda: True, raising=False)
    shown = ["--ascii", "--paused", "--speed", "2", "--fps", "5"]
    maze = str(DATA / "maze15x15.txt")
    apps = []
    for extra in ([], ["--compare", "agents=1,2"]):
        assert main(["tui", maze, *shown, *extra]) == 0
        apps.append(captured_app["app"])
    single, compare = apps
    assert type(compare).__name__ == "CompareApp" and len(compare.variants) == 2
    for app in apps:
        assert app.ascii and not app.control.running and app.speed == 1 and app.fps == 5.0
    assert compare.colours == single.colours
    lines = capsys.readouterr().out.splitlines()
    assert lines == [f"{maze} [agents 1]: no finished run", f"{maze} [agents 2]: no finished run"]


def test_generate_and_tui_offer_the_generators_kinds_with_one_default():
    from tmaze.cli import build_parser
    from tmaze.core.generate import KINDS

    commands = build_parser()._subparsers._group_actions[0].choices
    for name in ("generate", "tui"):
        (kind,) = [a for a in commands[name]._actions if a.dest == "kind"]
        assert tuple(kind.choices) == KINDS and kind.default == "perfect"
        assert kind.help.endswith("(default: perfect)")


def test_without_a_maze_a_generated_one(captured_app):
    assert main(["tui", "--size", "25x31", "--kind", "paper", "--maze-seed", "4"]) == 0
    app = captured_app["app"]
    assert (app.maze.height, app.maze.width, app.kind, app.maze_seed) == (25, 31, "paper", 4)
    assert main(["tui"]) == 0
    assert captured_app["app"].maze.height == 21


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--speed", "9"], "--speed must be 1..8"),
        (["--fps", "0"], "--fps must be > 0"),
        (["--size", "100000"], "--size 100000x100000 is 10000000000 cells, more than --max-cells"),
        (["--maze-seed=-1"], "--maze-seed must be in 0..18446744073709551615, not -1"),
        (["--maze-seed", str(2**64)], "--maze-seed must be in 0.."),
        (["--compare", "colour"], "--compare: expected heuristic, start or FIELD=v1,v2,..."),
        (["--compare", "agents=1"], "--compare agents: 2 to 4 values, not 1"),
        (["--compare", "heuristic", "--start", "varied"], "--compare heuristic=greedy:"),
    ],
)
def test_bad_tui_options(capsys, argv, message):
    assert main(["tui", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err  # one line, before any work


# -- any terminal, and signals ------------------------------------------------------------------

needs_tmux = pytest.mark.skipif(
    shutil.which("tmux") is None,
    reason="tmux is not installed (Debian package tmux; .ci/run installs it)",
)


def plain_environment() -> dict[str, str]:
    """os.environ without what says how many colours the terminal has (the test sets TERM)."""
    return {k: v for k, v in os.environ.items() if k not in ("COLORTERM", "NO_COLOR")}


class Tmux:
    """One tmux server with one session running `command` in a cols x rows terminal. Each has a
    socket of its own: a server just told to exit may still hold the last one's socket."""

    servers = itertools.count()

    def __init__(self, name: str, command: str, cols: int, rows: int, env=None) -> None:
        socket = f"tmaze-{name}-{os.getpid()}-{next(self.servers)}"
        self.tmux = ["tmux", "-L", socket, "-f", "/dev/null"]
        subprocess.run(
            [*self.tmux, "new-session", "-d", "-s", "t", "-x", str(cols), "-y", str(rows)]
            + [command],
            check=True,
            timeout=20,
            env={**plain_environment(), "TERM": "xterm-256color", **(env or {})},
            cwd=ROOT,
        )

    def screen(self) -> str:
        return screen(self.tmux, "t")

    def wait(self, predicate, what: str, timeout_s: float = 60.0) -> str:
        return wait_screen(self.tmux, "t", predicate, what, timeout_s)

    def flags(self) -> dict[str, str]:
        """tmux's view of the pane: alternate screen, mouse reporting, cursor shown."""
        out = subprocess.run(
            [*self.tmux, "display", "-p", "-t", "t"]
            + ["#{alternate_on} #{mouse_any_flag} #{cursor_flag} #{pane_pid}"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.split()
        return dict(zip(["alternate", "mouse", "cursor", "pid"], out, strict=True))

    def send(self, *keys: str) -> None:
        subprocess.run([*self.tmux, "send-keys", "-t", "t", *keys], check=True, timeout=10)

    def close(self) -> None:
        subprocess.run([*self.tmux, "kill-server"], capture_output=True, timeout=10)


def children(pid: int) -> list[int]:
    """The pids whose parent is pid (from /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def maze_rows(text: str) -> list[str]:
    """The lines of the screen holding a row of wall glyphs of maze21 (ASCII drawing)."""
    return [line for line in text.splitlines() if re.search(r"#[# ~.o@SG]{19}#", line)]


@pytest.mark.slow
@needs_tmux
@pytest.mark.parametrize(
    "env, cols, rows",
    [
        ({"NO_COLOR": "1"}, 80, 24),
        ({"NO_COLOR": "1"}, 120, 40),
        ({"TERM": "xterm-mono"}, 100, 34),
        ({"TERM": "xterm-16color"}, 120, 40),
    ],
    ids=["NO_COLOR-80x24", "NO_COLOR-120x40", "xterm-mono", "xterm-16color"],
)
def test_terminals_without_full_colour_get_a_glyph_maze(env, cols, rows):
    setting = " ".join(f"{k}={v}" for k, v in env.items())
    command = (
        f"env {setting} {TMAZE} tui mazes/maze21.txt --episodes 300 --agents 2 --threads 1; "
        "echo exit=$?; sleep 30"
    )
    term = Tmux("mono", command, cols, rows)
    try:
        text = term.wait(lambda s: "done" in s or "Traceback" in s, "the run to end")
        assert "Traceback" not in text and "Error" not in text, text
        walls = maze_rows(text)
        assert len(walls) == 21, text  # every row of the maze, in glyphs
        assert "#S" in walls[1] and "G#" in walls[-2], text
        legend = next(line for line in text.splitlines() if "╰" in line)
        words = ("wall", "valued", "path", "agents", "pruned", "start", "goal")
        if cols >= 120:  # the legend's full form, glyph and word
            pairs = zip("#.o@~SG", words, strict=True)
            assert all(f"{glyph} {word}" in legend for glyph, word in pairs), legend
        else:  # a short form
            assert all(word in legend for word in ("val", "path", "start", "goal")), legend
        term.send("q")
        text = term.wait(lambda s: "exit=" in s, "the exit")
        assert "exit=0" in text and "Traceback" not in text, text
    finally:
        term.close()


@pytest.mark.slow
@needs_tmux
@pytest.mark.parametrize("signal_name, status", [("TERM", 143), ("HUP", 129), ("INT", 130)])
def test_a_signal_restores_the_terminal_and_exits_with_its_status(signal_name, status):
    import signal

    command = (
        f"sh -c '{TMAZE} tui mazes/maze21.txt --paused; echo exit=$?; "
        'stty -a | tr " ;" "\\n\\n" | grep -x -- "-\\?icanon"; sleep 30\''
    )
    term = Tmux("signal", command, 100, 34)
    try:
        term.wait(lambda s: "optimum 36" in s, "the app")
        before = term.flags()
        assert (before["alternate"], before["mouse"], before["cursor"]) == ("1", "1", "0")
        (pid,) = children(int(before["pid"]))
        os.kill(pid, getattr(signal, f"SIG{signal_name}"))
        text = term.wait(lambda s: "exit=" in s and "icanon" in s, "the exit")
        assert f"exit={status}" in text, text
        assert "-icanon" not in text, text  # the line discipline is cooked again
        after = term.flags()
        assert (after["alternate"], after["mouse"], after["cursor"]) == ("0", "0", "1")
    finally:
        term.close()


LEGEND_WORDS = ("far", "near", "path", "agents", "pruned", "start", "goal")


@pytest.mark.slow
@needs_tmux
def test_the_legend_names_what_is_drawn_and_m_p_update_it():
    command = f"{TMAZE} tui mazes/maze21.txt --paused; sleep 30"
    term = Tmux("legend", command, 120, 40, env={"COLORTERM": "truecolor"})
    try:

        def full_legend(screen: str) -> bool:  # (the box reaches its width after a layout)
            lines = [line for line in screen.splitlines() if "╰" in line and "far" in line]
            return bool(lines) and all(word in lines[0] for word in LEGEND_WORDS)

        term.wait(lambda s: "optimum 36" in s and full_legend(s), "the app and its legend")
        term.send("m")
        term.send("p")
        term.wait(
            lambda s: any(
                "╰" in line and "agents" in line and "far" not in line and "path" not in line
                for line in s.splitlines()
            ),
            "the legend without the heat scale and the path",
        )
    finally:
        term.close()


@pytest.mark.slow
@needs_tmux
def test_the_inspector_in_a_terminal_shows_the_engines_values_and_the_bfs_distance():
    """Arrow keys to cell (3, 3) of maze21 after a deterministic run (one agent, one thread): the
    panel's four values are those of the same run's Learner.values(), its distance metrics'."""
    from tmaze.core import metrics
    from tmaze.core.maze import load
    from tmaze.learning.learner import Learner, make_config
    from tui.inspector import value_text

    options = "--episodes 300 --max-moves 3000 --agents 1 --threads 1 --seed 3 --heuristic deadend"
    command = f"{TMAZE} tui mazes/maze21.txt {options}; sleep 30"
    term = Tmux("inspect", command, 120, 40, env={"COLORTERM": "truecolor"})
    try:
        term.wait(lambda s: "■ done" in s, "the end of the run")
        term.send("c")
        term.send("Right", "Right", "Down", "Down")
        text = term.wait(lambda s: "(3, 3)" in s and "right " in s, "the inspector at (3, 3)")
    finally:
        term.close()
    shown = dict(re.findall(r"\b(up|down|left|right) +(\S+) +(?:wall|pruned|available)", text))
    distance = re.search(r"BFS distance (\d+)", text)
    maze = load(ROOT / "mazes" / "maze21.txt")
    config = make_config(
        episodes=300, max_moves=3000, agents=1, threads=1, seed=3, heuristic="deadend"
    )
    learner = Learner(maze, config)
    for _ in learner.run():
        pass
    values = learner.values()[3, 3]
    initial = int(metrics.initial_mask(maze.grid).reshape(maze.height, maze.width)[3, 3])
    for a, name in enumerate(("up", "down", "left", "right")):
        expected = value_text(int(values[a]), True) if (initial >> a) & 1 else "-"
        assert shown[name] == expected, text
    assert distance and int(distance.group(1)) == metrics.bfs_distances(maze.grid, maze.goal)[3, 3]


@pytest.mark.slow
@needs_tmux
def test_compare_heuristic_in_a_terminal_shows_four_titled_panes_and_a_plot_legend():
    command = f"{TMAZE} tui mazes/maze21.txt --compare heuristic --episodes 2000; sleep 30"
    term = Tmux("compare", command, 160, 50, env={"COLORTERM": "truecolor"})
    try:
        text = term.wait(
            lambda s: "■ done" in s and s.count("episode  2000") >= 2, "the four learners' end"
        )
    finally:
        term.close()
    assert "Traceback" not in text
    titles = re.findall(r"╭─ heuristic (\S+) ·", text)
    assert titles == ["default", "greedy", "deadend", "greedy-deadend"], text
    legend = next(line for line in text.splitlines() if line.startswith("━━ "))
    assert [part.strip() for part in legend.split("━━") if part.strip()] == [
        "heuristic default",
        "heuristic greedy",
        "heuristic deadend",
        "heuristic greedy-deadend",
    ]
    assert "coverage" in text and "episode" in text


@pytest.mark.slow
@needs_tmux
def test_a_hangup_with_the_terminal_gone_still_ends_the_app():
    """tmux kill-server closes the terminal and sends SIGHUP: restoring a terminal that is gone
    can block, and the process must end anyway."""
    command = f"sh -c '{TMAZE} tui mazes/maze21.txt --paused; sleep 30'"
    term = Tmux("hangup", command, 100, 34)
    try:
        term.wait(lambda s: "optimum 36" in s, "the app")
        (pid,) = children(int(term.flags()["pid"]))
    finally:
        term.close()
    deadline = time.monotonic() + 30
    while Path(f"/proc/{pid}").exists() and "zombie" not in status_of(pid):
        assert time.monotonic() < deadline, f"tmaze tui (pid {pid}) still runs after the hangup"
        time.sleep(0.1)


def status_of(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text().lower()
    except OSError:
        return "zombie"  # gone
