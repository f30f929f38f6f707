"""tmaze.core.background: a function run in a child interpreter while the caller goes on, and the
mazes of a bench sweep made that way."""

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from tmaze.core import background
from tmaze.core.errors import TmazeError
from tmaze.experiments import maze_prep as sweep_mazes
from tmaze.experiments import paper as bench


def test_a_child_returns_what_the_function_returns():
    later = background.start(np.arange, 5)
    assert later().tolist() == [0, 1, 2, 3, 4]


def test_a_child_re_raises_what_the_function_raised():
    later = background.start(bench.parse_sizes, "9:3")
    with pytest.raises(TmazeError, match="range is empty"):
        later()


def test_ready_says_whether_calling_waits_for_the_child():
    later = background.start(time.sleep, 0.3)
    assert not later.ready()  # the child's interpreter alone takes longer to start
    assert later() is None and later.ready()


def test_without_a_child_the_result_is_made_here(monkeypatch):
    monkeypatch.setattr(sys, "executable", "/nonexistent/python")
    later = background.start(divmod, 7, 2)
    assert later.ready() and later() == (3, 1)


def test_mazes_made_in_a_child_are_the_ones_made_here():
    specs = list(
        {s.maze_key(): s for s in bench.plan(("init",), sizes=[10, 13], repeats=2)}.values()
    )
    here = sweep_mazes.made(specs)
    there = background.start(sweep_mazes.made, specs)()
    assert len(here) == len(there) == 4
    for (m1, meta1, d1), (m2, meta2, d2) in zip(here, there, strict=True):
        assert np.array_equal(m1.grid, m2.grid) and (m1.start, m1.goal) == (m2.start, m2.goal)
        assert meta1 == meta2 and d1 == d2 and d1 > 0


@pytest.fixture
def no_prepared_child():
    yield
    background._end_unused()
    background._prepared = None


def test_a_prepared_child_warms_up_then_takes_the_next_call(no_prepared_child):
    background.prepare("tmaze.engine.bfs:warm")  # Taichi started, the walk loaded
    pid = background._prepared.pid
    assert background.start(os.getpid)() == pid
    assert background._prepared is None  # taken: the next call gets a child of its own
    assert background.start(os.getpid)() != pid


def test_a_child_whose_warm_up_fails_still_answers(no_prepared_child):
    background.prepare("tmaze.core.background:no_such_function")
    assert background.start(divmod, 7, 2)() == (3, 1)


def test_an_unused_prepared_child_ends_with_its_parent(tmp_path):
    script = (
        "from tmaze.core import background\n"
        "background.prepare('tmaze.engine.bfs:warm')\n"
        "print(background._prepared.pid, flush=True)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    pid = int(out.stdout)
    deadline = time.monotonic() + 10
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(pid)


def _alive(pid: int) -> bool:
    """The process runs (not a zombie that its parent has not waited for yet)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_prepared_child_ends_after_its_parent_is_killed():
    """SIGKILL leaves no atexit handler to run: the child's stdin closes, and it ends once warm."""
    script = (
        "import os, signal\n"
        "from tmaze.core import background\n"
        "background.prepare('tmaze.engine.bfs:warm')\n"
        "print(background._prepared.pid, flush=True)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.returncode == -9
    pid = int(out.stdout)
    deadline = time.monotonic() + 30
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(pid)
