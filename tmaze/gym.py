"""A Gymnasium environment of a tmaze maze: `import tmaze.gym` registers `tmaze/Maze-v0`.

    import gymnasium, tmaze.gym
    env = gymnasium.make("tmaze/Maze-v0", maze="mazes/maze21.txt")   # a path or a tmaze Maze

Spaces
------
* observation: the agent's cell index `row * W + col`, `Discrete(H * W)` as in FrozenLake; with
  `observation="cell"`, the pair (row, col) as `MultiDiscrete([H, W])`.
* action: `Discrete(4)` in tmaze's codes (tmaze.core.maze.Action): 0 up, 1 down, 2 left, 3 right.
  A move into a wall (or off the grid) leaves the agent where it is; it still counts as a move.
  `info["action_mask"]` (int8, 4) says which actions lead into a free cell, as Taxi's does.

Reward and episode end (the paper's, tmaze.core.maze's module docstring)
-------------------------------------------------------------------
`reward` (100) on entering the goal, 0 for every other move; the episode terminates on entering the
goal and is truncated after `max_moves` moves. The start is the maze's start (`start="fixed"`) or
a uniformly drawn free cell other than the goal (`start="varied"`), from the env's own seeded
generator; `reset(options={"cell": (r, c)})` starts at a given free cell. Once an episode has
terminated or been truncated, `step` raises until `reset` (it never pays the goal twice).

Arguments are checked: a bad one raises ValueError or TypeError (tmaze's TmazeError and
TmazeTypeError) naming it, e.g. `max_moves=inf`, `reward=nan`, `reset(options="x")`.

Rendering: `render_mode="ansi"` gives text (`#` wall, `G` goal, `A` the agent); `"rgb_array"` an
(H * cell_pixels, W * cell_pixels, 3) uint8 image. Needs the optional extra `gym` (gymnasium);
nothing here imports Taichi.
"""

import numbers
import os

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as e:  # the optional extra is missing: say how to get it
    raise ImportError(
        'tmaze.gym needs gymnasium, which is not installed: pip install "tmaze[gym]"'
    ) from e

from tmaze.core.args import number_arg
from tmaze.core.config import LearnConfig
from tmaze.core.errors import TmazeError, TmazeTypeError
from tmaze.core.limits import MAX_IMAGE_BYTES
from tmaze.core.maze import Action, Maze, free_cell, load

ENV_ID = "tmaze/Maze-v0"

STEPS = tuple(action.offset for action in Action)
"""(row, col) step of each action code: tmaze.core.maze.Action, 0 up, 1 down, 2 left, 3 right."""

_COLOURS = {
    "wall": (40, 40, 40),
    "free": (245, 245, 245),
    "goal": (60, 170, 75),
    "agent": (215, 50, 40),
}


MAX_EPISODE_MOVES = 2**62
"""The largest max_moves (what LearnConfig takes)."""
MAX_CELL_PIXELS = 64
"""The largest cell_pixels of an rgb_array frame."""


def _integer_arg(name: str, value, lo: int, hi: int) -> int:
    """`value` as an int in lo..hi; TmazeTypeError for a non-integer (inf, 2.5, "8", True),
    TmazeError out of range."""
    if not isinstance(value, numbers.Integral) or isinstance(value, bool):
        raise TmazeTypeError(f"{ENV_ID}: {name} must be an integer, not {value!r}")
    if not lo <= int(value) <= hi:
        raise TmazeError(f"{ENV_ID}: {name} must be in {lo}..{hi}, not {value}")
    return int(value)


def _finite_arg(name: str, value) -> float:
    """`value` as a finite float; TmazeTypeError for a non-number, TmazeError for nan or inf."""
    return number_arg(ENV_ID, name, value)


