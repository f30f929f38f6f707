"""Helpers and constants shared by the test modules: `from helpers import ...`. Fixtures live in
conftest.py; no test module imports another test module.

Pool and Dask workers import job runners of this module by name (`helpers.flaky_run_job`), so it
imports neither pytest nor Taichi at the top."""

import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
DATA = TESTS / "data"
"""The maze files that ship with the paper's own code (tab-separated 0/1, no final newline)."""
PAPER_FILES = sorted(DATA.glob("maze*.txt"))
MAZE7 = DATA / "maze7x7.txt"
DESIGN_RECORD_KEYS = frozenset(
    {
        "episodes",
        "moves",
        "learning_time_s",
        "compile_time_s",
        "moves_per_s",
        "solved",
        "path_length",
        "shortest_path_length",
        "optimal",
        "coverage_pct",
        "pruned_actions",
        "config",
        "seed",
        "maze",
        "tmaze_version",
        "schema",
    }
)
"""The result names that every record carries."""
RECORD_CONTEXT_KEYS = frozenset({"maze", "tmaze_version", "schema"})
"""Of those, the ones a record adds to a Result's own fields."""


# --------------------------------------------------------------------------------------------------
# In-process runs


def run(argv, capsys):
    """main(argv) in-process -> (exit status, stdout, stderr); argparse's SystemExit counts as a
    status."""
    from tmaze.cli import main

    try:
        code = main([str(a) for a in argv])
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def wait_until(predicate, timeout=90, what="condition", poll_s=0.2) -> None:
    """Poll predicate() until it holds; fail naming `what` after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(poll_s)


# --------------------------------------------------------------------------------------------------
# Learning and BFS references


def learn(maze, chunk_s=0.05, **options):
    """Run a Learner to the end; returns it (result(), policy(), q_values() readable)."""
    from tmaze.learning.learner import Learner, make_config

    learner = Learner(maze, make_config(**options))
    for _ in learner.run(chunk_s=chunk_s):
        pass
    return learner


def successor_distances(maze):
    """(cells, 4) int: BFS distance to the goal of the cell each action leads to; -1 where the
    action does not exist (wall or off the grid). This is the converged D of every action."""
    from tmaze.core import metrics

    h, w = maze.grid.shape
    d = metrics.bfs_distances(maze.grid, maze.goal).ravel()
    bits = ((metrics.initial_mask(maze.grid)[:, None] >> np.arange(4)) & 1).astype(bool)
    nxt = np.arange(h * w)[:, None] + np.array([-w, w, -1, 1])
    return np.where(bits, d[np.clip(nxt, 0, h * w - 1)], -1)


def mask_distances(maze, mask):
    """(cells,) int: moves from the cell to the goal through the actions left in `mask`, -1 where
    it cannot reach it (a reverse BFS from the goal over the mask's edges; off-grid moves are
    never in a mask)."""
    h, w = maze.grid.shape
    mask = np.asarray(mask).ravel()
    goal = maze.goal[0] * w + maze.goal[1]
    step = (-w, w, -1, 1)
    dist = np.full(h * w, -1)
    dist[goal] = 0
    queue = deque([goal])
    while queue:
        t = queue.popleft()
        for a in range(4):
            s = t - step[a]  # s --a--> t
            if 0 <= s < h * w and dist[s] < 0 and mask[s] >> a & 1:
                dist[s] = dist[t] + 1
                queue.append(s)
    return dist


def mask_reaches_goal(maze, mask):
    """(cells,) bool: the goal can be reached from the cell through the actions left in `mask`."""
    return mask_distances(maze, mask) >= 0


def numpy_covered(actions, width: int, goal: int) -> np.ndarray:
    """bool (cells,): the greedy path from the cell (`actions`: metrics.greedy_actions) reaches
    the goal; numpy pointer doubling, the reference the engines' coverage walk is held to."""
    from tmaze.core.maze import Action

    cells = np.arange(actions.size)
    step = np.array([a.cell_step(width) for a in Action])
    nxt = np.where(actions >= 0, cells + step[np.maximum(actions, 0)], cells)
    nxt[goal] = goal
    for _ in range(max(1, int(np.ceil(np.log2(actions.size + 1))))):
        nxt = nxt[nxt]
    return nxt == goal


def numpy_coverage_pct(covered, grid, goal: int) -> float:
    """% of free cells other than the goal that are `covered`."""
    free = np.asarray(grid, dtype=bool).ravel().copy()
    free[goal] = False
    n = int(free.sum())
    return 100.0 * int(np.count_nonzero(covered & free)) / n if n else 0.0


# --------------------------------------------------------------------------------------------------
# The TUI under Textual's pilot


