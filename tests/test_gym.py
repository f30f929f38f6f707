"""The Gymnasium environment tmaze/Maze-v0: check_env, the paper's reward and termination,
truncation, observations, rendering, a random rollout that ends, tmaze's greedy policy inside."""

import subprocess
import sys

import numpy as np
import pytest
from helpers import DATA, ROOT

from tmaze.core.errors import TmazeError, TmazeTypeError
from tmaze.core.maze import load
from tmaze.core.metrics import bfs_distances

gymnasium = pytest.importorskip("gymnasium", reason='the "gym" extra (gymnasium) is absent')
from gymnasium.utils.env_checker import check_env  # noqa: E402  (after the importorskip)

import tmaze.gym  # noqa: E402  (registers tmaze/Maze-v0)

MAZE7 = str(DATA / "maze7x7.txt")


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"observation": "cell", "start": "varied"},
        {"render_mode": "ansi"},
        {"render_mode": "rgb_array", "max_moves": 50},
    ],
)
def test_check_env_passes(options):
    env = gymnasium.make("tmaze/Maze-v0", maze=MAZE7, **options)
    check_env(env.unwrapped, skip_render_check=False)
    assert env.action_space == gymnasium.spaces.Discrete(4)


def test_random_rollout_ends():
    env = gymnasium.make("tmaze/Maze-v0", maze=str(DATA / "maze15x15.txt"), max_moves=300)
    env.action_space.seed(3)
    obs, info = env.reset(seed=3)
    moves = 0
    while moves < 1000:  # a bound for the test only: the env must end the episode by 300
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        moves += 1
        assert env.observation_space.contains(obs)
        if terminated or truncated:
            break
    assert terminated or truncated
    assert info["moves"] == moves <= 300 and truncated == (moves == 300 and not terminated)
    assert reward == (100.0 if terminated else 0.0)


def _shortest_actions(maze, cell):
    """The actions of a shortest path from `cell` to the goal (down the BFS distances)."""
    d = bfs_distances(maze.grid, maze.goal)
    actions = []
    while cell != maze.goal:
        for a, (dr, dc) in enumerate(tmaze.gym.STEPS):
            nxt = (cell[0] + dr, cell[1] + dc)
            if 0 <= nxt[0] < maze.height and 0 <= nxt[1] < maze.width and d[nxt] == d[cell] - 1:
                actions.append(a)
                cell = nxt
                break
    return actions


def test_reward_on_entering_the_goal_and_walls_keep_the_agent():
    maze = load(MAZE7)
    env = gymnasium.make("tmaze/Maze-v0", maze=maze)
    obs, info = env.reset(seed=0)
    assert obs == maze.start[0] * maze.width + maze.start[1] and info["cell"] == maze.start
    up = 0  # (1, 1): the row above is wall
    assert info["action_mask"][up] == 0
    obs, reward, terminated, truncated, info = env.step(up)
    assert info["cell"] == maze.start and reward == 0.0 and not terminated and info["moves"] == 1
    actions = _shortest_actions(maze, maze.start)
    for i, a in enumerate(actions):
        obs, reward, terminated, truncated, info = env.step(a)
        last = i == len(actions) - 1
        assert (reward, terminated, truncated) == (
            (100.0, True, False) if last else (0.0, False, False)
        )
    assert obs == maze.goal[0] * maze.width + maze.goal[1]


def test_truncation_at_max_moves_and_cell_observations():
    env = gymnasium.make("tmaze/Maze-v0", maze=MAZE7, max_moves=3, observation="cell")
    obs, _ = env.reset(options={"cell": (3, 1)})
    assert obs.tolist() == [3, 1] and env.observation_space.contains(obs)
    results = [env.step(0)[2:4] for _ in range(3)]  # (terminated, truncated)
    assert results == [(False, False), (False, False), (False, True)]
    with pytest.raises(TmazeError, match="is on a wall"):
        env.reset(options={"cell": (0, 0)})


def test_varied_starts_follow_the_seed():
    env = gymnasium.make("tmaze/Maze-v0", maze=MAZE7, start="varied")
    first = [env.reset(seed=s)[1]["cell"] for s in range(8)]
    again = [env.reset(seed=s)[1]["cell"] for s in range(8)]
    assert first == again and len(set(first)) > 1
    assert tmaze.gym.MazeEnv(load(MAZE7)).maze.goal not in first


def test_a_numpy_integer_seed_is_the_same_seed():
    env = tmaze.gym.MazeEnv(load(MAZE7), start="varied")
    cells = [env.reset(seed=seed)[1]["cell"] for seed in (3, np.int64(3), np.uint64(3))]
    assert cells[0] == cells[1] == cells[2]
    with pytest.raises(TmazeTypeError, match="seed must be an integer"):
        env.reset(seed=np.float64(3))


@pytest.mark.parametrize("action", [True, False, np.True_, np.False_])
def test_a_bool_is_not_an_action(action):
    env = tmaze.gym.MazeEnv(load(MAZE7))
    env.reset(seed=0)
    with pytest.raises(TmazeTypeError, match="action must be an integer"):
        env.step(action)
    assert env.cell == load(MAZE7).start and env.step(np.int64(1))[4]["moves"] == 1


def test_render_modes():
    maze = load(MAZE7)
    text = gymnasium.make("tmaze/Maze-v0", maze=maze, render_mode="ansi")
    text.reset(seed=0)
    lines = text.render().splitlines()
    assert len(lines) == maze.height and lines[1][1] == "A" and "G" in lines[maze.goal[0]]
    assert lines[0] == "#" * maze.width
    image_env = gymnasium.make("tmaze/Maze-v0", maze=maze, render_mode="rgb_array", cell_pixels=4)
    image_env.reset(seed=0)
    image = image_env.render()
    assert image.shape == (maze.height * 4, maze.width * 4, 3) and image.dtype == np.uint8
    assert (image[0, 0] != image[4 + 1, 4 + 1]).any()  # wall and agent differ


def test_bad_arguments_are_one_line_errors():
    with pytest.raises(TmazeError, match="observation 'pixels'"):
        gymnasium.make("tmaze/Maze-v0", maze=MAZE7, observation="pixels")
    with pytest.raises(TmazeError, match=r"max_moves must be in 1\.\."):
        gymnasium.make("tmaze/Maze-v0", maze=MAZE7, max_moves=0)
    with pytest.raises(TmazeError, match="no such file"):
        gymnasium.make("tmaze/Maze-v0", maze=str(DATA / "missing.txt"))


def test_greedy_policy_of_tmaze_solves_the_env():
    import tmaze as api

    maze = load(DATA / "maze11x11.txt")
    result = api.train(
        maze, preset="table2", start="varied", episodes=1500, max_moves=2000, seed=1, agents=2
    )
    actions = result.policy.actions()
    env = gymnasium.make("tmaze/Maze-v0", maze=maze, start="varied")
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        d = bfs_distances(maze.grid, maze.goal)[info["cell"]]
        steps, terminated = 0, False
        while not terminated:
            obs, reward, terminated, truncated, info = env.step(int(actions[obs]))
            steps += 1
            assert not truncated
        assert steps == d and reward == 100.0


def test_import_registers_without_taichi():
    code = (
        "import sys, gymnasium, tmaze.gym\n"
        "assert 'tmaze/Maze-v0' in gymnasium.registry\n"
        "print([m for m in sys.modules if m.split('.')[0] == 'taichi'])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
