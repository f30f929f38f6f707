"""Saved policies: what `tmaze train --save` writes and `tmaze solve` reads.

A policy file is a numpy .npz (loaded with allow_pickle=False) holding the learned values (exact
moves-to-goal D as int32, or float64 Q when alpha < 1), the action mask, the maze's digest, the config
as JSON and a format version.
"""

import json
import zipfile
from dataclasses import asdict, dataclass, fields

import numpy as np

from tmaze import io, metrics
from tmaze.errors import TmazeError
from tmaze.learn import LearnConfig, scores
from tmaze.maze import Maze

FORMAT = "tmaze-policy"
VERSION = 1


@dataclass(frozen=True)
class Policy:
    """A learned greedy policy: `value` (H, W, 4) in the engine's representation, `mask` (H, W)."""

    value: np.ndarray
    mask: np.ndarray
    exact: bool
    maze_digest: str
    config: LearnConfig

    def actions(self) -> np.ndarray:
        """Greedy action per cell index (-1 where nothing is learned)."""
        return metrics.greedy_actions(scores(self.value.ravel(), self.exact), self.mask.ravel())

    def path(self, maze: Maze, start: tuple | None = None) -> list:
        """Greedy path cells (r, c) from `start` (default: the maze's start); it ends at the goal
        when the policy leads there."""
        start = maze.start if start is None else start
        w = maze.width
        cells = metrics.greedy_path(self.actions(), w, start[0] * w + start[1],
                                    maze.goal[0] * w + maze.goal[1], maze.free_cells)
        return [(s // w, s % w) for s in cells]

    def save(self, path) -> None:
        """Write this policy to `path` (.npz), atomically: see the module function save."""
        save(self, path)

    @classmethod
    def load(cls, path, maze: Maze) -> "Policy":
        """Read the policy saved in `path` for `maze`: see the module function load."""
        return load(path, maze)


def save(policy: Policy, path) -> None:
    """Write atomically (nothing half-written on interruption)."""
    with io.atomic_open(path, "wb") as f:
        np.savez_compressed(
            f, format=np.array(FORMAT), version=np.array(VERSION), value=policy.value,
            mask=policy.mask, exact=np.array(policy.exact),
            maze_digest=np.array(policy.maze_digest),
            config=np.array(json.dumps(asdict(policy.config))))


def load(path, maze: Maze) -> Policy:
    """Read a policy for `maze`; a foreign, truncated or other maze's file is a TmazeError."""
    try:
        loaded = np.load(path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):  # a bare .npy array loads as an ndarray
            raise TmazeError(f"{path}: not a tmaze policy file")
        with loaded as data:
            if "format" not in data or str(data["format"]) != FORMAT:
                raise TmazeError(f"{path}: not a tmaze policy file")
            if int(data["version"]) != VERSION:
                raise TmazeError(f"{path}: policy format version {int(data['version'])} "
                                 f"(this tmaze reads {VERSION})")
            value, mask = data["value"], data["mask"]
            exact, digest = bool(data["exact"]), str(data["maze_digest"])
            config_dict = json.loads(str(data["config"]))
    except TmazeError:
        raise
    except FileNotFoundError:
        raise TmazeError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise TmazeError(f"{path}: is a directory") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, json.JSONDecodeError) as e:
        raise TmazeError(f"{path}: not a readable tmaze policy file ({e.__class__.__name__})") from None
    if digest != maze.digest():
        raise TmazeError(f"{path}: the policy was learned on another maze (digest {digest}, "
                         f"this maze {maze.digest()})")
    if value.shape != (maze.height, maze.width, 4) or mask.shape != (maze.height, maze.width):
        raise TmazeError(f"{path}: array shapes do not match the {maze.height}x{maze.width} maze")
    known = {f.name for f in fields(LearnConfig)}
    config = LearnConfig(**{k: v for k, v in config_dict.items() if k in known})
    return Policy(value=value, mask=mask, exact=exact, maze_digest=digest, config=config)
