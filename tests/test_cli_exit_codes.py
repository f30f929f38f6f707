"""The CLI as a table of argv -> exit code + message (info, generate, bad input), and exit codes."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import DATA, ROOT, run

import tmaze
from tmaze.cli import COMMANDS, build_parser, main
from tmaze.core import metrics
from tmaze.core.generate import generate
from tmaze.core.maze import load, loads

M7 = str(DATA / "maze7x7.txt")


@pytest.fixture
def files(tmp_path):
    """Named files for the table: {NAME} in argv is replaced by its path."""
    (tmp_path / "ragged.txt").write_text("00000\n01110\n0110\n00000\n")
    (tmp_path / "cut.txt").write_text("0000000\n0110110\n0000000\n")  # start cannot reach goal
    (tmp_path / "empty.txt").write_text("")
    (tmp_path / "bin.txt").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    (tmp_path / "x.txt").write_text("#####\n#S x#\n#  G#\n#####\n")
    (tmp_path / "bom.txt").write_bytes(b"\xef\xbb\xbf\r\n")
    return {
        "RAGGED": tmp_path / "ragged.txt",
        "CUT": tmp_path / "cut.txt",
        "EMPTY": tmp_path / "empty.txt",
        "BIN": tmp_path / "bin.txt",
        "X": tmp_path / "x.txt",
        "DIR": tmp_path,
        "BOM": tmp_path / "bom.txt",
        "MISSING": tmp_path / "missing.txt",
        "M7": M7,
        "OUT": tmp_path / "out.txt",
        "NODIR": tmp_path / "no" / "such" / "out.txt",
    }


CASES = [
    # argv, exit code, stream, text in it
    (["info", "{M7}"], 0, "out", "shortest path:  8 moves"),
    (["info", "{M7}"], 0, "out", "perfect"),
    (["info", str(DATA / "maze15x15MultiSol.txt")], 0, "out", "has loops"),
    (["info", "{M7}", "--goal-cell", "1,3"], 0, "out", "goal:           1,3"),
    (
        ["info", "{CUT}", "--goal-cell", "1,5"],
        0,
        "err",
        "tmaze: warning: {CUT}: the start (1, 1) cannot reach the goal (1, 5)",
    ),
    (["info", "{MISSING}"], 2, "err", "tmaze: error: {MISSING}: no such file"),
    (["info", "{DIR}"], 2, "err", "tmaze: error: {DIR}: is a directory"),
    (["info", "{EMPTY}"], 2, "err", "tmaze: error: {EMPTY}:1: empty file"),
    (["info", "{BIN}"], 2, "err", "tmaze: error: {BIN}:1: not UTF-8"),
    (
        ["info", "{RAGGED}"],
        2,
        "err",
        "tmaze: error: {RAGGED}:3: ragged rows: line 3 has 4 cells, line 1 has 5",
    ),
    (["info", "{X}"], 2, "err", "tmaze: error: {X}:2: unknown character 'x' in column 4"),
    (
        ["info", "{M7}", "--format", "ascii"],
        2,
        "err",
        "tmaze: error: {M7}:1: unknown character '0'",
    ),
    (
        ["info", "{M7}", "--start-cell", "0,0"],
        2,
        "err",
        "tmaze: error: {M7}:1: start (0,0) is on a wall",
    ),
    (["info", "{M7}", "--goal-cell", "7,7"], 2, "err", "goal (7,7) is outside the 7x7 grid"),
    (["info", "{M7}", "--goal-cell", "1,1"], 2, "err", "start and goal are the same cell (1,1)"),
    (["info", "{M7}", "--max-cells", "20"], 2, "err", "more than --max-cells 20"),
    (["info", "{M7}", "--start-cell", "a,b"], 2, "err", "expected R,C"),
    (["info", "{M7}", "--max-cells", "0"], 2, "err", "expected a positive integer"),
    (["info"], 2, "err", "the following arguments are required: MAZE"),
    (["generate", "4"], 2, "err", "mazes are at least 5x5"),
    (["generate", "21x"], 2, "err", "expected N or HxW"),
    (["generate", "21", "--braid", "2"], 2, "err", "tmaze: error: --braid is a fraction"),
    (["generate", "21", "--kind", "kruskal"], 2, "err", "invalid choice"),
    (["generate", "9", "-o", "{NODIR}"], 2, "err", "tmaze: error: {NODIR}: cannot write"),
    (["generate", "9", "-o", "{DIR}"], 2, "err", "tmaze: error: {DIR}: is a directory; refusing"),
    (["frobnicate"], 2, "err", "invalid choice: 'frobnicate'"),
    (["info", "{BOM}"], 2, "err", "tmaze: error: {BOM}:1: empty file"),
    (["info", "{M7}", "--max-cells", str(10**30)], 0, "out", "shortest path:  8 moves"),
    (["generate", "100000"], 2, "err", "100000x100000 maze has 10000000000 cells, more than"),
    (["generate", "5x100000000"], 2, "err", "more than --max-cells 16777216"),
    (["generate", "21", "--max-cells", "400"], 2, "err", "more than --max-cells 400"),
    (["generate", "21", "--seed", "-1"], 2, "err", "expected a seed in 0 .. 2**64-1"),
    (["generate", "21", "--seed", str(2**64)], 2, "err", "expected a seed"),
    (["bench", "--sizes", "100000"], 2, "err", "tmaze: error: a 100000x100000 maze has"),
    (["bench", "--sizes", "7:1000000000000"], 2, "err", "more than --max-cells"),
    (["bench", "--json", "{NODIR}"], 2, "err", "tmaze: error: {NODIR}: cannot write"),
    ([], 2, "err", "usage: tmaze"),
    (["train", "{M7}", "--gamma", "nan"], 2, "err", "--gamma: expected a finite number, not 'nan'"),
    (["train", "{M7}", "--epsiodes", "3"], 2, "err", "(did you mean '--episodes'?)"),
    (["generate"], 2, "err", "required: SIZE (see `tmaze generate --help`)"),
]


@pytest.mark.parametrize("argv,code,stream,text", CASES, ids=[" ".join(c[0]) for c in CASES])
def test_cli_table(files, capsys, argv, code, stream, text):
    argv = [a.format(**files) for a in argv]
    got, out, err = run(argv, capsys)
    assert got == code, (out, err)
    assert text.format(**files) in (out if stream == "out" else err)
    assert "Traceback" not in err
    if code == 2 and "error:" in err:  # argparse's usage errors too: one line, no usage block
        assert len(err.strip().splitlines()) == 1 and err.startswith("tmaze: error: ")
    assert not files["OUT"].exists()


def test_version(capsys):
    code, out, _ = run(["--version"], capsys)
    assert code == 0 and out.strip() == f"tmaze {tmaze.__version__}"


def test_info_json_matches_the_metrics(capsys):
    code, out, err = run(["info", M7, "--json"], capsys)
    assert code == 0 and err == ""
    info = json.loads(out)
    m = load(M7)
    assert info["shortest_path_length"] == metrics.shortest_path_length(m)
    assert info["free_cells"] == m.free_cells
    assert info["dead_ends"] == metrics.dead_ends(m.grid)
    assert (info["perfect"], info["parts"], info["loops"]) == (True, 1, 0)
    assert info["start"] == [1, 1] and info["goal"] == [5, 5]
    assert info["reachable_pct"] == 100.0
    assert (info["height"], info["width"]) == (7, 7)


@pytest.mark.parametrize(
    "rows, shape, parts, loops",
    [
        (["#######", "#S.#.##", "####.G#", "#######"], "no loops, in 2 separate parts", 2, 0),
        (["#####", "#S..#", "#...#", "##.G#", "#####"], "has loops (3 independent)", 1, 3),
        (["######", "#S.#.#", "#..#G#", "######"], "has loops (1 independent), in 2", 2, 1),
    ],
    ids=["two-trees", "loops", "loops-and-parts"],
)
def test_info_says_what_the_maze_graph_is(tmp_path, capsys, rows, shape, parts, loops):
    """A maze in two parts is not a maze with loops: the shape line says which it is."""
    path = tmp_path / "m.txt"
    path.write_text("\n".join(rows) + "\n")
    code, out, _ = run(["info", str(path)], capsys)
    (line,) = [x for x in out.splitlines() if x.startswith("shape:")]
    assert code == 0 and line.split(":", 1)[1].strip().startswith(shape)
    code, out, _ = run(["info", str(path), "--json"], capsys)
    info = json.loads(out)
    assert (info["perfect"], info["parts"], info["loops"]) == (False, parts, loops)


def test_info_json_unreachable_start_is_null_and_warns(files, capsys):
    code, out, err = run(["info", str(files["CUT"]), "--goal-cell", "1,5", "--json"], capsys)
    info = json.loads(out)
    assert code == 0 and info["shortest_path_length"] is None
    assert info["reachable_pct"] == pytest.approx(100 * 1 / 3)
    assert err.startswith("tmaze: warning: ")


def test_generate_prints_the_generated_maze(capsys):
    code, out, _ = run(["generate", "21x35", "--seed", "4", "--kind", "paper"], capsys)
    assert code == 0
    assert np.array_equal(loads(out).grid, generate(21, 35, kind="paper", seed=4).grid)


def test_generate_ascii_to_a_file(tmp_path, capsys):
    path = tmp_path / "m.txt"
    code, out, _ = run(
        ["generate", "15", "--braid", "0.5", "--format", "ascii", "-o", str(path)], capsys
    )
    assert code == 0 and out == ""
    text = path.read_text()
    assert text.startswith("#") and "S" in text and "G" in text
    m = load(path)
    assert np.array_equal(m.grid, generate(15, 15, braid=0.5).grid)
    assert os.listdir(tmp_path) == ["m.txt"]


def test_ctrl_c_exits_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr("tmaze.core.generate.generate", lambda *a, **k: interrupted(None))
    code, _, err = run(["generate", "9"], capsys)
    assert code == 130
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "module",
    ["tmaze.cli.common", "tmaze.engine.runtime", "tmaze.core.generate"],
    ids=["cli", "entry", "parser"],
)
@pytest.mark.parametrize(
    "signum, status, line",
    [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")],
    ids=["INT", "TERM"],
)
def test_a_signal_while_the_command_line_loads_exits_in_one_line(module, signum, status, line):
    """Outside a command: the console script's own imports (the CLI's modules, numpy's among
    them, then what its entry loads before main) and the parser's (the generator's kinds). A
    Ctrl-C or SIGTERM there ends as inside, one line and 130 or 143, not a traceback or a silent
    death."""
    script = f"""
