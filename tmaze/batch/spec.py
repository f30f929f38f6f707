"""Sweep specs: parse and validate a spec (TOML or JSON), expand it into jobs.

A spec names mazes (files, globs, generated sizes), a learning config in which a list means "cross
these values", repeats (learner seeds) and an optional per-job wall-clock limit:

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

import glob
import itertools
import json
import math
import os

from tmaze.batch.jobs import Job, Spec, job_id
from tmaze.core.errors import TmazeError, did_you_mean
from tmaze.core.io import read_regular
from tmaze.core.limits import MAX_RUNS, MAX_SPEC_BYTES

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

SPEC_KEYS = ("name", "output", "repeats", "seeds", "timeout_s", "hosts", "mazes", "config")
MAZES_KEYS = ("files", "generate")
GENERATE_KEYS = ("sizes", "kind", "seed", "braid")
GENERATE_KINDS = ("perfect", "paper")

MAX_JOBS = MAX_RUNS
"""More jobs than this in one spec is a typo (repeats = 10**9), not a sweep (tmaze.core.limits)."""


def read_spec_file(path) -> dict:
    """The spec's data: TOML, or JSON when the name ends in .json. Syntax errors name FILE:LINE."""
    path = os.fspath(path)
    data = read_regular(path, MAX_SPEC_BYTES, "sweep spec")  # no FIFO, device or folder
    if path.endswith(".json"):
        try:
            spec = json.loads(data.decode("utf-8"))
        except UnicodeDecodeError:
            raise TmazeError(f"{path}: not UTF-8 text") from None
        except json.JSONDecodeError as e:
            raise TmazeError(f"{path}:{e.lineno}: not valid JSON: {e.msg}") from None
        if not isinstance(spec, dict):
            raise TmazeError(f"{path}:1: a spec is a JSON object, not {type(spec).__name__}")
        return spec
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise TmazeError(f"{path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        # tomllib puts the position in the message: "... (at line 3, column 9)".
        message = str(e)
        line = getattr(e, "lineno", None)
        if line is None and "(at line " in message:
            line = message.rsplit("(at line ", 1)[1].split(",")[0].rstrip(")")
            message = message.rsplit(" (at line ", 1)[0]
        where = f"{path}:{line}" if line else path
        raise TmazeError(f"{where}: not valid TOML: {message}") from None


def load_spec(path, output=None) -> Spec:
    """Read and validate a spec, load or generate its mazes and expand its jobs.

    Every problem raises TmazeError "SPEC: key: problem" before anything runs."""
    path = os.fspath(path)
    return parse_spec(read_spec_file(path), path, output=output)


def _fail(path, key, problem):
    raise TmazeError(f"{path}: {key}: {problem}")


def _check_unknown(path, table: dict, known, prefix: str) -> None:
    for key in table:
        if key not in known:
            name = f"{prefix}{key}"
            _fail(path, name, f"unknown key{did_you_mean(key, known)} (known: {', '.join(known)})")


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _seeds(path, spec: dict) -> list[int]:
    if "seeds" in spec and "repeats" in spec:
        _fail(path, "seeds", "give repeats or seeds, not both")
    if "seeds" in spec:
        seeds = spec["seeds"]
        if not isinstance(seeds, list) or not seeds:
            _fail(path, "seeds", "must be a non-empty list of integers >= 0")
        for s in seeds:
            if not _is_int(s) or s < 0:
                _fail(path, "seeds", f"must be integers >= 0, not {s!r}")
        if len(set(seeds)) != len(seeds):
            _fail(path, "seeds", "lists a seed twice")
        return list(seeds)
    repeats = spec.get("repeats", 1)
    if not _is_int(repeats) or repeats < 1:
        _fail(path, "repeats", f"must be an integer >= 1, not {repeats!r}")
    if repeats > MAX_JOBS:
        _fail(path, "repeats", f"{repeats} repeats is more than {MAX_JOBS} jobs")
    return list(range(repeats))


def _config_axes(path, table) -> list[tuple[str, list]]:
    """[config] as (key, values) pairs in the spec's order; a scalar is a one-value list. Keys and
    values are checked by tmaze.core.config, the one source of the knobs (the CLI flags use it
    too)."""
    from tmaze.core.config import PRESETS, check_value, config_fields

    if not isinstance(table, dict):
        _fail(path, "config", "must be a table of LearnConfig fields")
    _check_unknown(path, table, ("preset", *config_fields()), "config.")
    axes = []
    for key, raw in table.items():
        if key == "seed":
            _fail(path, "config.seed", "learner seeds come from the top-level repeats or seeds")
        values = raw if isinstance(raw, list) else [raw]
        if not values:
            _fail(path, f"config.{key}", "an empty list crosses nothing: give at least one value")
        for i, value in enumerate(values):
            if key == "preset":
                if not isinstance(value, str) or value not in PRESETS:
                    _fail(
                        path,
                        "config.preset",
                        f"unknown preset {value!r} (choose from "
                        f"{', '.join(PRESETS)}){did_you_mean(str(value), PRESETS)}",
                    )
                continue
            try:
                values[i] = check_value(key, value)
            except TmazeError as e:
                _fail(path, f"config.{key}", str(e))
        if len(set(values)) != len(values):
            _fail(path, f"config.{key}", "lists a value twice")
        axes.append((key, values))
    return axes


def _configs(path, table, seeds) -> list[tuple[dict, object]]:
    """Every (varied values, LearnConfig) of the cross product, seeds last; errors name the key."""
    from tmaze.core.config import make_config, resolve_agents

    axes = _config_axes(path, table or {})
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
                    _fail(path, f"config.{key}", f"{value!r}: {e}")
    count = math.prod(len(v) for _, v in axes) * len(seeds)
    if count > MAX_JOBS:
        _fail(path, "config", f"crosses {count} configs x seeds, more than {MAX_JOBS} jobs")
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
                _fail(path, "config", f"{e} (with {together})")
            config = resolve_agents(config)  # agents 0 in the job's identity: AUTO_AGENTS
            out.append((varied, config))
    return out


def _resolve(base_dir: str, name: str) -> str:
    return name if os.path.isabs(name) else os.path.join(base_dir, name)


def _file_mazes(path, base_dir, files) -> list[tuple[object, dict]]:
    from tmaze.core.maze import load
    from tmaze.records.record import maze_info

    if isinstance(files, str):
        files = [files]
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        _fail(path, "mazes.files", "must be a list of file names or globs")
    out = []
    for pattern in files:
        full = _resolve(base_dir, os.path.expanduser(pattern))
        if glob.has_magic(pattern):
            found = (p for p in glob.iglob(full, recursive=True) if os.path.isfile(p))
            matches = sorted(itertools.islice(found, MAX_RUNS + 1))
            if len(matches) > MAX_RUNS:
                _fail(path, "mazes.files", f"{pattern!r} matches more than {MAX_RUNS} files")
        else:  # a FIFO, a folder or a dangling link named here: load() says which
            matches = [full] if os.path.lexists(full) else []
        if not matches:
            _fail(path, "mazes.files", f"{pattern!r} names no file (looked in {base_dir or '.'})")
        for name in matches:
            maze = load(name)  # MazeError names the file and line
            shown = name if os.path.isabs(pattern) else os.path.relpath(name, base_dir or ".")
            out.append((maze, maze_info(maze, path=shown)))
    return out


def _range_length(text: str) -> int:
    """How many sizes `A:B[:STEP]` names, without listing them (0 when it is not such a text)."""
    parts = text.split(":")
    try:
        a, b, step = int(parts[0]), int(parts[1]), int(parts[2]) if len(parts) == 3 else 1
    except (ValueError, IndexError):
        return 0
    return (b - a) // step + 1 if step > 0 and b >= a else 0


def _sizes(path, key, raw) -> list[int]:
    from tmaze.core.maze import DEFAULT_MAX_CELLS

    if isinstance(raw, str):
        from tmaze.core.sizes import parse_sizes

        if _range_length(raw) > MAX_JOBS:
            _fail(path, key, f"{raw!r} names more than {MAX_JOBS} sizes")
        try:
            sizes = parse_sizes(raw)
        except TmazeError as e:
            _fail(path, key, str(e))
    elif _is_int(raw):
        sizes = [raw]
    elif isinstance(raw, list) and raw and all(_is_int(s) for s in raw):
        sizes = list(raw)
    else:
        _fail(path, key, f'must be a range text like "10:55:5" or a list of sizes, not {raw!r}')
    for s in sizes:
        if s < 5:
            _fail(path, key, f"mazes are at least 5x5, not {s}")
        if s * s > DEFAULT_MAX_CELLS:
            _fail(path, key, f"{s}x{s} is more than {DEFAULT_MAX_CELLS} cells")
    return sizes


def _generated_mazes(path, generate) -> list[tuple[object, dict]]:
    from tmaze.core.generate import generate as make_maze
    from tmaze.records.record import maze_info

    tables = generate if isinstance(generate, list) else [generate]
    out = []
    for i, table in enumerate(tables):
        key = "mazes.generate" if not isinstance(generate, list) else f"mazes.generate[{i}]"
        if not isinstance(table, dict):
            _fail(path, key, "must be a table with sizes (and kind, seed, braid)")
        _check_unknown(path, table, GENERATE_KEYS, key + ".")
        if "sizes" not in table:
            _fail(path, key + ".sizes", 'missing (e.g. sizes = "10:55:5" or [21, 41])')
        sizes = _sizes(path, key + ".sizes", table["sizes"])
        kind = table.get("kind", "perfect")
        if kind not in GENERATE_KINDS:
            _fail(path, key + ".kind", f"must be one of {', '.join(GENERATE_KINDS)}, not {kind!r}")
        seeds = table.get("seed", 0)
        seeds = seeds if isinstance(seeds, list) else [seeds]
        if not seeds or not all(_is_int(s) and s >= 0 for s in seeds):
            _fail(path, key + ".seed", f"must be an integer >= 0 or a list of them, not {seeds!r}")
        braid = table.get("braid", 0.0)
        if isinstance(braid, bool) or not isinstance(braid, (int, float)) or not 0 <= braid <= 1:
            _fail(path, key + ".braid", f"must be a number in 0..1, not {braid!r}")
        for size in sizes:
            for seed in seeds:
                maze = make_maze(size, size, kind=kind, seed=seed, braid=float(braid))
                generator = kind if not braid else f"{kind} braid={float(braid):g}"
                out.append((maze, maze_info(maze, generator=generator, seed=seed)))
    return out


def _output(path, base_dir, spec, output) -> str:
    """The results file: -o, else the spec's `output` (relative to the spec), else SPEC.jsonl. Its
    folder must exist: a typo in a path must not create folders."""
    if output is None:
        out = spec.get("output")
        if out is None:
            output = os.path.splitext(path)[0] + ".jsonl"
        elif not isinstance(out, str) or not out:
            _fail(path, "output", f"must be a file name, not {out!r}")
        else:
            output = _resolve(base_dir, os.path.expanduser(out))
    output = os.fspath(output)
    folder = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(folder):
        raise TmazeError(f"{output}: its folder {folder} does not exist")
    if os.path.isdir(output):
        raise TmazeError(f"{output}: is a folder, not a results file")
    return output


def _timeout(path, spec) -> float:
    value = spec.get("timeout_s", 0)
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not (math.isfinite(value) and value >= 0)
    ):
        _fail(path, "timeout_s", f"must be a number of seconds >= 0 (0 = none), not {value!r}")
    return float(value)


