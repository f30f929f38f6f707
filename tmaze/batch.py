"""Sweeps run unattended: a spec (TOML or JSON) -> jobs -> one JSON record per job in a JSONL file.

A spec names mazes (files, globs, generated sizes), a learning config in which a list means "cross
these values", and repeats (learner seeds):

    name = "heuristics"           # groups the records in `tmaze report` (default: the file's stem)
    output = "results.jsonl"      # relative to the spec's folder; -o overrides it
    repeats = 3                   # learner seeds 0, 1, 2 (or seeds = [4, 7])
    [mazes]
    files = ["mazes/maze21.txt", "mazes/more/*.txt"]
    generate = { sizes = "10:55:5", kind = "paper" }   # maze seed 0 for each size unless seed = ..
    [config]                      # LearnConfig fields, and preset
    preset = "table1"
    heuristic = ["default", "deadend"]

Jobs = mazes x the cross product of the config lists x seeds. A job's `job_id` hashes the maze
digest (its grid, start and goal, not its file name) and the full resolved LearnConfig, learner seed
included, so the same spec always names the same jobs. The thread count an executor picks is not
part of it.

Seeds: the spec's seeds become LearnConfig.seed. A generated maze's seed is the generate table's
`seed` (default 0; a list gives several mazes per size), the same for every config and repeat, so
every config is compared on the same mazes and repeats vary only the learner.

Results: `ResultsFile` appends one line per finished job (flush + fsync), so a crash loses at most
the running jobs. On opening it drops a torn last line (rewriting the file atomically) and reports
the job_ids already recorded: those are skipped. A failed job is a line {"job_id", "status":
"failed", "error", ...}; the sweep goes on.

Executors, all driven by `run_sweep`: serial in this process; a local pool of `workers` processes
(spawned, each with its own Taichi, threads split among them); a Dask distributed cluster (imported
lazily; jobs travel as plain payloads: maze grid, start, goal and a config dict, never engine
objects). The submitting process alone writes the results file. SIGINT, SIGTERM and SIGHUP stop the
sweep: the running jobs are abandoned (nothing half-done is written) and what finished stays
recorded.
"""

import contextlib
import glob
import hashlib
import itertools
import json
import os
import signal
import sys
import threading
import time
import traceback
from dataclasses import asdict, dataclass, field, fields

from tmaze.errors import TmazeError

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

SPEC_KEYS = ("name", "output", "repeats", "seeds", "mazes", "config")
MAZES_KEYS = ("files", "generate")
GENERATE_KEYS = ("sizes", "kind", "seed", "braid")
GENERATE_KINDS = ("perfect", "paper")

CHUNK_S = 0.25
"""Wall seconds per learning chunk: how long a stop request may wait for the running chunk."""

SIGNAL_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}
SIGNAL_HUP = getattr(signal, "SIGHUP", signal.SIGTERM)
SIGNAL_EXIT[SIGNAL_HUP] = 128 + SIGNAL_HUP


class Abandoned(Exception):
    """A job stopped before its end because the sweep was asked to stop; nothing is recorded."""


# --------------------------------------------------------------------------------------------------
# Spec: parsing and validation


