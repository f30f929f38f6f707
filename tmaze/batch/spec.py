"""Sweep specs: parse and validate a spec (TOML or JSON), expand it into jobs.

A spec names mazes (files, globs, generated sizes), a learning config in which a list means "cross
these values", repeats (learner seeds) and an optional per-job wall-clock limit (or it names a
built-in experiment: `experiment = "heuristics"`, tmaze.batch.builtin):

    name = "heuristics"           # groups the records in `tmaze report` (default: the file's stem)
    output = "results.jsonl"      # relative to the spec's folder; -o overrides it
    hosts = ["lab1", "lab2"]      # run it there over SSH (as --hosts; the command line wins)
    repeats = 3                   # learner seeds 0, 1, 2 (or seeds = [4, 7])
    timeout_s = 600               # a job still running after this many seconds fails
    [mazes]
    files = ["mazes/maze21.txt", "mazes/more/*.txt"]
    generate = { sizes = "10:55:5", kind = "paper" }   # maze seed 0 for each size unless seed = ..
    [config]                      # LearnConfig fields, and preset
    preset = "table1"
    heuristic = ["default", "deadend"]

Jobs = mazes x the cross product of the config lists x seeds. A job's `job_id` hashes the maze
digest (its grid, start and goal, not its file name) and the resolved LearnConfig, learner seed
included, so the same spec always names the same jobs, on any host. Nothing the host decides is in
it: `agents = 0` becomes tmaze.core.config.AUTO_AGENTS here (as everywhere), and `threads` (how
many cores run a job, chosen by the executor unless the spec sets it) is left out of the id.

Seeds: the spec's seeds become LearnConfig.seed. A generated maze's seed is the generate table's
`seed` (default 0; a list gives several mazes per size), the same for every config and repeat, so
every config is compared on the same mazes and repeats vary only the learner.

Refused before anything runs, naming the key: unknown keys, wrong types, a maze whose goal a fixed
start cannot reach (as `tmaze train` refuses it), an output folder that does not exist, more than
MAX_JOBS jobs.
"""

import functools
import glob
import itertools
import json
import math
import os
import re
import sys

from tmaze.batch.jobs import Job, Spec, job_id
from tmaze.batch.spec_values import (
    MAX_JOBS,
    check_unknown,
    config_axes,
    fail,
    host_list,
    is_int,
    output_path,
    resolve,
    size_list,
    timeout_seconds,
)
from tmaze.core.config import INT_RANGES
from tmaze.core.errors import TmazeError
from tmaze.core.io import read_regular
from tmaze.core.limits import MAX_RUNS, MAX_SPEC_BYTES
from tmaze.records.record import MAX_DEPTH, too_deep

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

SPEC_KEYS = (
    "name",
    "output",
    "repeats",
    "seeds",
    "timeout_s",
    "hosts",
    "mazes",
    "config",
    "experiment",
)
MAZES_KEYS = ("files", "generate")
GENERATE_KEYS = ("sizes", "kind", "seed", "braid")
GENERATE_KINDS = ("perfect", "paper")


def _json_object(path, pairs) -> dict:
    """A JSON object of a spec: a key given twice is refused, as TOML refuses it (json.loads alone
    would keep the last value without a word)."""
    out = {}
    for key, value in pairs:
        if key in out:
            raise TmazeError(f"{path}: key {key!r} given twice in one object")
        out[key] = value
    return out


_DIGITS = re.compile(r"[0-9][0-9_]*")


def _long_integer(path, text, error) -> TmazeError:
    """The error for an integer of more digits than int() reads (sys.get_int_max_str_digits):
    the parsers raise a bare ValueError, without a position, so the line is the first such run
    of digits."""
    limit = sys.get_int_max_str_digits()
    run = next((m for m in _DIGITS.finditer(text) if len(m.group().replace("_", "")) > limit), None)
    if run is None:
        return TmazeError(f"{path}: {error}")
    line = text.count("\n", 0, run.start()) + 1
    digits = len(run.group().replace("_", ""))
    return TmazeError(f"{path}:{line}: a number of {digits} digits (integers have at most {limit})")


def read_spec_file(path) -> dict:
    """The spec's data: TOML, or JSON when the name ends in .json, after a UTF-8 byte-order mark if
    there is one (as in maze files). Syntax errors name FILE:LINE; a key given twice in a JSON
    object, an integer too long to read and nesting deeper than MAX_DEPTH are refused (the last as
    in results files)."""
    path = os.fspath(path)
    data = read_regular(path, MAX_SPEC_BYTES, "sweep spec")  # no FIFO, device or folder
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise TmazeError(f"{path}: not UTF-8 text") from None
    is_json = path.endswith(".json")
    if is_json:
        parse = functools.partial(
            json.loads, object_pairs_hook=functools.partial(_json_object, path)
        )
    else:
        parse = tomllib.loads
    deep = f"{path}: nested deeper than {MAX_DEPTH} levels"
    try:
        spec = parse(text)
    except json.JSONDecodeError as e:
        raise TmazeError(f"{path}:{e.lineno}: not valid JSON: {e.msg}") from None
    except tomllib.TOMLDecodeError as e:
        # tomllib puts the position in the message: "... (at line 3, column 9)".
        message = str(e)
        line = getattr(e, "lineno", None)
        if line is None and "(at line " in message:
            line = message.rsplit("(at line ", 1)[1].split(",")[0].rstrip(")")
            message = message.rsplit(" (at line ", 1)[0]
        where = f"{path}:{line}" if line else path
        raise TmazeError(f"{where}: not valid TOML: {message}") from None
    except RecursionError:
        raise TmazeError(deep) from None
    except TmazeError:  # a key given twice (_json_object)
        raise
    except ValueError as e:  # int() refused a number's digits (the parsers' one other ValueError)
        raise _long_integer(path, text, e) from None
    if is_json and not isinstance(spec, dict):
        raise TmazeError(f"{path}:1: a spec is a JSON object, not {type(spec).__name__}")
    if too_deep(spec):
        raise TmazeError(deep)
    return spec