def _mazes(path, base_dir, spec) -> list[tuple[object, dict]]:
    table = spec.get("mazes")
    if not isinstance(table, dict) or not table:
        _fail(path, "mazes", "missing: give [mazes] with files = [...] and/or generate = {...}")
    _check_unknown(path, table, MAZES_KEYS, "mazes.")
    mazes = []
    if "files" in table:
        mazes += _file_mazes(path, base_dir, table["files"])
    if "generate" in table:
        mazes += _generated_mazes(path, table["generate"])
    if not mazes:
        _fail(path, "mazes", "names no maze")
    return mazes


def _require_reachable(path, maze, meta) -> None:
    """As `tmaze train` refuses it: from a fixed start that cannot reach the goal nothing is
    learned, so the whole sweep is refused before it runs rather than recording empty jobs."""
    from tmaze.core.metrics import shortest_path_length

    if shortest_path_length(maze) is None:
        where = meta.get("path") or f"{meta.get('generator')} {maze.height}x{maze.width}"
        _fail(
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
    _check_unknown(path, spec, SPEC_KEYS, "")
    output = _output(path, base_dir, spec, output)
    name = spec.get("name", os.path.splitext(os.path.basename(path))[0] or "batch")
    if not isinstance(name, str) or not name:
        _fail(path, "name", f"must be a non-empty string, not {name!r}")
    seeds = _seeds(path, spec)
    timeout_s = _timeout(path, spec)
    configs = _configs(path, spec.get("config", {}), seeds)
    mazes = _mazes(path, base_dir, spec)
    if len(mazes) * len(configs) > MAX_JOBS:
        _fail(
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
    return Spec(path=path, output=output, jobs=jobs, hosts=_hosts(path, spec))


def _hosts(path, spec) -> tuple:
    """`hosts = ["lab1", "alice@lab2:2222"]`: where `tmaze batch` runs the sweep over SSH."""
    from tmaze.batch.hosts import parse_hosts

    if "hosts" not in spec:
        return ()
    value = spec["hosts"]
    if not isinstance(value, list) or not value or not all(isinstance(h, str) for h in value):
        _fail(path, "hosts", f"must be a non-empty list of host names, not {value!r}")
    return tuple(parse_hosts(value, where=f"{path}: hosts"))