import importlib.abc, os, sys

class Signal(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == {module!r}:
            os.kill(os.getpid(), {int(signum)})
        return None

sys.meta_path.insert(0, Signal())
sys.argv = ["tmaze", "--version"]
from tmaze.__main__ import main
main()
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert (proc.returncode, proc.stderr, proc.stdout) == (status, f"tmaze: {line}\n", "")


def test_real_bugs_keep_their_traceback(monkeypatch):
    def broken(*a, **k):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr("tmaze.core.generate.generate", broken)
    with pytest.raises(ZeroDivisionError):
        main(["generate", "9"])


def subcommands():
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return action.choices


def test_every_command_is_registered_once_and_teaches():
    choices = subcommands()
    assert len(choices) == len(COMMANDS)
    for name, sub in choices.items():
        text = sub.format_help()
        assert sub.description, name
        assert "examples:" in text and f"tmaze {name}" in text, name


def installed_tmaze() -> str:
    """The console script installed beside this interpreter (the venv's bin/)."""
    path = Path(sys.executable).parent / ("tmaze.exe" if os.name == "nt" else "tmaze")
    if not path.exists():
        pytest.skip(f"no installed tmaze console script beside {sys.executable}")
    return str(path)


def test_installed_console_script_smoke(tmp_path):
    exe = installed_tmaze()
    ok = subprocess.run(
        [exe, "info", "mazes/maze21.txt", "--json"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["shortest_path_length"] == metrics.shortest_path_length(
        load(ROOT / "mazes" / "maze21.txt")
    )
    bad = subprocess.run(
        [exe, "info", str(tmp_path / "nope.txt")], capture_output=True, text=True, timeout=60
    )
    assert bad.returncode == 2
    assert bad.stderr == f"tmaze: error: {tmp_path / 'nope.txt'}: no such file\n"
    helped = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=60)
    assert helped.returncode == 0 and "generate" in helped.stdout


@pytest.mark.slow
@pytest.mark.parametrize("module", ["tmaze", "tmaze.cli"])
def test_python_dash_m_runs_the_cli(module, tmp_path):
    """`python -m tmaze ...` is the console script: same help, same exit status for bad input."""
    helped = subprocess.run(
        [sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=60
    )
    assert helped.returncode == 0, helped.stderr
    assert "generate" in helped.stdout and "usage: tmaze" in helped.stdout
    bad = subprocess.run(
        [sys.executable, "-m", module, "info", str(tmp_path / "nope.txt")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2
    assert bad.stderr == f"tmaze: error: {tmp_path / 'nope.txt'}: no such file\n"