def load_spec(path, output=None) -> Spec:
    """Read and validate a spec, load or generate its mazes and expand its jobs.

    Every problem raises TmazeError "SPEC: key: problem" before anything runs."""
    path = os.fspath(path)
    return parse_spec(read_spec_file(path), path, output=output)


def _seeds(path, spec: dict) -> list[int]:
    if "seeds" in spec and "repeats" in spec:
        fail(path, "seeds", "give repeats or seeds, not both")
    if "seeds" in spec:
        seeds = spec["seeds"]
        if not isinstance(seeds, list) or not seeds:
            fail(path, "seeds", "must be a non-empty list of integers >= 0")
        lo, hi = INT_RANGES["seed"]  # checked here so the error names `seeds`, not config
        for s in seeds:
            if not is_int(s) or not lo <= s <= hi:
                fail(path, "seeds", f"must be integers in {lo}..{hi}, not {s!r}")
        if len(set(seeds)) != len(seeds):
            fail(path, "seeds", "lists a seed twice")
        return list(seeds)
    repeats = spec.get("repeats", 1)
    if not is_int(repeats) or repeats < 1:
        fail(path, "repeats", f"must be an integer >= 1, not {repeats!r}")
    if repeats > MAX_JOBS:
        fail(path, "repeats", f"{repeats} repeats is more than {MAX_JOBS} jobs")
    return list(range(repeats))


def _configs(path, table, seeds) -> list[tuple[dict, object]]:
    """Every (varied values, LearnConfig) of the cross product, seeds last; errors name the key."""
    from tmaze.core.config import make_config, resolve_agents

    axes = config_axes(path, table or {})
    # Each value alone first, so an error names the one key that is wrong.
    presets = dict(axes).get("preset", [None])
    for key, values in axes:
        if key == "preset":
            continue
        for value in values:
            for preset in presets:
                try:
                    make_config(preset, **{key: value})
                except TmazeError as e:
                    fail(path, f"config.{key}", f"{value!r}: {e}")
    count = math.prod(len(v) for _, v in axes) * len(seeds)
    if count > MAX_JOBS:
        fail(path, "config", f"crosses {count} configs x seeds, more than {MAX_JOBS} jobs")
    out = []
    names = [k for k, _ in axes]
    for combo in itertools.product(*(v for _, v in axes)):
        values = dict(zip(names, combo, strict=True))
        preset = values.get("preset")
        overrides = {k: v for k, v in values.items() if k != "preset"}
        varied = {k: v for (k, vs), v in zip(axes, combo, strict=True) if len(vs) > 1}
        for seed in seeds:
            try:
                config = make_config(preset, **overrides, seed=seed)
            except TmazeError as e:
                together = ", ".join(f"{k}={v!r}" for k, v in values.items())
                fail(path, "config", f"{e} (with {together})")
            config = resolve_agents(config)  # agents 0 in the job's identity: AUTO_AGENTS
            out.append((varied, config))
    return out


def _file_mazes(path, base_dir, files) -> list[tuple[object, dict]]:
    from tmaze.core.maze import load
    from tmaze.records.record import maze_info

    if isinstance(files, str):
        files = [files]
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        fail(path, "mazes.files", "must be a list of file names or globs")
    out = []
    for pattern in files:
        full = resolve(base_dir, os.path.expanduser(pattern))
        if glob.has_magic(pattern):
            found = (p for p in glob.iglob(full, recursive=True) if os.path.isfile(p))
            matches = sorted(itertools.islice(found, MAX_RUNS + 1))
            if len(matches) > MAX_RUNS:
                fail(path, "mazes.files", f"{pattern!r} matches more than {MAX_RUNS} files")
        else:  # a FIFO, a folder or a dangling link named here: load() says which
            matches = [full] if os.path.lexists(full) else []
        if not matches:
            fail(path, "mazes.files", f"{pattern!r} names no file (looked in {base_dir or '.'})")
        for name in matches:
            maze = load(name)  # MazeError names the file and line
            shown = name if os.path.isabs(pattern) else os.path.relpath(name, base_dir or ".")
            out.append((maze, maze_info(maze, path=shown)))
    return out


