"""The versioned result record (one learning run as plain JSON) and its files: JSON, JSONL, CSV.

A record holds the metric names of docs/formats.md (`episodes`, `moves`, `learning_time_s`,
`compile_time_s`, `moves_per_s`, `solved`, `path_length`, `shortest_path_length`, `optimal`,
`coverage_pct`, `pruned_actions`), the full `config` (every LearnConfig field), the resolved
`seed`, the `maze` (where it came from, its size and hash), the `machine` it ran on,
`tmaze_version` and `schema`. Callers add their own keys (experiment, variant, size, repeat,
job_id, ...) through `make_record(..., **extra)`.

Files of records: `write_records` writes a JSON array (or JSON Lines when the name ends in .jsonl),
atomically; `read_records` reads either form; CSV has one row per record with dotted nested keys.
The JSON Lines primitives (`jsonl_line`, `split_lines`, `parse_record`) are the one reader and
writer of lines that bench, batch and report share. Everything written is strict JSON (`dumps`:
no NaN or Infinity); reading refuses non-objects and JSON nested deeper than MAX_DEPTH.
`SCHEMA` changes when a key changes meaning or goes away.
"""

import csv
import errno
import functools
import io
import json
import math
import os
import platform
import socket
import sys
import time
from dataclasses import asdict, fields, is_dataclass

from tmaze import __version__
from tmaze.core.config import I64_MAX, LearnConfig
from tmaze.core.errors import TmazeError

SCHEMA = 1

_NUMBER = (int, float)
_TYPES = {"int": int, "float": float, "str": str, "bool": bool}  # annotations given as strings

# Metric name -> allowed types (None means the value may be null).
METRICS = {
    "episodes": (int,),
    "moves": (int,),
    "learning_time_s": _NUMBER,
    "compile_time_s": _NUMBER,
    "moves_per_s": _NUMBER,
    "solved": (bool,),
    "path_length": (int, None),
    "shortest_path_length": (int, None),
    "optimal": (bool,),
    "coverage_pct": _NUMBER,
    "pruned_actions": (int,),
}

MAZE_KEYS = {
    "source": (str,),
    "height": (int,),
    "width": (int,),
    "free_cells": (int,),
    "digest": (str,),
    "start": (list,),
    "goal": (list,),
}


class RecordError(TmazeError):
    """A record that does not follow the schema."""


def maze_info(maze, generator: str | None = None, seed: int | None = None, path=None) -> dict:
    """Where a maze came from and what it is: source, (path | generator + seed), size, free cells,
    hash."""
    info = {
        "source": str(maze.source),
        "height": maze.height,
        "width": maze.width,
        "free_cells": maze.free_cells,
        "digest": maze.digest(),
        "start": [int(maze.start[0]), int(maze.start[1])],
        "goal": [int(maze.goal[0]), int(maze.goal[1])],
    }
    if path is not None:
        info["path"] = os.fspath(path)
    if generator is not None:
        info["generator"] = generator
        info["seed"] = int(seed if seed is not None else 0)
    return info