@dataclass(frozen=True)
class Job:
    """One learning run of a sweep: a maze, a resolved config (learner seed included)."""

    job_id: str
    maze: object
    """A tmaze.maze.Maze."""
    maze_meta: dict
    """record.maze_info(...) of the maze: source, path or generator and seed, size, digest."""
    config: object
    """A tmaze.learn.LearnConfig, as the spec resolves it (threads 0 unless the spec sets them)."""
    repeat: int
    varied: dict = field(default_factory=dict)
    """The crossed config values of this job (for listings and records)."""
    experiment: str = "batch"
    """The spec's name: groups the records in `tmaze report`'s tables."""

    @property
    def variant(self) -> str:
        """Table column of `tmaze report`: the crossed values (the heuristic when none is)."""
        if not self.varied:
            return self.config.heuristic
        return "/".join(str(v) for v in self.varied.values())

    @property
    def row(self) -> str:
        """Table row: the size of a generated maze, the file name of a file."""
        path = self.maze_meta.get("path")
        return os.path.basename(path) if path else str(self.maze.height)

    def describe(self) -> str:
        parts = [f"{k}={v}" for k, v in self.varied.items()]
        return " ".join([self.maze_meta.get("path") or self.maze.source, *parts,
                         f"seed={self.config.seed}"])

    def payload(self, threads: int | None = None) -> dict:
        """What a worker needs, as plain data (numpy array, dicts): no engine objects."""
        config = asdict(self.config)
        if threads is not None and not config["threads"]:
            config["threads"] = int(threads)
        return {
            "job_id": self.job_id,
            "grid": self.maze.grid,
            "start": tuple(self.maze.start),
            "goal": tuple(self.maze.goal),
            "source": self.maze.source,
            "maze_meta": self.maze_meta,
            "config": config,
            "extra": {"job_id": self.job_id, "experiment": self.experiment,
                      "variant": self.variant, "row": self.row, "size": self.maze.height,
                      "repeat": self.repeat, "varied": dict(self.varied)},
        }


@dataclass(frozen=True)
class Spec:
    path: str
    output: str
    """Results file (the spec's `output` relative to the spec's folder, else SPEC with .jsonl)."""
    jobs: list


