"""The versioned JSON result record: one learning run as plain JSON, shared by bench, batch and report.

A record holds DESIGN.md's metric names (`episodes`, `moves`, `learning_time_s`, `compile_time_s`,
`moves_per_s`, `solved`, `path_length`, `shortest_path_length`, `optimal`, `coverage_pct`,
`pruned_actions`), the full `config` (every LearnConfig field), the resolved `seed`, the `maze` (where it
came from, its size and hash), the `machine` it ran on, `tmaze_version` and `schema`. Callers add their
own keys (experiment, variant, size, repeat, job_id, ...) through `make_record(..., **extra)`.

Files of records: `write_records` writes a JSON array (or JSON Lines when the name ends in .jsonl),
atomically; `read_records` reads either form. `SCHEMA` changes when a key changes meaning or goes away.
"""

import csv
import functools
import io
import json
import os
import platform
import socket
import time
from dataclasses import asdict, fields, is_dataclass

from tmaze import __version__
from tmaze.errors import TmazeError
from tmaze.learn import LearnConfig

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
    """Where a maze came from and what it is: source, (path | generator + seed), size, free cells, hash."""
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


def _plain(value):
    """JSON-friendly copy: numpy scalars to Python numbers, tuples to lists."""
    if hasattr(value, "item") and not isinstance(value, (list, dict, str)):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def make_record(maze, result, maze_meta: dict | None = None, **extra) -> dict:
    """One run as a record. `result` is a tmaze.learn.Result (or a dict with the same names and a
    `config`); `maze_meta` is `maze_info(...)` when the caller knows more (generator, seed, path);
    `extra` keys (experiment, variant, size, repeat, job_id, ...) are added as they are."""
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


def validate_record(record) -> None:
    """Raise RecordError("problem") unless `record` follows the schema (extra keys are allowed)."""
    if not isinstance(record, dict):
        raise RecordError(f"a record is a JSON object, not {type(record).__name__}")
    if record.get("schema") != SCHEMA:
        raise RecordError(f"schema is {record.get('schema')!r}, this tmaze reads schema {SCHEMA}")
    if not isinstance(record.get("tmaze_version"), str):
        raise RecordError("tmaze_version must be a string")
    for key, allowed in METRICS.items():
        if key not in record:
            raise RecordError(f"missing key {key!r}")
        if not _type_ok(record[key], allowed):
            raise RecordError(f"{key} must be {_names(allowed)}, not {record[key]!r}")
    for key in ("episodes", "moves", "pruned_actions"):
        if record[key] < 0:
            raise RecordError(f"{key} must be >= 0, not {record[key]}")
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
        if not _type_ok(config[f.name], allowed):
            raise RecordError(f"config.{f.name} must be {_names(allowed)}, not {config[f.name]!r}")
    if not _type_ok(record.get("seed"), (int,)):
        raise RecordError(f"seed must be int, not {record.get('seed')!r}")
    maze = record.get("maze")
    if not isinstance(maze, dict):
        raise RecordError("maze must be an object (source, height, width, free_cells, digest)")
    for key, allowed in MAZE_KEYS.items():
        if not _type_ok(maze.get(key), allowed):
            raise RecordError(f"maze.{key} must be {_names(allowed)}, not {maze.get(key)!r}")
    if not isinstance(record.get("machine"), dict):
        raise RecordError("machine must be an object")


def dumps_records(records, jsonl: bool = False) -> str:
    if jsonl:
        return "".join(json.dumps(r, sort_keys=True) + "\n" for r in records)
    return json.dumps(list(records), indent=1, sort_keys=True) + "\n"


def write_records(path, records) -> None:
    """Write records atomically: JSON Lines when the name ends in .jsonl, else one JSON array."""
    from tmaze.io import atomic_write

    atomic_write(path, dumps_records(records, jsonl=os.fspath(path).endswith(".jsonl")))


def read_records(path, validate: bool = True) -> list[dict]:
    """Records of a file written by write_records (a JSON array, one object, or JSON Lines).
    Problems raise TmazeError "FILE:LINE: problem"."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise TmazeError(f"{path}: cannot read: {e.strerror or e}") from None
    stripped = text.lstrip()
    items = []  # (line number, record)
    if stripped.startswith("["):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise TmazeError(f"{path}:{e.lineno}: not valid JSON: {e.msg}") from None
        items = [(1, r) for r in data]
    else:
        for lineno, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            try:
                items.append((lineno, json.loads(line)))
            except json.JSONDecodeError as e:
                if not items and lineno == 1:
                    # Maybe one pretty-printed object.
                    try:
                        items = [(1, json.loads(text))]
                        break
                    except json.JSONDecodeError:
                        pass
                raise TmazeError(f"{path}:{lineno}: not valid JSON: {e.msg}") from None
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
                out[f"{key}.{sub}"] = json.dumps(v) if isinstance(v, (list, dict)) else v
        elif isinstance(value, list):
            out[key] = json.dumps(value)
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
    from tmaze.io import atomic_write

    atomic_write(path, dumps_csv(records))