async def wait_for(pilot, app, predicate, what: str, timeout_s: float = 180.0):
    """Pause the pilot until predicate() holds; fail (never spin) if the app died or time is up."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert app.return_code is None, f"the app exited ({app.return_code}) waiting for {what}"
        assert app.state != "error", (
            f"learning failed waiting for {what}: {[n.message for n in app._notifications]}"
        )
        assert time.monotonic() < deadline, f"timed out after {timeout_s} s waiting for {what}"
        await pilot.pause(0.02)


# --------------------------------------------------------------------------------------------------
# Batch sweeps in-process

TINY = "episodes = 30\nmax_moves = 200\nagents = 2\n"
"""A [config] whose jobs learn in milliseconds."""

SPEC = f"""
output = "out/results.jsonl"
repeats = 2
[mazes]
files = ["mazes/m7.txt"]
generate = {{ sizes = [9, 11], kind = "paper" }}
[config]
heuristic = ["default", "deadend"]
{TINY}"""
"""Twelve tiny jobs: one file and two generated sizes, two heuristics, two repeats."""


def write_spec(folder: Path, text: str, name="sweep.toml") -> Path:
    """A spec file `name` in `folder`, with the 7x7 maze at mazes/m7.txt and an out/ folder."""
    (folder / "mazes").mkdir(exist_ok=True)
    shutil.copy(MAZE7, folder / "mazes" / "m7.txt")
    (folder / "out").mkdir(exist_ok=True)
    path = folder / name
    path.write_text(text)
    return path


def read_jsonl(path) -> list[dict]:
    """The records of a results file, blank lines skipped."""
    return [json.loads(x) for x in Path(path).read_text().splitlines() if x.strip()]


def fake_ok(payload, should_stop=None):
    """A job runner that learns nothing and succeeds at once."""
    return {"job_id": payload["job_id"], "status": "ok", "seed": payload["config"]["seed"]}


def flaky_run_job(payload, should_stop=None):
    """Real learning, except that seed 1 fails. Module level: pool workers import it by name."""
    from tmaze import batch

    if payload["config"]["seed"] == 1:
        raise RuntimeError("boom for seed 1")
    return batch.run_payload(payload, should_stop)


def quiet():
    """Sweep progress into a string, as on a non-terminal."""
    from tmaze import batch
    from tmaze.core.progress import ProgressLine

    return batch.SweepProgress(ProgressLine("tmaze batch", stream=io.StringIO(), tty=False))


# --------------------------------------------------------------------------------------------------
# The installed `tmaze` in subprocesses

JOBS = 6

SLOW_JOBS = f"""
repeats = {JOBS}
output = "results.jsonl"
[mazes]
files = ["m7.txt"]
[config]
# Each job learns for about 0.3 s (a time limit; the budget is never reached) so that a signal
# lands in the middle of the sweep.
episodes = 100000000
max_moves = 50
agents = 2
time_limit_s = 0.3
"""


def tmaze_command() -> list[str]:
    """The venv's `tmaze` script, or `python -m tmaze.cli` where it is not installed."""
    script = Path(sys.executable).parent / "tmaze"
    return [str(script)] if script.exists() else [sys.executable, "-m", "tmaze.cli"]


def headless(args, **kw):
    """Popen of `tmaze ARGS` with stdin closed and no controlling terminal (a new session)."""
    return subprocess.Popen(
        tmaze_command() + [str(a) for a in args],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        **kw,
    )


def run_headless(args, timeout=90, **kw):
    """`tmaze ARGS` headless to its end -> (exit status, stdout, stderr); its group is killed."""
    proc = headless(args, **kw)
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        kill_group(proc)
    return proc.returncode, out.decode(), err.decode()


def kill_group(proc) -> None:
    """SIGKILL the process group of a still running `proc` and reap it."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)


def make_spec(folder: Path, text=SLOW_JOBS) -> Path:
    """folder/sweep.toml of `text`, with the 7x7 maze beside it as m7.txt."""
    shutil.copy(MAZE7, folder / "m7.txt")
    path = folder / "sweep.toml"
    path.write_text(text)
    return path


def recorded(path: Path) -> list[str]:
    """The job ids of a results file, in file order ([] where there is no file)."""
    if not Path(path).exists():
        return []
    return [r["job_id"] for r in read_jsonl(path)]


def wait_for_lines(path: Path, n: int, proc, timeout=60) -> None:
    """Wait until the results file holds n whole lines; fail if `proc` ends first."""
    deadline = time.monotonic() + timeout
    while len(recorded(path) if path.exists() and path.read_text().endswith("\n") else []) < n:
        if proc.poll() is not None:
            raise AssertionError(f"tmaze batch ended early: {proc.communicate()}")
        if time.monotonic() > deadline:
            raise AssertionError(f"no {n} results after {timeout} s")
        time.sleep(0.05)
