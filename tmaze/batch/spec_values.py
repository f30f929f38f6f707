"""The checks of a sweep spec's values, shared by plain specs (tmaze.batch.spec) and specs naming a
built-in experiment (tmaze.batch.builtin): every problem is a TmazeError "SPEC: key: problem"."""

import math
import os

from tmaze.core.errors import TmazeError, did_you_mean
from tmaze.core.limits import MAX_RUNS

MAX_JOBS = MAX_RUNS
"""More jobs than this in one spec is a typo (repeats = 10**9), not a sweep (tmaze.core.limits)."""


def fail(path, key, problem):
    raise TmazeError(f"{path}: {key}: {problem}")


def check_unknown(path, table: dict, known, prefix: str) -> None:
    for key in table:
        if key not in known:
            name = f"{prefix}{key}"
            fail(path, name, f"unknown key{did_you_mean(key, known)} (known: {', '.join(known)})")


def is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def config_axes(path, table) -> list[tuple[str, list]]:
    """[config] as (key, values) pairs in the spec's order; a scalar is a one-value list. Keys and
    values are checked by tmaze.core.config, the one source of the knobs (the CLI flags use it
    too)."""
    from tmaze.core.config import PRESETS, check_value, config_fields

    if not isinstance(table, dict):
        fail(path, "config", "must be a table of LearnConfig fields")
    check_unknown(path, table, ("preset", *config_fields()), "config.")
    axes = []
    for key, raw in table.items():
        if key == "seed":
            fail(path, "config.seed", "learner seeds come from the top-level repeats or seeds")
        values = raw if isinstance(raw, list) else [raw]
        if not values:
            fail(path, f"config.{key}", "an empty list crosses nothing: give at least one value")
        for i, value in enumerate(values):
            if key == "preset":
                if not isinstance(value, str) or value not in PRESETS:
                    fail(
                        path,
                        "config.preset",
                        f"unknown preset {value!r} (choose from "
                        f"{', '.join(PRESETS)}){did_you_mean(str(value), PRESETS)}",
                    )
                continue
            try:
                values[i] = check_value(key, value)
            except TmazeError as e:
                fail(path, f"config.{key}", str(e))
        if len(set(values)) != len(values):
            fail(path, f"config.{key}", "lists a value twice")
        axes.append((key, values))
    return axes


def resolve(base_dir: str, name: str) -> str:
    return name if os.path.isabs(name) else os.path.join(base_dir, name)


def _range_length(text: str) -> int:
    """How many sizes `A:B[:STEP]` names, without listing them (0 when it is not such a text)."""
    parts = text.split(":")
    try:
        a, b, step = int(parts[0]), int(parts[1]), int(parts[2]) if len(parts) == 3 else 1
    except (ValueError, IndexError):
        return 0
    return (b - a) // step + 1 if step > 0 and b >= a else 0


def size_list(path, key, raw) -> list[int]:
    from tmaze.core.maze import DEFAULT_MAX_CELLS

    if isinstance(raw, str):
        from tmaze.core.sizes import parse_sizes

        if _range_length(raw) > MAX_JOBS:
            fail(path, key, f"{raw!r} names more than {MAX_JOBS} sizes")
        try:
            sizes = parse_sizes(raw)
        except TmazeError as e:
            fail(path, key, str(e))
    elif is_int(raw):
        sizes = [raw]
    elif isinstance(raw, list) and raw and all(is_int(s) for s in raw):
        sizes = list(raw)
    else:
        fail(path, key, f'must be a range text like "10:55:5" or a list of sizes, not {raw!r}')
    for s in sizes:
        if s < 5:
            fail(path, key, f"mazes are at least 5x5, not {s}")
        if s * s > DEFAULT_MAX_CELLS:
            fail(path, key, f"{s}x{s} is more than {DEFAULT_MAX_CELLS} cells")
    return sizes


def output_path(path, base_dir, spec, output) -> str:
    """The results file: -o, else the spec's `output` (relative to the spec), else SPEC.jsonl. Its
    folder must exist: a typo in a path must not create folders."""
    if output is None:
        out = spec.get("output")
        if out is None:
            output = os.path.splitext(path)[0] + ".jsonl"
        elif not isinstance(out, str) or not out:
            fail(path, "output", f"must be a file name, not {out!r}")
        else:
            output = resolve(base_dir, os.path.expanduser(out))
    output = os.fspath(output)
    folder = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(folder):
        raise TmazeError(f"{output}: its folder {folder} does not exist")
    if os.path.isdir(output):
        raise TmazeError(f"{output}: is a folder, not a results file")
    return output


def timeout_seconds(path, spec) -> float:
    value = spec.get("timeout_s", 0)
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not (math.isfinite(value) and value >= 0)
    ):
        fail(path, "timeout_s", f"must be a number of seconds >= 0 (0 = none), not {value!r}")
    return float(value)


def host_list(path, spec) -> tuple:
    """`hosts = ["lab1", "alice@lab2:2222"]`: where `tmaze batch` runs the sweep over SSH."""
    from tmaze.batch.hosts import parse_hosts

    if "hosts" not in spec:
        return ()
    value = spec["hosts"]
    if not isinstance(value, list) or not value or not all(isinstance(h, str) for h in value):
        fail(path, "hosts", f"must be a non-empty list of host names, not {value!r}")
    return tuple(parse_hosts(value, where=f"{path}: hosts"))