def _generated_mazes(path, generate) -> list[tuple[object, dict]]:
    from tmaze.core.generate import generate as make_maze
    from tmaze.records.record import maze_info

    tables = generate if isinstance(generate, list) else [generate]
    out = []
    for i, table in enumerate(tables):
        key = "mazes.generate" if not isinstance(generate, list) else f"mazes.generate[{i}]"
        if not isinstance(table, dict):
            fail(path, key, "must be a table with sizes (and kind, seed, braid)")
        check_unknown(path, table, GENERATE_KEYS, key + ".")
        if "sizes" not in table:
            fail(path, key + ".sizes", 'missing (e.g. sizes = "10:55:5" or [21, 41])')
        sizes = size_list(path, key + ".sizes", table["sizes"])
        kind = table.get("kind", "perfect")
        if kind not in GENERATE_KINDS:
            fail(path, key + ".kind", f"must be one of {', '.join(GENERATE_KINDS)}, not {kind!r}")
        seeds = table.get("seed", 0)
        seeds = seeds if isinstance(seeds, list) else [seeds]
        lo, hi = INT_RANGES["seed"]  # the generator's seeds are the learner's
        if not seeds or not all(is_int(s) and lo <= s <= hi for s in seeds):
            fail(
                path,
                key + ".seed",
                f"must be an integer in {lo}..{hi} or a list of them, not {seeds!r}",
            )
        braid = table.get("braid", 0.0)
        if isinstance(braid, bool) or not isinstance(braid, (int, float)) or not 0 <= braid <= 1:
            fail(path, key + ".braid", f"must be a number in 0..1, not {braid!r}")
        for size in sizes:
            for seed in seeds:
                maze = make_maze(size, size, kind=kind, seed=seed, braid=float(braid))
                generator = kind if not braid else f"{kind} braid={float(braid):g}"
                out.append((maze, maze_info(maze, generator=generator, seed=seed)))
    return out


def _mazes(path, base_dir, spec) -> list[tuple[object, dict]]:
    table = spec.get("mazes")
    if not isinstance(table, dict) or not table:
        fail(path, "mazes", "missing: give [mazes] with files = [...] and/or generate = {...}")
    check_unknown(path, table, MAZES_KEYS, "mazes.")
    mazes = []
    if "files" in table:
        mazes += _file_mazes(path, base_dir, table["files"])
    if "generate" in table:
        mazes += _generated_mazes(path, table["generate"])
    if not mazes:
        fail(path, "mazes", "names no maze")
    return mazes


def _require_reachable(path, maze, meta) -> None:
    """As `tmaze train` refuses it: from a fixed start that cannot reach the goal nothing is
    learned, so the whole sweep is refused before it runs rather than recording empty jobs."""
    from tmaze.core.metrics import shortest_path_length

    if shortest_path_length(maze) is None:
        where = meta.get("path") or f"{meta.get('generator')} {maze.height}x{maze.width}"
        fail(
            path,
            "mazes",
            f"{where}: the start {tuple(maze.start)} cannot reach the goal "
            f"{tuple(maze.goal)} (a fixed start would learn nothing)",
        )


def parse_spec(spec: dict, path="<spec>", output=None) -> Spec:
    """Validate spec data (as read from a file at `path`) and expand it into jobs."""
    path = os.fspath(path)
    base_dir = os.path.dirname(path)
    if not isinstance(spec, dict):
        raise TmazeError(f"{path}: a spec is a table of keys")
    if "experiment" in spec:  # a built-in experiment's runs (tmaze.batch.builtin)
        from tmaze.batch.builtin import parse_experiment_spec

        return parse_experiment_spec(spec, path, output=output)
    check_unknown(path, spec, SPEC_KEYS, "")
    output = output_path(path, base_dir, spec, output)
    name = spec.get("name", os.path.splitext(os.path.basename(path))[0] or "batch")
    if not isinstance(name, str) or not name:
        fail(path, "name", f"must be a non-empty string, not {name!r}")
    seeds = _seeds(path, spec)
    timeout_s = timeout_seconds(path, spec)
    configs = _configs(path, spec.get("config", {}), seeds)
    mazes = _mazes(path, base_dir, spec)
    if len(mazes) * len(configs) > MAX_JOBS:
        fail(
            path,
            "mazes",
            f"{len(mazes)} mazes x {len(configs)} configs is more than {MAX_JOBS} jobs",
        )
    fixed = any(config.start == "fixed" for _, config in configs)
    jobs, seen = [], set()
    for maze, meta in mazes:
        if fixed:
            _require_reachable(path, maze, meta)
        for varied, config in configs:
            jid = job_id(meta["digest"], config)
            if jid in seen:  # the same maze listed twice (a file and a glob): one job
                continue
            seen.add(jid)
            jobs.append(
                Job(
                    jid,
                    maze,
                    meta,
                    config,
                    repeat=seeds.index(config.seed),
                    varied=varied,
                    experiment=name,
                    timeout_s=timeout_s,
                )
            )
    return Spec(path=path, output=output, jobs=jobs, hosts=host_list(path, spec))
