"""Built-in specs: the experiments of tmaze.experiments.paper (the paper's Figures 3 and 4, and
scale) as the jobs `tmaze batch` runs.

`make_jobs` is the one way a planned run becomes a job: `tmaze bench` runs them to memory
(tmaze.batch.experiment_runs), and a spec file that names an experiment runs the same jobs
through `tmaze batch` (resumable, sharded, on --hosts) into the same records:

    experiment = "heuristics"     # heuristics (Figure 3), init (Figure 4), scale, or all
    sizes = "10:55"               # default: the paper's sizes for the experiment
    repeats = 5                   # a maze per size and repeat (same_maze = true: one per size)
    seed = 0                      # each maze's and learner's seed derives from (seed, size, repeat)
    kind = "paper"                # the mazes' generator (default: the experiment's)
    maze_folder = "mazes"         # learn the files of this folder instead (rows = files)
    output = "fig3.jsonl"         # as in any spec, and timeout_s, hosts
    [config]                      # LearnConfig values on top of the experiment's, one value each
    agents = 1

`tmaze bench ... --print-spec` writes the spec of its own options. What an experiment varies
(its variants) stays its own, as in `tmaze bench`.
"""

import json
import os

from tmaze.batch.jobs import Job, Spec, job_id
from tmaze.batch.spec_values import (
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
from tmaze.core.config import resolve_agents
from tmaze.core.errors import TmazeError
from tmaze.core.generate import KINDS
from tmaze.experiments import paper
from tmaze.experiments.maze_prep import make_maze, maze_meta

EXPERIMENT_KEYS = (
    "experiment",
    "sizes",
    "repeats",
    "seed",
    "kind",
    "same_maze",
    "maze_folder",
    "output",
    "timeout_s",
    "hosts",
    "config",
)


def spec_labels(spec) -> dict:
    """The fields an experiment's record has beside the run's own."""
    return dict(
        experiment=spec.experiment,
        variant=spec.variant,
        row=spec.row,
        size=spec.size,
        repeat=spec.repeat,
    )


def make_jobs(specs, mazes, timeout_s: float = 0.0) -> list[Job]:
    """The batch job of each planned run (tmaze.experiments.paper.RunSpec), in plan order;
    `mazes[spec.maze_key()]` starts with (maze, meta). `agents = 0` becomes AUTO_AGENTS in the
    job's identity, as in every spec."""
    jobs = []
    for spec in specs:
        maze, meta = mazes[spec.maze_key()][:2]
        config = resolve_agents(spec.config)
        jid = job_id(meta["digest"], config)
        jobs.append(
            Job(
                jid,
                maze,
                meta,
                config,
                repeat=spec.repeat,
                varied={"variant": spec.variant, "size": spec.row},
                experiment=spec.experiment,
                timeout_s=timeout_s,
                labels=dict(spec_labels(spec), impl="tmaze", job_id=jid, status="ok"),
            )
        )
    return jobs


def parse_experiment_spec(data: dict, path: str, output=None) -> Spec:
    """A spec that names a built-in experiment (see the module docstring) as its jobs; every
    problem raises TmazeError "SPEC: key: problem" before anything runs."""
    check_unknown(path, data, EXPERIMENT_KEYS, "")
    base_dir = os.path.dirname(path)
    output = output_path(path, base_dir, data, output)
    args = _plan_args(path, base_dir, data)
    try:
        specs = paper.plan(**args)
    except TmazeError as e:  # a value the experiment's preset refuses, too many runs
        raise TmazeError(f"{path}: {e}") from None
    mazes = {}
    for spec in specs:
        if spec.maze_key() not in mazes:
            maze = make_maze(spec)  # a user's bad file: MazeError names it and its line
            mazes[spec.maze_key()] = (maze, maze_meta(spec, maze))
    jobs = make_jobs(specs, mazes, timeout_s=timeout_seconds(path, data))
    seen = {}
    for job in jobs:  # a results file holds one record per job
        if job.job_id in seen:
            fail(path, "config", f"{_run_name(seen[job.job_id])} and {_run_name(job)} are one job")
        seen[job.job_id] = job
    return Spec(path=path, output=output, jobs=jobs, hosts=host_list(path, data))


def _run_name(job) -> str:
    labels = job.record_labels()
    return f"{labels['experiment']}/{labels['variant']} at {labels['row']} repeat {job.repeat}"


def _plan_args(path: str, base_dir: str, data: dict) -> dict:
    """tmaze.experiments.paper.plan's arguments, each key checked."""
    name = data["experiment"]
    choices = (*paper.EXPERIMENTS, "all")
    if not isinstance(name, str) or name not in choices:
        fail(path, "experiment", f"must be one of {', '.join(choices)}, not {name!r}")
    args = dict(experiments=paper.PAPER_EXPERIMENTS if name == "all" else (name,))
    if "sizes" in data:
        args["sizes"] = size_list(path, "sizes", data["sizes"])
    for key, default in (("repeats", 5), ("seed", 0)):
        value = data.get(key, default)
        if not is_int(value) or value < (1 if key == "repeats" else 0):
            fail(path, key, f"must be an integer >= {1 if key == 'repeats' else 0}, not {value!r}")
        args[key] = value
    if "kind" in data:
        if data["kind"] not in KINDS:
            fail(path, "kind", f"must be one of {', '.join(KINDS)}, not {data['kind']!r}")
        args["kind"] = data["kind"]
    same = data.get("same_maze", False)
    if not isinstance(same, bool):
        fail(path, "same_maze", f"must be true or false, not {same!r}")
    args["same_maze"] = same
    if "maze_folder" in data:
        folder = data["maze_folder"]
        if not isinstance(folder, str) or not folder:
            fail(path, "maze_folder", f"must be a folder name, not {folder!r}")
        if "sizes" in data:
            fail(path, "maze_folder", "give sizes or maze_folder, not both (files have sizes)")
        args["mazes_dir"] = resolve(base_dir, os.path.expanduser(folder))
    overrides = {}
    for key, values in config_axes(path, data.get("config", {})):
        if len(values) != 1:
            fail(path, f"config.{key}", "an experiment takes one value (it varies its own)")
        overrides[key] = values[0]
    args["preset"] = overrides.pop("preset", None)
    args["overrides"] = overrides
    return args


def spec_text(experiment: str, **plan_args) -> str:
    """The spec (TOML) that names `experiment` with these of plan's arguments (sizes as given
    on the command line, a text or a list; overrides and preset into [config])."""
    lines = [
        "# tmaze bench's runs as a sweep spec: `tmaze batch FILE` runs the same jobs into the",
        "# same records (resumable, --shard, --hosts); `tmaze report` draws the same tables.",
        f"experiment = {_toml(experiment)}",
    ]
    keys = ("sizes", "repeats", "seed", "kind", "same_maze", "maze_folder")
    lines += [f"{k} = {_toml(plan_args[k])}" for k in keys if plan_args.get(k) is not None]
    config = dict(plan_args.get("overrides") or {})
    if plan_args.get("preset"):
        config = {"preset": plan_args["preset"], **config}
    config = {k: v for k, v in config.items() if v is not None and k != "seed"}
    if config:
        lines += ["", "[config]", *(f"{k} = {_toml(v)}" for k, v in config.items())]
    return "\n".join(lines) + "\n"


def _toml(value) -> str:
    """A TOML value: a JSON string is a TOML basic string; bools are lower case."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return json.dumps(value)