@functools.lru_cache(maxsize=1)
def machine_info() -> dict:
    """The host a run was measured on (no taichi import: versions come from package metadata)."""
    from importlib import metadata

    def version(name):
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None

    return {
        "host": socket.gethostname(),
        "system": platform.system(),
        "release": platform.release(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count() or 1,
        "python": platform.python_version(),
        "numpy": version("numpy"),
        "taichi": version("taichi"),
    }


_PLAIN_TYPES = frozenset((bool, int, float, str, type(None)))


def _plain(value):
    """JSON-friendly copy: numpy scalars to Python numbers, tuples to lists."""
    if type(value) in _PLAIN_TYPES:  # most values: the exact type (numpy's float64 is a float)
        return value
    if hasattr(value, "item") and not isinstance(value, (list, dict, str)):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def make_record(maze, result, maze_meta: dict | None = None, **extra) -> dict:
    """One run as a record. `result` is a tmaze.learning.learner.RunStats (or a dict with the same
    names and a `config`); `maze_meta` is `maze_info(...)` when the caller knows more (generator,
    seed, path); `extra` keys (experiment, variant, size, repeat, job_id, ...) are added as they
    are."""
    if hasattr(result, "to_record"):
        base = result.to_record()
    elif isinstance(result, dict):
        base = dict(result)
    else:
        raise TypeError(f"make_record needs a Result or a dict, not {type(result).__name__}")
    config = base.get("config")
    if is_dataclass(config):
        config = asdict(config)
    record = {"schema": SCHEMA, "tmaze_version": __version__}
    for key in METRICS:
        record[key] = base.get(key)
    record["config"] = dict(config) if config is not None else None
    record["seed"] = base.get("seed", (config or {}).get("seed"))
    for key in ("stop_reason", "threads"):
        if key in base:
            record[key] = base[key]
    record["maze"] = maze_meta if maze_meta is not None else maze_info(maze)
    record["machine"] = machine_info()
    record["time"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    for key, value in base.items():
        record.setdefault(key, value)
    record.update(extra)
    return _plain(record)


def _type_ok(value, allowed) -> bool:
    if value is None:
        return None in allowed
    if isinstance(value, bool):  # bool is an int subclass: only a bool field takes it
        return bool in allowed
    return isinstance(value, tuple(t for t in allowed if t is not None))


def _names(allowed) -> str:
    return " or ".join("null" if t is None else t.__name__ for t in allowed)


def _shown(value) -> str:
    # JSON has no bound on an integer's digits: the message names its size, not its digits
    if type(value) is int and value.bit_length() > 64:
        return f"an integer of {value.bit_length()} bits"
    return repr(value)


def _require(name: str, value, allowed) -> None:
    """RecordError unless `value` has one of the `allowed` types (None: null) and, when a number,
    is one the tables can take: a finite float, or an integer of 64 bits (signed, or unsigned as
    a seed is)."""
    if not _type_ok(value, allowed):
        raise RecordError(f"{name} must be {_names(allowed)}, not {_shown(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise RecordError(f"{name} must be a finite number, not {value!r}")
    if type(value) is int and not -(2**63) <= value < 2**64:
        raise RecordError(f"{name} must fit in 64 bits, not {_shown(value)}")


def validate_record(record) -> None:
    """Raise RecordError("problem") unless `record` follows the schema (extra keys are allowed):
    every checked number finite and of 64 bits, the counts within i64."""
    if not isinstance(record, dict):
        raise RecordError(f"a record is a JSON object, not {type(record).__name__}")
    if record.get("schema") != SCHEMA:
        raise RecordError(f"schema is {record.get('schema')!r}, this tmaze reads schema {SCHEMA}")
    if not isinstance(record.get("tmaze_version"), str):
        raise RecordError("tmaze_version must be a string")
    for key, allowed in METRICS.items():
        if key not in record:
            raise RecordError(f"missing key {key!r}")
        _require(key, record[key], allowed)
    for key in ("episodes", "moves", "pruned_actions"):
        if record[key] < 0:
            raise RecordError(f"{key} must be >= 0, not {record[key]}")
        if record[key] > I64_MAX:  # the kernels count in i64
            raise RecordError(f"{key} must be at most {I64_MAX}, not {_shown(record[key])}")
    if record["learning_time_s"] < 0 or record["compile_time_s"] < 0:
        raise RecordError("times must be >= 0")
    if not 0.0 <= record["coverage_pct"] <= 100.0:
        raise RecordError(f"coverage_pct must be in 0..100, not {record['coverage_pct']}")
    config = record.get("config")
    if not isinstance(config, dict):
        raise RecordError("config must be an object with every LearnConfig field")
    for f in fields(LearnConfig):
        if f.name not in config:
            raise RecordError(f"config lacks {f.name!r}")
        kind = _TYPES.get(f.type, f.type) if isinstance(f.type, str) else f.type
        allowed = _NUMBER if kind is float else (kind,)
        _require(f"config.{f.name}", config[f.name], allowed)
    _require("seed", record.get("seed"), (int,))
    maze = record.get("maze")
    if not isinstance(maze, dict):
        raise RecordError("maze must be an object (source, height, width, free_cells, digest)")
    for key, allowed in MAZE_KEYS.items():
        _require(f"maze.{key}", maze.get(key), allowed)
    if not isinstance(record.get("machine"), dict):
        raise RecordError("machine must be an object")
    for key in TEXT_LABELS:  # the table's labels, when present
        if record.get(key) is not None and not isinstance(record[key], str):
            raise RecordError(f"{key} must be a string, not {record[key]!r}")
    for key in ("size", "repeat"):
        if record.get(key) is not None:
            _require(key, record[key], (int,))
    if record.get("status") not in (None, "ok"):  # a failed job's record holds no results
        raise RecordError(f"status of a run's record must be 'ok', not {record['status']!r}")


TEXT_LABELS = ("experiment", "variant", "row", "impl", "job_id", "status")
"""Optional record keys that label a table's cells: strings when present."""


MAX_DEPTH = 64
"""Deepest nesting read from a file: records are a few levels deep; deeper is hostile input."""


def dumps(value, **kwargs) -> str:
    """Strict JSON (never NaN or Infinity), keys sorted: the encoder of every file tmaze writes."""
    return json.dumps(value, sort_keys=True, allow_nan=False, **kwargs)


def jsonl_line(record: dict) -> bytes:
    """One record as one JSON Lines line, newline included."""
    return (dumps(record) + "\n").encode("utf-8")


def dumps_records(records, jsonl: bool = False) -> str:
    if jsonl:
        return "".join(dumps(r) + "\n" for r in records)
    return dumps(list(records), indent=1) + "\n"


def write_records(path, records) -> None:
    """Write records atomically: JSON Lines when the name ends in .jsonl, else one JSON array."""
    from tmaze.core.args import path_arg, records_arg
    from tmaze.core.io import atomic_write

    path = path_arg("write_records", "path", path)
    records = records_arg("write_records", records)
    atomic_write(path, dumps_records(records, jsonl=path.endswith(".jsonl")))


def read_bytes(path, what: str = "results file") -> bytes:
    """A regular file's bytes, at most MAX_RESULTS_BYTES (tmaze.core.io's input policy: a FIFO, a
    device or a folder is refused at once). A missing file raises FileNotFoundError (a results
    file not yet written holds nothing); other problems TmazeError."""
    from tmaze.core.io import missing_reason, read_regular
    from tmaze.core.limits import MAX_RESULTS_BYTES

    path = os.fspath(path)
    if path and not os.path.exists(path):  # missing, or a dangling symlink: says which
        raise FileNotFoundError(errno.ENOENT, missing_reason(path), path)
    return read_regular(path, MAX_RESULTS_BYTES, what)


def too_deep(value) -> bool:
    """Whether lists and dicts in `value` nest deeper than MAX_DEPTH (walked without recursion, so
    any depth a parser returns is safe to check)."""
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if depth > MAX_DEPTH:
            return True
        if isinstance(item, dict):
            stack.extend((v, depth + 1) for v in item.values())
        elif isinstance(item, list):
            stack.extend((v, depth + 1) for v in item)
    return False


def parse_json(text: str | bytes):
    """The value of a JSON text, or raise ValueError with a short reason (bad JSON, not UTF-8,
    nested deeper than MAX_DEPTH, NaN or Infinity, an integer too long to read)."""

    def refuse(word):
        raise ValueError(f"{word} is not JSON")

    def integer(digits):
        # int() refuses more digits than this (a guard against quadratic conversion), with
        # advice meant for programmers
        if len(digits.lstrip("-")) > sys.get_int_max_str_digits():
            raise ValueError(f"an integer of {len(digits.lstrip('-'))} digits")
        return int(digits)

    try:
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        value = json.loads(text, parse_constant=refuse, parse_int=integer)
    except UnicodeDecodeError:
        raise ValueError("not UTF-8 text") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"not valid JSON: {e.msg}") from None
    except RecursionError:
        raise ValueError(f"JSON nested deeper than {MAX_DEPTH} levels") from None
    if too_deep(value):
        raise ValueError(f"JSON nested deeper than {MAX_DEPTH} levels")
    return value


def split_lines(data: bytes) -> tuple[list[tuple[int, bytes]], bytes]:
    """(line number, line) of every complete, non-blank line of JSON Lines data, and the bytes after
    the last newline (a last line whose newline is missing, or a torn write)."""
    *complete, tail = data.split(b"\n")
    return [(n, raw) for n, raw in enumerate(complete, 1) if raw.strip()], tail


def parse_record(raw: bytes, where: str) -> dict:
    """One JSON Lines line as a record object, else TmazeError "WHERE: problem"."""
    try:
        value = parse_json(raw)
    except ValueError as e:
        raise TmazeError(f"{where}: {e}") from None
    if not isinstance(value, dict):
        raise TmazeError(f"{where}: a record is a JSON object, not {type(value).__name__}")
    return value


def read_records(path, validate: bool = True) -> list[dict]:
    """Records of a file written by write_records (a JSON array, one object, or JSON Lines).
    Problems raise TmazeError "FILE:LINE: problem"."""
    from tmaze.core.args import path_arg

    path = path_arg("read_records", "path", path)
    try:
        data = read_bytes(path)
    except FileNotFoundError as e:
        raise TmazeError(f"{path}: cannot read: {e.strerror}") from None
    items = []  # (line number, record)
    if data.lstrip().startswith(b"["):
        try:
            values = parse_json(data)
        except ValueError as e:
            raise TmazeError(f"{path}: {e}") from None
        for value in values:
            if not isinstance(value, dict):
                raise TmazeError(f"{path}: a record is a JSON object, not {type(value).__name__}")
            items.append((1, value))
    else:
        lines, tail = split_lines(data)
        if tail.strip():
            lines.append((len(lines) + 1, tail))
        try:
            items = [(n, parse_record(raw, f"{path}:{n}")) for n, raw in lines]
        except TmazeError:
            if len(lines) < 2:
                raise
            try:  # maybe one pretty-printed object
                items = [(1, parse_record(data, path))]
            except TmazeError:
                pass
            if not items:
                raise
    if validate:
        for lineno, record in items:
            try:
                validate_record(record)
            except RecordError as e:
                raise TmazeError(f"{path}:{lineno}: {e}") from None
    return [r for _, r in items]


def flatten(record: dict) -> dict:
    """One level of keys for CSV: nested objects become dotted names (config.gamma, maze.digest)."""
    out = {}
    for key, value in record.items():
        if isinstance(value, dict):
            for sub, v in value.items():
                out[f"{key}.{sub}"] = dumps(v) if isinstance(v, (list, dict)) else v
        elif isinstance(value, list):
            out[key] = dumps(value)
        else:
            out[key] = value
    return out


def dumps_csv(records) -> str:
    rows = [flatten(r) for r in records]
    columns = []
    for row in rows:
        columns.extend(k for k in row if k not in columns)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def write_csv(path, records) -> None:
    """Records as CSV (one row per run, nested keys dotted), written atomically."""
    from tmaze.core.io import atomic_write

    atomic_write(path, dumps_csv(records))


def parse_where(text: str) -> tuple[str, str]:
    """`KEY=VALUE` of `--where` (KEY dotted for nested keys: config.heuristic); TmazeError else."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise TmazeError(f"--where {text!r}: expected KEY=VALUE, e.g. config.heuristic=deadend")
    return key.strip(), value.strip()


def _matches(value, wanted: str) -> bool:
    if isinstance(value, bool):
        return wanted.lower() == str(value).lower()
    if isinstance(value, (int, float)):
        try:
            return float(wanted) == value
        except ValueError:
            return False
    if value is None:
        return wanted in ("", "null", "none")
    return str(value) == wanted


def select(records, conditions) -> list[dict]:
    """The records matching every (KEY, VALUE) of `conditions`: KEY a flat or dotted key
    (`size`, `config.heuristic`, `maze.generator`); numbers compare as numbers, true/false as
    booleans. A record without the key does not match."""
    out = []
    for record in records:
        flat = flatten(record)
        if all(key in flat and _matches(flat[key], wanted) for key, wanted in conditions):
            out.append(record)
    return out
