"""Saved policies: round trips (exact and float), the greedy path from a loaded policy, and every
way a file can be wrong (another maze's, truncated, foreign, missing, a directory, another
version)."""

import json
import os

import numpy as np
import pytest
from helpers import DATA

from tmaze.core import metrics
from tmaze.core.errors import TmazeError
from tmaze.core.generate import generate
from tmaze.core.maze import load
from tmaze.learning import policy as policies
from tmaze.learning.learner import Learner, make_config


def train(maze, **options):
    learner = Learner(maze, make_config(**options))
    for _ in learner.run():
        pass
    return learner


@pytest.fixture(scope="module")
def maze():
    return load(DATA / "maze11x11.txt")


@pytest.fixture(scope="module")
def exact_learner(maze):
    return train(maze, start="varied", episodes=3000, seed=1)


@pytest.fixture(scope="module")
def float_learner(maze):
    return train(maze, start="varied", episodes=3000, alpha=0.5, seed=1)


@pytest.fixture
def saved(exact_learner, tmp_path):
    path = tmp_path / "p.npz"
    policies.save(exact_learner.policy(), path)
    return path


def assert_same_policy(a, b):
    assert np.array_equal(a.value, b.value) and a.value.dtype == b.value.dtype
    assert np.array_equal(a.mask, b.mask) and a.mask.dtype == b.mask.dtype
    assert a.exact == b.exact
    assert a.maze_digest == b.maze_digest
    assert a.config == b.config


@pytest.mark.parametrize("which", ["exact_learner", "float_learner"])
def test_save_load_round_trip(request, maze, tmp_path, which):
    learner = request.getfixturevalue(which)
    original = learner.policy()
    path = tmp_path / "policy.npz"
    policies.save(original, path)
    loaded = policies.load(path, maze)
    assert_same_policy(loaded, original)
    assert loaded.exact == (which == "exact_learner")
    assert loaded.value.dtype == (np.int32 if loaded.exact else np.float64)
    # the loaded policy walks the same greedy path, a shortest one
    route = loaded.path(maze, maze.start)
    assert route == original.path(maze, maze.start)
    assert route[0] == maze.start and route[-1] == maze.goal
    assert len(route) - 1 == metrics.shortest_path_length(maze)
    assert os.listdir(tmp_path) == ["policy.npz"]  # written atomically: no temporary left behind


def test_loaded_policy_leads_to_the_goal_from_every_cell(saved, maze):
    """Varied start learned every cell: the path from any free cell is a shortest path."""
    loaded = policies.load(saved, maze)
    dist = metrics.bfs_distances(maze.grid, maze.goal)
    for r, c in zip(*np.nonzero(maze.grid), strict=True):
        route = loaded.path(maze, (r, c))
        assert route[-1] == maze.goal
        assert len(route) - 1 == dist[r, c]
        for (r1, c1), (r2, c2) in zip(route, route[1:], strict=False):
            assert abs(r1 - r2) + abs(c1 - c2) == 1 and maze.grid[r2, c2]


def test_a_policy_that_knows_nothing_stops_at_once(maze, tmp_path):
    learner = train(maze, episodes=0)
    route = learner.policy().path(maze, maze.start)
    assert route == [maze.start]
    assert (learner.policy().actions() == -1).all()


def test_saving_over_an_existing_file_replaces_it(exact_learner, float_learner, maze, tmp_path):
    path = tmp_path / "p.npz"
    policies.save(exact_learner.policy(), path)
    policies.save(float_learner.policy(), path)
    assert not policies.load(path, maze).exact
    assert os.listdir(tmp_path) == ["p.npz"]


def one_line_error(path, maze, *words):
    with pytest.raises(TmazeError) as info:
        policies.load(path, maze)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    for word in words:
        assert word in message, message
    return message


def test_a_policy_of_another_maze_is_refused(saved):
    other = generate(11, 11, seed=9)
    one_line_error(saved, other, "another maze")


def test_a_truncated_file_is_refused(saved, maze, tmp_path):
    data = saved.read_bytes()
    for size in (0, 10, len(data) // 2, len(data) - 1):
        cut = tmp_path / f"cut{size}.npz"
        cut.write_bytes(data[:size])
        one_line_error(cut, maze, "not a readable tmaze policy file")


def test_a_foreign_npz_is_refused(maze, tmp_path):
    path = tmp_path / "foreign.npz"
    np.savez(path, weights=np.zeros(3))
    one_line_error(path, maze, "not a tmaze policy file")
    path = tmp_path / "other-format.npz"
    np.savez(path, format=np.array("something-else"), value=np.zeros(3))
    one_line_error(path, maze, "not a tmaze policy file")


def test_a_plain_npy_or_text_file_is_refused(maze, tmp_path):
    npy = tmp_path / "array.npy"
    np.save(npy, np.zeros((11, 11, 4)))
    one_line_error(npy, maze, "not")
    text = tmp_path / "maze.txt"
    text.write_text((DATA / "maze11x11.txt").read_text())
    one_line_error(text, maze, "not a readable tmaze policy file")


def test_pickled_content_is_never_loaded(maze, tmp_path):
    """allow_pickle=False: an object array (which would need pickle) is refused, not executed."""
    path = tmp_path / "pickle.npz"
    np.savez(
        path,
        format=np.array(policies.FORMAT),
        version=np.array(policies.VERSION),
        value=np.array([{"a": 1}], dtype=object),
        mask=np.zeros((11, 11), np.uint8),
        exact=np.array(True),
        maze_digest=np.array(maze.digest()),
        config=np.array("{}"),
    )
    one_line_error(path, maze, "not a readable tmaze policy file")


def test_a_missing_file_or_a_directory_is_refused(maze, tmp_path):
    one_line_error(tmp_path / "nope.npz", maze, "no such file")
    one_line_error(tmp_path, maze)


def rewrite(saved, tmp_path, **changes):
    """A copy of a saved policy with some arrays replaced."""
    with np.load(saved, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    path = tmp_path / "changed.npz"
    np.savez(path, **arrays)
    return path


def test_another_format_version_is_refused(saved, maze, tmp_path):
    path = rewrite(saved, tmp_path, version=np.array(policies.VERSION + 1))
    one_line_error(path, maze, "version")


def test_arrays_of_the_wrong_shape_are_refused(saved, maze, tmp_path):
    path = rewrite(saved, tmp_path, value=np.zeros((11, 10, 4), np.int32))
    one_line_error(path, maze, "shapes")


def test_a_file_missing_an_array_is_refused(saved, maze, tmp_path):
    with np.load(saved, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k != "mask"}
    path = tmp_path / "no-mask.npz"
    np.savez(path, **arrays)
    one_line_error(path, maze, "not a readable tmaze policy file")


def test_the_file_records_what_it_says(saved, exact_learner):
    """The stored config is every LearnConfig field as JSON; the digest is the maze's."""
    with np.load(saved, allow_pickle=False) as data:
        assert str(data["format"]) == policies.FORMAT
        config = json.loads(str(data["config"]))
        assert str(data["maze_digest"]) == exact_learner.maze.digest()
    assert config["start"] == "varied" and config["episodes"] == 3000 and config["seed"] == 1
    assert config == {k: getattr(exact_learner.config, k) for k in config}