class MazeEnv(gymnasium.Env):
    """A tmaze maze as a Gymnasium environment (see the module docstring for the rules)."""

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 8}

    def __init__(
        self,
        maze,
        max_moves: int = LearnConfig.max_moves,
        observation: str = "index",
        start: str = "fixed",
        reward: float = LearnConfig.reward,
        render_mode: str | None = None,
        cell_pixels: int = 8,
    ):
        if not isinstance(maze, Maze):
            if not isinstance(maze, (str, os.PathLike)):
                raise TmazeTypeError(f"{ENV_ID}: maze must be a Maze or a path, not {maze!r}")
            maze = load(maze)
        for name, value, allowed in (
            ("observation", observation, ("index", "cell")),
            ("start", start, ("fixed", "varied")),
            ("render_mode", render_mode, (None, *self.metadata["render_modes"])),
        ):
            if not isinstance(value, (str, type(None))) or value not in allowed:
                raise TmazeError(f"{ENV_ID}: {name} {value!r} is not one of {allowed}")
        self.maze = maze
        self.max_moves = _integer_arg("max_moves", max_moves, 1, MAX_EPISODE_MOVES)
        self.reward = _finite_arg("reward", reward)
        self.start_mode = start
        self.render_mode = render_mode
        self.cell_pixels = _integer_arg("cell_pixels", cell_pixels, 1, MAX_CELL_PIXELS)
        image_bytes = maze.height * maze.width * self.cell_pixels**2 * 3
        if render_mode == "rgb_array" and image_bytes > MAX_IMAGE_BYTES:
            raise TmazeError(
                f"{ENV_ID}: an rgb_array frame of this maze at cell_pixels {self.cell_pixels} "
                f"would take {image_bytes} bytes, more than {MAX_IMAGE_BYTES} (tmaze.core.limits); "
                "lower cell_pixels"
            )
        h, w = maze.height, maze.width
        self.action_space = spaces.Discrete(4)
        if observation == "index":
            self.observation_space = spaces.Discrete(h * w)
        else:
            self.observation_space = spaces.MultiDiscrete([h, w])
        self._cell_obs = observation == "cell"
        free = [tuple(map(int, rc)) for rc in np.argwhere(maze.grid)]
        self._starts = [c for c in free if c != maze.goal]
        self._cell = maze.start
        self._moves = 0
        self._ended = None  # "terminated" or "truncated" once the episode is over

    # -- the Gymnasium interface ------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:  # Gymnasium's seeding takes only a Python int: numpy's converted
            seed = _integer_arg("seed", seed, 0, 2**64 - 1)
        if options is not None and not isinstance(options, dict):
            raise TmazeTypeError(
                f"{ENV_ID}: reset options must be a dict (or None), not {options!r}"
            )
        unknown = sorted(map(repr, set(options or {}) - {"cell"}))
        if unknown:
            raise TmazeError(
                f"{ENV_ID}: unknown reset options {', '.join(unknown)} (known: 'cell')"
            )
        super().reset(seed=seed)
        cell = (options or {}).get("cell")
        if cell is not None:
            cell = free_cell("reset cell", cell, self.maze.grid, ENV_ID)
            if cell == self.maze.goal:
                raise TmazeError(f"{ENV_ID}: reset cell {cell} is the goal")
        elif self.start_mode == "varied":
            cell = self._starts[int(self.np_random.integers(len(self._starts)))]
        else:
            cell = self.maze.start
        self._cell, self._moves, self._ended = cell, 0, None
        return self._observation(), self._info()

    def step(self, action):
        if self._ended is not None:
            raise TmazeError(
                f"{ENV_ID}: the episode has ended ({self._ended}); call reset() before step()"
            )
        if isinstance(action, (bool, np.bool_)):  # Discrete(4) takes True, an int, for 1
            raise TmazeTypeError(f"{ENV_ID}: action must be an integer, not {action!r}")
        if not self.action_space.contains(action):
            raise TmazeError(f"{ENV_ID}: action {action!r} is not one of 0, 1, 2, 3")
        dr, dc = STEPS[int(action)]
        target = (self._cell[0] + dr, self._cell[1] + dc)
        if self._free(target):
            self._cell = target
        self._moves += 1
        terminated = self._cell == self.maze.goal
        reward = self.reward if terminated else 0.0
        truncated = not terminated and self._moves >= self.max_moves
        if terminated or truncated:
            self._ended = "terminated" if terminated else "truncated"
        return self._observation(), reward, terminated, truncated, self._info()

    def render(self):
        if self.render_mode == "ansi":
            return self._ansi()
        if self.render_mode == "rgb_array":
            return self._rgb()
        return None

    # -- helpers ---------------------------------------------------------------------------

    @property
    def cell(self) -> tuple[int, int]:
        """The agent's cell (row, col)."""
        return self._cell

    def _free(self, cell) -> bool:
        r, c = cell
        return 0 <= r < self.maze.height and 0 <= c < self.maze.width and bool(self.maze.grid[r, c])

    def _observation(self):
        r, c = self._cell
        if self._cell_obs:
            return np.array([r, c], dtype=np.int64)
        return np.int64(r * self.maze.width + c)

    def _info(self) -> dict:
        r, c = self._cell
        mask = [self._free((r + dr, c + dc)) for dr, dc in STEPS]
        return {
            "cell": self._cell,
            "moves": self._moves,
            "action_mask": np.array(mask, dtype=np.int8),
        }

    def _ansi(self) -> str:
        rows = []
        for r in range(self.maze.height):
            line = []
            for c in range(self.maze.width):
                if (r, c) == self._cell:
                    line.append("A")
                elif (r, c) == self.maze.goal:
                    line.append("G")
                else:
                    line.append("." if self.maze.grid[r, c] else "#")
            rows.append("".join(line))
        return "\n".join(rows) + "\n"

    def _rgb(self) -> np.ndarray:
        grid = np.asarray(self.maze.grid, dtype=bool)
        image = np.where(grid[..., None], _COLOURS["free"], _COLOURS["wall"]).astype(np.uint8)
        image[self.maze.goal] = _COLOURS["goal"]
        image[self._cell] = _COLOURS["agent"]
        k = self.cell_pixels
        return np.ascontiguousarray(image.repeat(k, axis=0).repeat(k, axis=1))


if ENV_ID not in gymnasium.registry:  # importing twice (a reload) must not register twice
    gymnasium.register(id=ENV_ID, entry_point="tmaze.gym:MazeEnv")