def job_id(maze_digest: str, config) -> str:
    """A stable name for (maze, config): 16 hex digits of a SHA-256 over canonical JSON."""
    text = json.dumps({"maze": maze_digest, "config": asdict(config)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def read_spec_file(path) -> dict:
    """The spec's data: TOML, or JSON when the name ends in .json. Syntax errors name FILE:LINE."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise TmazeError(f"{path}: cannot read: {e.strerror or e}") from None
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
            _fail(path, name, f"unknown key (known: {', '.join(known)})")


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
    return list(range(repeats))


def _config_axes(path, table) -> list[tuple[str, list]]:
    """[config] as (key, values) pairs in the spec's order; a scalar is a one-value list."""
    from tmaze.learn import PRESETS, LearnConfig

    if not isinstance(table, dict):
        _fail(path, "config", "must be a table of LearnConfig fields")
    types = {f.name: f.type for f in fields(LearnConfig)}
    known = ("preset", *types)
    _check_unknown(path, table, known, "config.")
    axes = []
    for key, raw in table.items():
        if key == "seed":
            _fail(path, "config.seed", "learner seeds come from the top-level repeats or seeds")
        values = raw if isinstance(raw, list) else [raw]
        if not values:
            _fail(path, f"config.{key}", "an empty list crosses nothing: give at least one value")
        kind = str if key == "preset" else types[key]
        kind = {"int": int, "float": float, "str": str}.get(kind, kind)
        for i, value in enumerate(values):
            if kind is float and _is_int(value):
                values[i] = value = float(value)
            ok = _is_int(value) if kind is int else isinstance(value, kind)
            if not ok:
                _fail(path, f"config.{key}", f"must be {kind.__name__}, not {value!r}")
            if key == "preset" and value not in PRESETS:
                _fail(path, "config.preset", f"unknown preset {value!r} (choose from "
                                             f"{', '.join(PRESETS)})")
        if len(set(values)) != len(values):
            _fail(path, f"config.{key}", "lists a value twice")
        axes.append((key, values))
    return axes


def _configs(path, table, seeds) -> list[tuple[dict, object]]:
    """Every (varied values, LearnConfig) of the cross product, seeds last; errors name the key."""
    from tmaze.learn import make_config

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
            out.append((varied, config))
    return out


def _resolve(base_dir: str, name: str) -> str:
    return name if os.path.isabs(name) else os.path.join(base_dir, name)


def _file_mazes(path, base_dir, files) -> list[tuple[object, dict]]:
    from tmaze.maze import load
    from tmaze.record import maze_info

    if isinstance(files, str):
        files = [files]
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        _fail(path, "mazes.files", "must be a list of file names or globs")
    out = []
    for pattern in files:
        full = _resolve(base_dir, os.path.expanduser(pattern))
        if glob.has_magic(pattern):
            matches = sorted(p for p in glob.glob(full, recursive=True) if os.path.isfile(p))
        else:
            matches = [full] if os.path.isfile(full) else []
        if not matches:
            _fail(path, "mazes.files", f"{pattern!r} names no file (looked in {base_dir or '.'})")
        for name in matches:
            maze = load(name)  # MazeError names the file and line
            shown = name if os.path.isabs(pattern) else os.path.relpath(name, base_dir or ".")
            out.append((maze, maze_info(maze, path=shown)))
    return out


def _sizes(path, key, raw) -> list[int]:
    if isinstance(raw, str):
        from tmaze.bench import parse_sizes

        try:
            sizes = parse_sizes(raw)
        except TmazeError as e:
            _fail(path, key, str(e))
    elif _is_int(raw):
        sizes = [raw]
    elif isinstance(raw, list) and raw and all(_is_int(s) for s in raw):
        sizes = list(raw)
    else:
        _fail(path, key, f"must be a range text like \"10:55:5\" or a list of sizes, not {raw!r}")
    for s in sizes:
        if s < 5:
            _fail(path, key, f"mazes are at least 5x5, not {s}")
    return sizes


def _generated_mazes(path, generate) -> list[tuple[object, dict]]:
    from tmaze.generate import generate as make_maze
    from tmaze.record import maze_info

    tables = generate if isinstance(generate, list) else [generate]
    out = []
    for i, table in enumerate(tables):
        key = "mazes.generate" if not isinstance(generate, list) else f"mazes.generate[{i}]"
        if not isinstance(table, dict):
            _fail(path, key, "must be a table with sizes (and kind, seed, braid)")
        _check_unknown(path, table, GENERATE_KEYS, key + ".")
        if "sizes" not in table:
            _fail(path, key + ".sizes", "missing (e.g. sizes = \"10:55:5\" or [21, 41])")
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


def parse_spec(spec: dict, path="<spec>", output=None) -> Spec:
    """Validate spec data (as read from a file at `path`) and expand it into jobs."""
    path = os.fspath(path)
    base_dir = os.path.dirname(path)
    if not isinstance(spec, dict):
        raise TmazeError(f"{path}: a spec is a table of keys")
    _check_unknown(path, spec, SPEC_KEYS, "")
    if output is None:
        out = spec.get("output")
        if out is None:
            output = os.path.splitext(path)[0] + ".jsonl"
        elif not isinstance(out, str) or not out:
            _fail(path, "output", f"must be a file name, not {out!r}")
        else:
            output = _resolve(base_dir, os.path.expanduser(out))
    name = spec.get("name", os.path.splitext(os.path.basename(path))[0] or "batch")
    if not isinstance(name, str) or not name:
        _fail(path, "name", f"must be a non-empty string, not {name!r}")
    seeds = _seeds(path, spec)
    configs = _configs(path, spec.get("config", {}), seeds)

    mazes_table = spec.get("mazes")
    if not isinstance(mazes_table, dict) or not mazes_table:
        _fail(path, "mazes", "missing: give [mazes] with files = [...] and/or generate = {...}")
    _check_unknown(path, mazes_table, MAZES_KEYS, "mazes.")
    mazes = []
    if "files" in mazes_table:
        mazes += _file_mazes(path, base_dir, mazes_table["files"])
    if "generate" in mazes_table:
        mazes += _generated_mazes(path, mazes_table["generate"])
    if not mazes:
        _fail(path, "mazes", "names no maze")

    jobs, seen = [], set()
    for maze, meta in mazes:
        for varied, config in configs:
            jid = job_id(meta["digest"], config)
            if jid in seen:  # the same maze listed twice (a file and a glob): one job
                continue
            seen.add(jid)
            jobs.append(Job(jid, maze, meta, config, repeat=seeds.index(config.seed),
                            varied=varied, experiment=name))
    return Spec(path=path, output=output, jobs=jobs)


# --------------------------------------------------------------------------------------------------
# Running one job (in this process, a pool worker or a Dask worker)


def failed_record(payload: dict, error: BaseException | str, tb: str | None = None) -> dict:
    """The line a failed job leaves: job_id, status "failed", error, and what the job was."""
    from tmaze import __version__
    from tmaze.record import SCHEMA, machine_info

    if isinstance(error, BaseException):
        tb = tb or "".join(traceback.format_exception(type(error), error, error.__traceback__))
        error = f"{type(error).__name__}: {error}"
    record = {"schema": SCHEMA, "tmaze_version": __version__, "job_id": payload["job_id"],
              "status": "failed", "error": str(error), "config": payload["config"],
              "seed": payload["config"].get("seed"), "maze": payload["maze_meta"],
              "machine": machine_info(), "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    record.update({k: v for k, v in payload["extra"].items() if k not in record})
    if tb:
        record["traceback"] = tb
    return record


def run_payload(payload: dict, should_stop=None) -> dict:
    """Learn one job; the record (status "ok"), or a failed record when anything goes wrong.

    `should_stop()` is polled between chunks: when true the learner is cancelled and Abandoned
    raised, so no record of a half-done job exists."""
    import numpy as np

    from tmaze.learn import Learner, make_config
    from tmaze.maze import from_grid
    from tmaze.record import make_record

    try:
        maze = from_grid(np.asarray(payload["grid"], dtype=np.uint8), payload["start"],
                         payload["goal"], source=payload["source"])
        config = make_config(**payload["config"])
        learner = Learner(maze, config)
        for _ in learner.run(chunk_s=CHUNK_S):
            if should_stop is not None and should_stop():
                learner.cancel()
                raise Abandoned(payload["job_id"])
        return make_record(maze, learner.result(), maze_meta=payload["maze_meta"],
                           **payload["extra"], status="ok")
    except Abandoned:
        raise
    except Exception as e:
        return failed_record(payload, e)


def _call(run_job, payload, should_stop):
    """run_job(payload, should_stop) with any escaping exception turned into a failed record."""
    try:
        return run_job(payload, should_stop)
    except Abandoned:
        raise
    except Exception as e:
        return failed_record(payload, e)


# --------------------------------------------------------------------------------------------------
# The results file


def _parse_line(raw: bytes):
    try:
        record = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None
    return record if isinstance(record, dict) else None


def _read_lines(path, require_job_id: bool = True) -> tuple[list, list, list, bool]:
    """(line numbers, raw lines, records) of a JSONL results file without its torn tail, and
    whether there was one. Missing file: nothing."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        return [], [], [], False
    except OSError as e:
        raise TmazeError(f"{path}: cannot read: {e.strerror or e}") from None
    lines = data.split(b"\n")
    complete, tail = lines[:-1], lines[-1]  # tail: bytes after the last newline
    torn = bool(tail.strip())
    while complete and not complete[-1].strip(b"\0 \t\r"):
        torn |= b"\0" in complete.pop()  # zero-filled blocks after a power loss
    if complete and _parse_line(complete[-1]) is None:
        complete.pop()
        torn = True
    numbers, keep, records = [], [], []
    for lineno, raw in enumerate(complete, 1):
        if not raw.strip():
            continue
        record = _parse_line(raw)
        if record is None:
            raise TmazeError(f"{path}:{lineno}: not a JSON record (the file is not a tmaze batch "
                             "results file, or was edited)")
        if require_job_id and not isinstance(record.get("job_id"), str):
            raise TmazeError(f"{path}:{lineno}: not a batch record (no job_id)")
        numbers.append(lineno)
        keep.append(raw)
        records.append(record)
    return numbers, keep, records, torn


def read_results(path, repair: bool = False) -> tuple[list[dict], bool]:
    """Records of a results file, and whether its last line was torn (a crash mid-write).

    A torn last line (no newline at the end, or not JSON, e.g. zeros after a power loss) is dropped;
    with `repair` the file is rewritten atomically without it. A bad line elsewhere, or a line
    without job_id, raises TmazeError "FILE:LINE: problem"."""
    from tmaze.io import atomic_write

    _, keep, records, torn = _read_lines(path)
    if repair and torn:
        atomic_write(path, b"".join(r + b"\n" for r in keep))
    return records, torn


def read_report(paths) -> tuple[list[dict], list[dict], list[str]]:
    """(finished records, failed records, notes) of results files for `tmaze report`: JSONL of
    `tmaze batch` (a torn last line is skipped, not repaired) or the JSON / JSONL of `tmaze bench
    --json`. Finished records are validated against the schema: "FILE:LINE: problem"."""
    from tmaze.record import RecordError, read_records, validate_record

    ok, failed, notes = [], [], []
    for path in paths:
        path = os.fspath(path)
        try:
            with open(path, "rb") as f:
                head = f.read(4096).lstrip()
        except OSError as e:
            raise TmazeError(f"{path}: cannot read: {e.strerror or e}") from None
        if head.startswith(b"["):  # a JSON array (tmaze bench --json out.json)
            items = list(enumerate(read_records(path, validate=False), 1))
        else:
            numbers, _, records, torn = _read_lines(path, require_job_id=False)
            items = list(zip(numbers, records, strict=True))
            if torn:
                notes.append(f"{path}: skipped a torn last line (a job cut off mid-write)")
        for lineno, record in items:
            if record.get("status") == "failed":
                failed.append(record)
                continue
            try:
                validate_record(record)
            except RecordError as e:
                raise TmazeError(f"{path}:{lineno}: {e}") from None
            ok.append(record)
    return ok, failed, notes


def list_jobs(spec: Spec, records=()) -> list[str]:
    """`--dry-run` lines, tab-separated: job_id, state (todo, done, failed), maze, the crossed
    config values, seed."""
    state = {}
    for r in records:
        state[r["job_id"]] = "failed" if r.get("status") == "failed" else "done"
    out = []
    for job in spec.jobs:
        varied = " ".join(f"{k}={v}" for k, v in job.varied.items()) or "-"
        maze = job.maze_meta.get("path") or job.maze.source
        out.append("\t".join([job.job_id, state.get(job.job_id, "todo"), maze, varied,
                              f"seed={job.config.seed}"]))
    return out


class ResultsFile:
    """The JSONL results of a sweep, opened for appending by one writer (an exclusive lock).

    `open()` repairs a torn tail and returns the records already there; `append(record)` writes one
    line, flushed and fsynced before it returns."""

    def __init__(self, path):
        self.path = os.fspath(path)
        self._file = None
        self._lock = None
        self.torn = False
        """Whether open() dropped a torn last line."""

    def open(self, drop_failed_ids=()) -> list[dict]:
        """Lock, repair, and read. Records whose job_id is in `drop_failed_ids` and that failed are
        removed from the file (atomically), so those jobs run again."""
        from tmaze.io import atomic_write

        folder = os.path.dirname(os.path.abspath(self.path))
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as e:
            raise TmazeError(f"{self.path}: cannot create its folder: {e.strerror or e}") from None
        self._take_lock()
        records, self.torn = read_results(self.path, repair=True)
        drop = set(drop_failed_ids)
        if drop and any(r.get("status") == "failed" and r["job_id"] in drop for r in records):
            records = [r for r in records
                       if not (r.get("status") == "failed" and r["job_id"] in drop)]
            atomic_write(self.path, "".join(json.dumps(r, sort_keys=True) + "\n" for r in records))
        existed = os.path.exists(self.path)
        try:
            self._file = open(self.path, "ab")
        except OSError as e:
            raise TmazeError(f"{self.path}: cannot write: {e.strerror or e}") from None
        if not existed:
            _fsync_dir(folder)  # make the new file's name itself durable
        return records

    def _take_lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock, single writer is the user's business
            return
        folder, name = os.path.split(os.path.abspath(self.path))
        lock_path = os.path.join(folder, f".{name}.lock")
        try:
            self._lock = open(lock_path, "a")
        except OSError as e:
            raise TmazeError(f"{lock_path}: cannot create lock file: {e.strerror or e}") from None
        try:
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            self._lock = None
            raise TmazeError(f"{self.path}: another tmaze batch is writing it "
                             f"(lock held on {lock_path})") from None

    def append(self, record: dict) -> None:
        # One write of one whole line: a crash can only tear the last line, which open() drops.
        self._file.write((json.dumps(record, sort_keys=True) + "\n").encode("utf-8"))
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        if self._lock is not None:
            self._lock.close()  # releases the flock
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _fsync_dir(folder: str) -> None:
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


# --------------------------------------------------------------------------------------------------
# Stopping on signals


class Stop:
    """Set by SIGINT / SIGTERM / SIGHUP (or by hand); executors poll it between chunks."""

    def __init__(self):
        self.signum = None
        self._event = threading.Event()

    def set(self, signum=None) -> None:
        if self.signum is None:
            self.signum = signum
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()

    @property
    def exit_status(self) -> int | None:
        return SIGNAL_EXIT.get(self.signum, 128 + self.signum) if self.signum else None

    @contextlib.contextmanager
    def on_signals(self):
        """Route the stop signals to this flag while inside (main thread only; else a no-op)."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        old = {}

        def handler(signum, frame):
            self.set(signum)

        for sig in SIGNAL_EXIT:
            old[sig] = signal.signal(sig, handler)
        try:
            yield self
        finally:
            for sig, h in old.items():
                signal.signal(sig, h)


# --------------------------------------------------------------------------------------------------
# Executors: each yields (job, record) as jobs finish, and returns early once stop is set.


def cpu_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def threads_per_worker(workers: int, cores: int | None = None) -> int:
    """Taichi threads for each of `workers` processes sharing this machine."""
    return max(1, (cores or cpu_count()) // max(1, workers))


def run_serial(jobs, stop: Stop, run_job=run_payload):
    """In this process, one job after the other; a stop abandons the running job."""
    for job in jobs:
        if stop.is_set():
            return
        try:
            record = _call(run_job, job.payload(), stop.is_set)
        except Abandoned:
            return
        yield job, record


# Pool workers: set up by _pool_init in each spawned process.
_WORKER_STOP = None


def _pool_init(stop_event, parent_pid: int) -> None:
    global _WORKER_STOP
    _WORKER_STOP = stop_event
    # The parent owns stopping: a Ctrl-C or hang-up sent to the whole process group must not kill a
    # worker mid-job (the parent sets stop_event and collects what finished).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_IGN)

    def watch_parent():
        # If the parent was killed (SIGKILL, OOM), nobody will read our result: do not linger.
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch_parent, daemon=True).start()


def _pool_job(run_job, payload):
    try:
        return _call(run_job, payload, _WORKER_STOP.is_set)
    except Abandoned:
        return None  # the parent asked to stop; it discards this


def run_pool(jobs, stop: Stop, workers: int, run_job=run_payload, threads: int | None = None):
    """`workers` spawned processes (each its own Taichi), one job each at a time.

    `run_job` must be importable by name (a module-level function). Threads per job default to
    cores // workers. A worker that dies fails the jobs it and its siblings were running, and the
    pool is started again for the rest."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")  # never fork a process that may hold Taichi state
    threads = threads or threads_per_worker(workers)
    todo = list(jobs)
    todo.reverse()
    while todo and not stop.is_set():
        broken = False
        stop_event = ctx.Event()  # tells the workers to abandon their jobs
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_pool_init,
                                 initargs=(stop_event, os.getpid())) as pool:
            running = {}
            try:
                while (todo and not broken) or running:
                    # Submit only what can run now, so a stop or a crash leaves nothing queued.
                    while todo and len(running) < workers and not stop.is_set() and not broken:
                        try:
                            future = pool.submit(_pool_job, run_job, todo[-1].payload(threads))
                        except BrokenProcessPool:  # broke since the last wait: the job never ran
                            broken = True
                            break
                        running[future] = todo.pop()
                    if stop.is_set():
                        return
                    done, _ = wait(running, timeout=0.2, return_when=FIRST_COMPLETED)
                    for future in done:
                        job = running.pop(future)
                        try:
                            record = future.result()
                        except BrokenProcessPool as e:
                            broken = True
                            record = failed_record(job.payload(threads),
                                                   f"a worker process died: {e}")
                        except Exception as e:  # e.g. an unpicklable result
                            record = failed_record(job.payload(threads), e)
                        if record is not None:
                            yield job, record
            finally:
                # Leaving early (a stop, or the caller closed us): the running jobs return within a
                # chunk, with nothing recorded, and the pool's shutdown waits for that.
                stop_event.set()
        if broken:
            with contextlib.suppress(OSError):
                print("tmaze batch: a worker process died; starting the pool again",
                      file=sys.stderr)


_PROCESS_LOCK = threading.Lock()


def _dask_job(run_job, payload):
    """On a Dask worker: one learner at a time per process (one Taichi runtime per process), with
    as many Taichi threads as the worker's own --nthreads, unless the config sets threads."""
    with _PROCESS_LOCK:
        if not payload["config"]["threads"]:
            try:
                from distributed import get_worker

                worker = get_worker()
                nthreads = getattr(getattr(worker, "state", None), "nthreads", None)
                payload["config"]["threads"] = int(nthreads or worker.nthreads or 1)
            except Exception:  # not on a worker (tests): keep "all cores"
                pass
        return _call(run_job, payload, None)


def run_dask(jobs, stop: Stop, scheduler: str, run_job=run_payload, connect_timeout_s=10.0):
    """Jobs on a Dask distributed cluster; results come back here and are written here.

    In flight: one job per connected worker process (at least one), so a stop leaves little to
    cancel. A stop cancels what was sent; a job already running on a worker finishes there and its
    result is dropped."""
    try:
        from distributed import Client
    except ImportError:
        raise TmazeError("--scheduler needs Dask: pip install 'tmaze[cluster]'") from None
    try:
        client = Client(scheduler, timeout=connect_timeout_s, set_as_default=False)
    except (OSError, TimeoutError) as e:
        raise TmazeError(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None
    todo = list(jobs)
    todo.reverse()
    running = {}
    try:
        while todo or running:
            if stop.is_set():
                return
            capacity = max(1, len(client.scheduler_info().get("workers", {})))
            while todo and len(running) < capacity:
                job = todo.pop()
                running[client.submit(_dask_job, run_job, job.payload(), pure=False)] = job
            done = [f for f in running if f.done()]
            if not done:
                time.sleep(0.1)
                continue
            for future in done:
                job = running.pop(future)
                try:
                    record = future.result()
                except Exception as e:  # KilledWorker, a lost connection, ...
                    record = failed_record(job.payload(), e)
                yield job, record
    finally:
        if running:
            with contextlib.suppress(Exception):
                client.cancel(list(running))
        with contextlib.suppress(Exception):
            client.close(timeout=5)


# --------------------------------------------------------------------------------------------------
# The sweep


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class Reporter:
    """Progress on stderr: one plain line per finished job in a log, a redrawn bar on a terminal.

    When the stream breaks (the SSH session that read it is gone: EPIPE), the reporter goes silent,
    points the stream's descriptor at /dev/null and calls `on_broken()`: run_sweep then stops as
    on SIGHUP."""

    def __init__(self, total: int, stream=None, tty: bool | None = None, quiet: bool = False):
        self.total = total
        self.quiet = quiet
        self.done = 0
        self.failed = 0
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.t0 = time.monotonic()
        self.broken = False
        self.on_broken = None

    def _write(self, text: str) -> None:
        if self.broken:
            return
        try:
            self.stream.write(text)
            self.stream.flush()
        except OSError:
            self.broken = True
            with contextlib.suppress(Exception):
                os.dup2(os.open(os.devnull, os.O_WRONLY), self.stream.fileno())
            if self.on_broken is not None:
                self.on_broken()

    def line(self, text: str, always: bool = False) -> None:
        if self.quiet and not always:
            return
        self._write(("\r\033[K" if self.tty else "") + f"tmaze batch: {text}\n" + self._bar())

    def _timing(self) -> str:
        elapsed = time.monotonic() - self.t0
        text = f"elapsed {_clock(elapsed)}"
        if 0 < self.done < self.total:
            text += f", about {_clock(elapsed / self.done * (self.total - self.done))} left"
        return text

    def _bar(self) -> str:
        if self.quiet or not self.tty or not self.total:
            return ""
        width = 30
        filled = width * self.done // self.total
        failed = f", {self.failed} failed" if self.failed else ""
        return (f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total}{failed}  "
                f"{self._timing()}")

    def job_done(self, job: Job, record: dict) -> None:
        self.done += 1
        ok = record.get("status") != "failed"
        self.failed += not ok
        if ok:
            what = (f"ok {record.get('learning_time_s', 0):.2f} s, "
                    f"{'solved' if record.get('solved') else 'not solved'}")
        else:
            what = f"FAILED: {record.get('error')}"
        if self.tty or self.quiet:
            if not ok:  # on a terminal, only failures get a line of their own
                self.line(f"{job.job_id} {job.describe()}: {what}", always=True)
            elif not self.quiet:
                self._write("\r\033[K" + self._bar())
        else:
            self.line(f"job {self.done} of {self.total} {job.job_id} {job.describe()}: {what} "
                      f"| {self._timing()}")

    def start(self, total: int) -> None:
        self.total = total
        self.t0 = time.monotonic()

    def finish(self) -> None:
        if self.tty and not self.quiet:
            self._write("\n")


@dataclass
class Summary:
    total: int
    """Jobs of the spec."""
    skipped: int
    """Already recorded before this run."""
    ran: int = 0
    failed: int = 0
    """Jobs of the spec recorded as failed (this run or before)."""
    signum: int | None = None

    @property
    def exit_status(self) -> int:
        if self.signum:
            return SIGNAL_EXIT.get(self.signum, 128 + self.signum)
        return 1 if self.failed else 0


def pending_jobs(jobs, records) -> list:
    recorded = {r["job_id"] for r in records}
    return [j for j in jobs if j.job_id not in recorded]


def run_sweep(spec: Spec, workers: int = 1, scheduler: str | None = None, retry_failed=False,
              run_job=None, stop: Stop | None = None, reporter=None) -> Summary:
    """Run the spec's jobs not yet in its results file, appending each record as it finishes.

    `run_job(payload, should_stop) -> record` defaults to run_payload (a module-level function:
    pool and Dask workers import it by name)."""
    run_job = run_job or run_payload
    stop = stop or Stop()
    ids = {j.job_id for j in spec.jobs}
    with ResultsFile(spec.output) as results, stop.on_signals():
        records = results.open(drop_failed_ids=ids if retry_failed else ())
        todo = pending_jobs(spec.jobs, records)
        foreign = sum(r["job_id"] not in ids for r in records)
        where = (f"Dask at {scheduler}" if scheduler else
                 f"{workers} worker processes, {threads_per_worker(workers)} threads each"
                 if workers > 1 else "in this process")
        summary = Summary(total=len(spec.jobs), skipped=len(spec.jobs) - len(todo))
        summary.failed = sum(r.get("status") == "failed" and r["job_id"] in ids for r in records)
        reporter = reporter or Reporter(len(todo))
        reporter.start(len(todo))
        if getattr(reporter, "on_broken", False) is None:  # a dropped SSH session is a hang-up
            reporter.on_broken = lambda: stop.set(SIGNAL_HUP)
        reporter.line(f"{len(spec.jobs)} jobs, {summary.skipped} already in {spec.output}, "
                      f"{len(todo)} to run ({where})")
        if results.torn:
            reporter.line(f"{spec.output}: dropped a torn last line (a job cut off mid-write)")
        if foreign:
            reporter.line(f"note: {spec.output} also holds {foreign} records of jobs not in "
                          "this spec")
        if scheduler:
            stream = run_dask(todo, stop, scheduler, run_job=run_job)
        elif workers > 1:
            stream = run_pool(todo, stop, workers, run_job=run_job)
        else:
            stream = run_serial(todo, stop, run_job=run_job)
        try:
            for job, record in stream:
                results.append(record)
                summary.ran += 1
                summary.failed += record.get("status") == "failed"
                reporter.job_done(job, record)
        finally:
            stream.close()
            reporter.finish()
        summary.signum = stop.signum
    return summary
