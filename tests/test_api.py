"""The Python API: `import tmaze` names (lazy, light, documented), train() and its Result, policies
saved and loaded, the experiments as functions, and the README's and the Python page's code
blocks run as pasted."""

import subprocess
import sys

import numpy as np
import pytest
from helpers import DATA, ROOT

import tmaze
from tmaze.core.errors import TmazeError
from tmaze.core.metrics import bfs_distances
from tmaze.records import record as rec


def test_every_public_name_resolves_and_is_documented():
    assert tmaze.__version__ and "train" in tmaze.__all__
    for name in tmaze.__all__:
        assert not name.startswith("_") or name == "__version__"
        value = getattr(tmaze, name)
        if callable(value):
            assert value.__doc__ and value.__doc__.strip(), f"tmaze.{name} has no docstring"
    assert set(tmaze.__all__) <= set(dir(tmaze))
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        tmaze.nothing  # noqa: B018  (the attribute access is the test)


def test_import_tmaze_is_light():
    # the names resolve without Taichi: it starts only when something learns
    code = (
        "import sys, tmaze\n"
        "tmaze.Maze, tmaze.LearnConfig, tmaze.train, tmaze.Result, tmaze.Policy, tmaze.figure3\n"
        "tmaze.render_tables, tmaze.load_maze('mazes/maze7.txt')\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('taichi', 'textual', 'tui')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_train_returns_policy_path_coverage_and_q(tmp_path):
    maze = tmaze.load_maze(DATA / "maze11x11.txt")
    result = tmaze.train(
        maze, preset="table2", start="varied", episodes=1500, max_moves=2000, seed=1, agents=2
    )
    assert isinstance(result, tmaze.Result) and result.maze is maze
    assert result.solved and result.optimal and result.coverage_pct == 100.0
    assert result.path[0] == maze.start and result.path[-1] == maze.goal
    assert result.path_length == len(result.path) - 1 == result.shortest_path_length
    assert result.config.start == "varied" and result.config.episodes == 1500
    # converged Q: 100 * gamma^d(s') for every available action (d = BFS distance to the goal)
    d = bfs_distances(maze.grid, maze.goal)
    q = result.q
    assert q.shape == (maze.height, maze.width, 4) and q.dtype == np.float64
    steps = ((-1, 0), (1, 0), (0, -1), (0, 1))
    for r, c in np.argwhere(maze.grid):
        if (r, c) == maze.goal:
            continue
        for a, (dr, dc) in enumerate(steps):
            r2, c2 = r + dr, c + dc
            if 0 <= r2 < maze.height and 0 <= c2 < maze.width and maze.grid[r2, c2]:
                assert q[r, c, a] == pytest.approx(100 * 0.9 ** d[r2, c2], rel=1e-9)
    assert "11x11 maze: solved" in str(result) and "coverage 100.0 %" in repr(result)
    record = result.record(experiment="api")
    rec.validate_record(record)
    assert record["experiment"] == "api" and record["path_length"] == result.path_length

    # the policy, saved and loaded, follows the same path from any cell
    path = tmp_path / "p.npz"
    result.policy.save(path)
    policy = tmaze.Policy.load(path, maze)
    assert policy.path(maze) == result.path
    for cell in [tuple(map(int, rc)) for rc in np.argwhere(maze.grid)][::7]:
        walk = policy.path(maze, cell)
        assert walk[0] == cell and walk[-1] == maze.goal and len(walk) - 1 == d[cell]
    other = tmaze.load_maze(DATA / "maze7x7.txt")
    with pytest.raises(TmazeError, match="another maze"):
        tmaze.Policy.load(path, other)


def test_train_takes_a_path_a_config_and_refuses_bad_options():
    config = tmaze.make_config("table1", heuristic="greedy", seed=2)
    result = tmaze.train(str(DATA / "maze7x7.txt"), config, agents=1)
    assert result.config.heuristic == "greedy" and result.config.agents == 1
    assert result.stats.stop_reason == "greedy" and result.solved
    with pytest.raises(TmazeError, match="unknown learning option 'episdoes'.*episodes"):
        tmaze.train(DATA / "maze7x7.txt", episdoes=3)
    with pytest.raises(TmazeError, match="config or a preset"):
        tmaze.train(DATA / "maze7x7.txt", config, preset="table2")
    with pytest.raises(TmazeError, match="must be a Maze"):
        tmaze.train(np.ones((5, 5)))


def test_experiments_as_functions_return_records():
    records = tmaze.figure4(sizes=[7], repeats=1, episodes=20, max_moves=500, agents=1)
    assert [(r["experiment"], r["variant"]) for r in records] == [
        ("init", "fixed"),
        ("init", "varied"),
    ]
    for r in records:
        rec.validate_record(r)
        assert r["size"] == 7 and r["config"]["episodes"] == 20
    rows = tmaze.table_rows(records)
    assert [row["variant"] for row in rows] == ["fixed", "varied"]
    with pytest.raises(TmazeError, match="unknown experiment"):
        tmaze.run_experiment("figure9")


def python_blocks(page) -> list[str]:
    """The ```python blocks of a Markdown page, as a reader would paste them."""
    text = page.read_text(encoding="utf-8")
    return [part.split("```", 1)[0] for part in text.split("```python\n")[1:]]


def _run_block(block: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", block], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_the_readme_python_block_runs_as_pasted():
    (block,) = python_blocks(ROOT / "README.md")
    assert "tmaze.train(" in block
    assert "21x21 maze: solved" in _run_block(block)


@pytest.mark.slow
def test_the_python_pages_api_block_runs_as_pasted():
    block = python_blocks(ROOT / "docs" / "python.md")[0]
    assert "tmaze.train(" in block
    out = _run_block(block)
    assert "21x21 maze: solved" in out
    assert "moves to the goal" in out and "Figure 3: heuristics" in out


@pytest.mark.slow
def test_the_python_pages_gymnasium_block_runs_as_pasted():
    pytest.importorskip("gymnasium", reason='the "gym" extra (gymnasium) is absent')
    block = python_blocks(ROOT / "docs" / "python.md")[1]
    assert 'gymnasium.make("tmaze/Maze-v0"' in block
    out = _run_block(block)
    assert "at the goal: True" in out and "reward 100.0" in out


TRAINS_FROM_THREADS = f"""
import threading
import tmaze

maze = tmaze.load_maze({str(DATA / "maze7x7.txt")!r})
start, results = threading.Barrier(4), {{}}

def train(i):
    start.wait()  # all at once: the first calls start Taichi together
    try:
        results[i] = tmaze.train(maze, episodes=200, seed=i, threads=1).solved
    except Exception as e:
        results[i] = f"{{type(e).__name__}}: {{e}}"

threads = [threading.Thread(target=train, args=(i,)) for i in range(4)]
for t in threads:
    t.start()
for t in threads:
    t.join()
print(sorted(results.items()), tmaze.train(maze, episodes=100, threads=1).solved)
"""


def test_train_from_several_threads_at_once_runs_every_call():
    """Each thread's call learns (Taichi started once, kernels compiled one call at a time), the
    process's Taichi and stdout still work for the next call."""
    out = _run_block(TRAINS_FROM_THREADS)
    assert out == "[(0, True), (1, True), (2, True), (3, True)] True\n"


@pytest.mark.parametrize(
    "call",
    [
        tmaze.load_maze,
        tmaze.train,
        tmaze.read_records,
        lambda path: tmaze.write_records(path, []),
        lambda path: tmaze.Policy.load(path, tmaze.load_maze(DATA / "maze7x7.txt")),
    ],
    ids=["load_maze", "train", "read_records", "write_records", "Policy.load"],
)
def test_a_path_holding_a_nul_character_is_a_clean_value_error(call):
    """The OS refuses such a name with a bare ValueError; the API names the argument instead."""
    with pytest.raises(TmazeError, match="path holds a NUL character"):
        call("maze\0.txt")
