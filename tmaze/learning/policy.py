"""Saved policies: what `tmaze train --save` writes and `tmaze solve` reads.

A policy file is a numpy .npz holding the learned values (exact moves-to-goal D as int32, or float64
Q when alpha < 1), the action mask, the maze's digest, the config as JSON and a format version. It
is read field by field from the zip, never with pickle.
"""

import json
import struct
import zipfile
import zlib
from dataclasses import asdict, dataclass

import numpy as np

from tmaze.core import io, metrics
from tmaze.core.args import instance_arg, path_arg
from tmaze.core.config import LearnConfig, config_fields, make_config
from tmaze.core.errors import TmazeError, TmazeTypeError
from tmaze.core.limits import POLICY_FILE_BYTES_PER_CELL
from tmaze.core.maze import Maze, free_cell
from tmaze.core.metrics import initial_mask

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

    def __post_init__(self):
        """The fields as load gives them (its dtypes, a value of the mask's shape by 4 actions):
        TmazeTypeError or TmazeError naming the field otherwise."""
        instance_arg("Policy", "exact", self.exact, (bool, np.bool_), "a bool")
        instance_arg("Policy", "maze_digest", self.maze_digest, str, "a str")
        instance_arg("Policy", "config", self.config, LearnConfig, "a tmaze.LearnConfig")
        for name, array, dtype in (
            ("mask", self.mask, np.uint8),
            ("value", self.value, np.int32 if self.exact else np.float64),
        ):
            if not isinstance(array, np.ndarray) or array.dtype != dtype:
                found = array.dtype if isinstance(array, np.ndarray) else type(array).__name__
                raise TmazeTypeError(
                    f"Policy: {name} must be a numpy array of {np.dtype(dtype)}, not {found}"
                )
        if self.mask.ndim != 2 or self.value.shape != (*self.mask.shape, 4):
            raise TmazeError(
                f"Policy: mask must be (H, W) and value (H, W, 4), not {self.mask.shape} and "
                f"{self.value.shape}"
            )

    def actions(self) -> np.ndarray:
        """Greedy action per cell index (-1 where nothing is learned)."""
        return metrics.greedy_actions(
            metrics.scores(self.value.ravel(), self.exact), self.mask.ravel()
        )

    def path(self, maze: Maze, start: tuple | None = None) -> list:
        """Greedy path cells (r, c) from `start` (default: the maze's start); it ends at the goal
        if the policy leads there."""
        if not isinstance(maze, Maze):
            raise TmazeTypeError(f"Policy.path: maze must be a tmaze.Maze, not {maze!r}")
        if self.mask.shape != (maze.height, maze.width):
            raise TmazeError(
                f"Policy.path: the policy is for a {self.mask.shape[0]}x{self.mask.shape[1]} "
                f"maze, not {maze.height}x{maze.width}"
            )
        if not _mask_fits(self.mask, maze):  # else the path would walk through walls
            raise TmazeError("Policy.path: the policy's action mask allows moves into walls")
        start = maze.start if start is None else free_cell("start", start, maze.grid, maze.source)
        w = maze.width
        cells = metrics.greedy_path(
            self.actions(),
            w,
            start[0] * w + start[1],
            maze.goal[0] * w + maze.goal[1],
            maze.free_cells,
        )
        return [(s // w, s % w) for s in cells]

    def save(self, path) -> None:
        """Write this policy to `path` (.npz), atomically: see the module function save."""
        save(self, path)

    @classmethod
    def load(cls, path, maze: Maze) -> "Policy":
        """Read the policy saved in `path` for `maze`: see the module function load."""
        return load(path, maze)


def save(policy: Policy, path) -> None:
    """Write atomically (nothing half-written on interruption; see tmaze.core.io)."""
    path = path_arg("Policy.save", "path", path)
    with io.atomic_open(path, "wb") as f:
        np.savez_compressed(
            f,
            format=np.array(FORMAT),
            version=np.array(VERSION),
            value=policy.value,
            mask=policy.mask,
            exact=np.array(policy.exact),
            maze_digest=np.array(policy.maze_digest),
            config=np.array(json.dumps(asdict(policy.config))),
        )


MAX_TEXT = 1 << 16
"""Characters a text field of a policy file (the config, the digest) may hold."""


def load(path, maze: Maze) -> Policy:
    """Read a policy for `maze`; a foreign, truncated, crafted or other maze's file is a TmazeError.

    Every field's type, shape and dtype is checked against the maze before use, and array sizes are
    read from the .npy headers inside the zip before anything is decompressed (so a deflate bomb
    costs nothing)."""
    name = path_arg("Policy.load", "path", path)
    instance_arg("Policy.load", "maze", maze, Maze, "a tmaze.Maze")
    h, w = maze.height, maze.width
    try:
        with io.open_regular(name, _max_bytes(h, w), "policy file") as f:
            with zipfile.ZipFile(f) as z:
                _check_members(z)
                if "format.npy" not in z.namelist() or _text(z, "format", 64) != FORMAT:
                    raise TmazeError(f"{name}: not a tmaze policy file")
                version = _array(z, "version", "iu", ()).item()
                if version != VERSION:
                    raise TmazeError(
                        f"{name}: policy format version {version} (this tmaze reads {VERSION})"
                    )
                digest = _text(z, "maze_digest", 64)
                if digest != maze.digest():
                    raise TmazeError(
                        f"{name}: the policy was learned on another maze (digest "
                        f"{digest!r}, this maze {maze.digest()!r})"
                    )
                exact = bool(_array(z, "exact", "b", ()).item())
                config_text = _text(z, "config", MAX_TEXT)
                value = _array(
                    z,
                    "value",
                    "i" if exact else "f",
                    (h, w, 4),
                    np.dtype(np.int32 if exact else np.float64),
                )
                mask = _array(z, "mask", "u", (h, w), np.dtype(np.uint8))
    except _Bad as e:
        raise TmazeError(f"{name}: not a readable tmaze policy file: {e}") from None
    except TmazeError:
        raise
    except (
        OSError,
        ValueError,
        KeyError,
        EOFError,
        OverflowError,
        RuntimeError,  # zipfile: an encrypted member
        NotImplementedError,  # zipfile: a compression method it does not know
        struct.error,
        zipfile.BadZipFile,
        zlib.error,
    ) as e:
        raise TmazeError(
            f"{name}: not a readable tmaze policy file ({e.__class__.__name__})"
        ) from None
    if not _mask_fits(mask, maze):
        raise TmazeError(f"{name}: the action mask allows moves into walls of this maze")
    config = _config(name, config_text)
    return Policy(value=value, mask=mask, exact=exact, maze_digest=digest, config=config)


def _mask_fits(mask: np.ndarray, maze: Maze) -> bool:
    """The (H, W) action mask allows no move into a wall of `maze` or off its grid."""
    return not (mask & ~initial_mask(maze.grid).reshape(mask.shape)).any()


def _max_bytes(h: int, w: int) -> int:
    """The largest policy file a maze of h x w cells can have (tmaze.core.limits)."""
    return POLICY_FILE_BYTES_PER_CELL * h * w + (1 << 20)


_COMPRESSIONS = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)
"""What numpy's savez writes; any other method in a policy file is a crafted or foreign file."""


def _check_members(z: zipfile.ZipFile) -> None:
    """Refuse, before any member is opened, a zip whose members are encrypted or use a method
    other than stored or deflate (zipfile would raise RuntimeError or NotImplementedError)."""
    for info in z.infolist():
        if info.flag_bits & 0x1:
            raise _Bad(f"member {info.filename!r} is encrypted")
        if info.compress_type not in _COMPRESSIONS:
            raise _Bad(f"member {info.filename!r} uses compression method {info.compress_type}")


_KIND_NAMES = {"iu": "an integer", "b": "bool", "U": "text"}


class _Bad(TmazeError):
    """A field of the file that is missing or of the wrong kind (load names the file)."""


def _array(z: zipfile.ZipFile, key: str, kinds: str, shape: tuple, dtype=None) -> np.ndarray:
    """The array `key` of an npz, read only after its header says it has this shape and a dtype of
    one of these kinds (or exactly `dtype`); TmazeError naming the field otherwise."""
    try:
        info = z.getinfo(key + ".npy")
    except KeyError:
        raise _Bad(f"no {key!r} array") from None
    with z.open(info) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            found, fortran, found_dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            found, fortran, found_dtype = np.lib.format.read_array_header_2_0(f)
        else:
            raise _Bad(f"{key!r} is stored in .npy format {version}, not 1.0 or 2.0")
        wrong_type = found_dtype.hasobject or found_dtype.kind not in kinds
        if wrong_type or (dtype is not None and found_dtype != dtype):
            wanted = dtype if dtype is not None else _KIND_NAMES.get(kinds, kinds)
            raise _Bad(f"{key!r} has dtype {found_dtype}, not {wanted}")
        if found != shape:
            maze = " (array shapes do not match the maze)" if shape else ""
            raise _Bad(f"{key!r} has shape {found}, not {shape}{maze}")
        nbytes = int(np.prod(shape, dtype=np.int64)) * found_dtype.itemsize
        if nbytes > info.file_size:
            raise _Bad(f"{key!r} is truncated")
        data = f.read(nbytes)  # bounded by the checked shape, whatever the deflate stream holds
    if len(data) != nbytes:
        raise _Bad(f"{key!r} is truncated")
    return np.frombuffer(data, found_dtype).reshape(shape, order="F" if fortran else "C").copy()


def _text(z: zipfile.ZipFile, key: str, max_chars: int) -> str:
    """A 0-d unicode field of at most `max_chars` characters."""
    try:
        info = z.getinfo(key + ".npy")
    except KeyError:
        raise _Bad(f"no {key!r} field") from None
    if info.file_size > 4 * max_chars + 1024:
        raise _Bad(f"{key!r} is longer than {max_chars} characters")
    return str(_array(z, key, "U", ()).item())


def _config(name: str, text: str) -> LearnConfig:
    """The LearnConfig stored as JSON: an object of known fields, validated like any other."""
    try:
        raw = json.loads(text)
    except (ValueError, RecursionError):
        raise TmazeError(f"{name}: the stored config is not JSON") from None
    if not isinstance(raw, dict):
        raise TmazeError(f"{name}: the stored config is not a JSON object")
    known = config_fields()
    try:
        return make_config(**{k: v for k, v in raw.items() if k in known})
    except TmazeError as e:
        raise TmazeError(f"{name}: the stored config is wrong: {e}") from None
