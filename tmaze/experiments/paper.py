"""The paper's experiments as data, and the sweep that runs them: maze sizes, variants, repeats.

Two experiments (the paper's Tables I and II; docs/algorithm.md):

* `heuristics`: the paper's Figure 3. Fixed start, Table I, the four heuristics; time vs size.
* `init`: the paper's Figure 4. Fixed vs varied start, Table II; time and coverage % vs size.

A sweep is a list of RunSpecs (experiment, variant, size, repeat, seeds, config). Mazes are the
`paper` kind of tmaze.core.generate (what made the figures), square, with a seed derived from (base
seed, size, repeat), so every machine learns the same mazes; every variant of a (size, repeat)
learns the same maze with the same learning seed. All runs share one process: Taichi starts once and
the engine compiles once.

Results are records (tmaze.records.record); tmaze.records.report draws tables and plots from records
alone, so `tmaze report` redraws them from a file. `run_experiment` (and `figure3`, `figure4`,
`scale`) is the Python API: plan and sweep one experiment, return its records.
"""

import hashlib
import os
import time
from dataclasses import dataclass, field, replace

from tmaze.core import metrics
from tmaze.core.errors import Terminated, TmazeError
from tmaze.core.limits import MAX_RUNS
from tmaze.core.maze import load
from tmaze.core.progress import ProgressLine
from tmaze.experiments import numpy_reference as reference
from tmaze.experiments.maze_prep import make_maze as make_maze
from tmaze.experiments.maze_prep import maze_meta, prepare
from tmaze.experiments.sizes import check_sizes, integer
from tmaze.experiments.sizes import parse_sizes as parse_sizes  # (paper.parse_sizes, as before)
from tmaze.learning.learner import UNBOUNDED_EPISODES, Learner, make_config
from tmaze.learning.many_runs import PackedRuns, RunRequest, unpackable, warm_up
from tmaze.learning.training import drive
from tmaze.records import record as rec

# ------------------------------------------------------------------------------------------------
# The experiments


@dataclass(frozen=True)
class Variant:
    name: str
    overrides: dict
    marker: str
    """Plot character."""


@dataclass(frozen=True)
class Experiment:
    name: str
    title: str
    preset: str
    sizes: tuple
    """The sizes the paper's figure plots."""
    variants: tuple
    coverage: bool = False
    """Report coverage % (the figure plots it)."""
    kind: str = "paper"
    """Generator of its mazes (unless the user names one)."""
    base: dict = field(default_factory=dict)
    """LearnConfig values on top of the preset, below the user's overrides."""


PAPER_PROTOCOL = dict(agents=1)
"""What the paper's experiments set on top of BASE: one agent per run, as the paper's code (more
change what is measured: bench/README.md; `--agents N` is the many-agent variant)."""

EXPERIMENTS = {
    "heuristics": Experiment(
        name="heuristics",
        title="Figure 3: heuristics, fixed start, Table I",
        preset="table1",
        sizes=tuple(range(7, 78, 10)),
        variants=(
            Variant("default", dict(heuristic="default", start="fixed"), "D"),
            Variant("greedy", dict(heuristic="greedy", start="fixed"), "G"),
            Variant("deadend", dict(heuristic="deadend", start="fixed"), "X"),
            Variant("greedy-deadend", dict(heuristic="greedy-deadend", start="fixed"), "+"),
        ),
        base=PAPER_PROTOCOL,
    ),
    "init": Experiment(
        name="init",
        title="Figure 4: fixed vs varied start, Table II",
        preset="table2",
        sizes=tuple(range(10, 56, 5)),
        variants=(
            # the default heuristic unless --heuristic says otherwise (the paper does not name one)
            Variant("fixed", dict(start="fixed"), "F"),
            Variant("varied", dict(start="varied"), "V"),
        ),
        coverage=True,
        base=PAPER_PROTOCOL,
    ),
    # Not the paper: how far tabular learning scales (seconds to 100 % coverage of a perfect maze),
    # plain one-step updates vs trail replay. Not part of `all`: its big mazes take minutes.
    "scale": Experiment(
        name="scale",
        title="Scale: seconds to full coverage, perfect mazes, dead-end pruning",
        preset="table1",
        sizes=(101, 201, 401, 1001, 2001, 4001),
        variants=(
            Variant("plain", dict(replay="off"), "P"),
            Variant("replay", dict(replay="respawn"), "R"),
            # frontier starts (`--start frontier --replay --max-moves 1000`): bench/README.md
            Variant("frontier", dict(replay="respawn", start="frontier", max_moves=1000), "F"),
        ),
        coverage=True,
        kind="perfect",
        # `tmaze train big.txt --start varied --heuristic deadend --replay --until covered`:
        # Table I's epsilon schedule and max moves, tmaze's default agents, random ties
        base=dict(
            heuristic="deadend",
            start="varied",
            until="covered",
            episodes=UNBOUNDED_EPISODES,
            tie_break="random",
            time_limit_s=120.0,
        ),
    ),
}

PAPER_EXPERIMENTS = ("heuristics", "init")
"""What `--experiment all` runs."""

BASE = dict(tie_break="first")
"""What every experiment sets on top of its preset: first-index ties, as the paper's code."""


# ------------------------------------------------------------------------------------------------
# Sizes and seeds


def derive_seed(*parts) -> int:
    """A 31-bit seed from the parts (same on every machine and Python version)."""
    digest = hashlib.blake2b(":".join(map(str, parts)).encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") & 0x7FFFFFFF


def maze_seed(base: int, size: int, repeat: int) -> int:
    return derive_seed("tmaze-bench-maze", base, size, repeat)


def learn_seed(base: int, size: int, repeat: int) -> int:
    return derive_seed("tmaze-bench-learn", base, size, repeat)


# ------------------------------------------------------------------------------------------------
# Planning


@dataclass(frozen=True)
class RunSpec:
    experiment: str
    variant: str
    row: str
    """Table row: the size ("21"), or the file name with --mazes."""
    size: int
    repeat: int
    config: object = field(repr=False)
    maze_seed: int | None = None
    """Generator seed; None for a user's file."""
    path: str | None = None
    kind: str = "paper"

    def maze_key(self):
        return (self.path, self.kind, self.size, self.maze_seed)


def plan(
    experiments=PAPER_EXPERIMENTS,
    sizes=None,
    repeats=5,
    seed=0,
    overrides=None,
    mazes_dir=None,
    kind=None,
    preset=None,
    same_maze=False,
) -> list[RunSpec]:
    """Every run of a sweep, in the order they run: experiment, size, repeat, variant (so whole
    rows finish first and an interrupted sweep has complete rows). `preset` replaces each
    experiment's own (table1 / table2); `overrides` are LearnConfig values on top of it, except
    what a variant sets (the experiment varies that). `kind` replaces the experiments' generator;
    `same_maze` learns one maze per size `repeats` times (the paper's protocol) instead of a maze
    per size and repeat."""
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    overrides.pop("seed", None)  # the base seed is `seed`; each run's own seed is derived from it
    if not integer(repeats) or repeats < 1:
        raise TmazeError(f"repeats must be an integer >= 1, not {repeats!r}")
    if not integer(seed) or seed < 0:
        raise TmazeError(f"seed must be an integer >= 0, not {seed!r}")
    if isinstance(experiments, str):
        experiments = (experiments,)
    for name in experiments:
        if not isinstance(name, str) or name not in EXPERIMENTS:
            raise TmazeError(
                f"unknown experiment {name!r} (choose from {', '.join(EXPERIMENTS)}, all)"
            )
    if kind is not None and (not isinstance(kind, str) or kind not in ("paper", "perfect")):
        raise TmazeError(f"kind must be paper or perfect, not {kind!r}")
    sizes = check_sizes(sizes)
    # the count of runs before any is planned or any maze read: repeats = 10**9 is a typo
    rows = len(os.listdir(mazes_dir)) if mazes_dir is not None and os.path.isdir(mazes_dir) else 0
    runs = sum(
        len(EXPERIMENTS[n].variants) * repeats * (rows or len(sizes or EXPERIMENTS[n].sizes))
        for n in experiments
    )
    if runs > MAX_RUNS:
        raise TmazeError(
            f"{runs} runs (sizes x repeats x variants), more than {MAX_RUNS} (tmaze.core.limits."
            "MAX_RUNS): fewer sizes or repeats"
        )
    files = _maze_files(mazes_dir) if mazes_dir is not None else None
    specs = []
    for name in experiments:
        exp = EXPERIMENTS[name]
        if files is not None:
            rows = [(os.path.basename(p), h, p) for p, h in files]
        else:
            rows = [(str(s), s, None) for s in (sizes or exp.sizes)]
        for row, size, path in rows:
            for repeat in range(repeats):
                key = row if path else size
                for v in exp.variants:
                    values = dict(BASE)
                    values.update(exp.base)
                    values.update(overrides)
                    values.update(v.overrides)  # the variant is what the experiment varies
                    values["seed"] = learn_seed(seed, key, repeat)
                    config = make_config(preset or exp.preset, **values)
                    specs.append(
                        RunSpec(
                            experiment=name,
                            variant=v.name,
                            row=row,
                            size=size,
                            repeat=repeat,
                            config=config,
                            path=path,
                            kind=kind or exp.kind,
                            maze_seed=None
                            if path
                            else maze_seed(seed, size, 0 if same_maze else repeat),
                        )
                    )
    return specs


def _maze_files(folder) -> list[tuple[str, int]]:
    """(path, height) of every maze file in `folder`, read now so that a bad file stops the sweep
    before it starts."""
    if not os.path.isdir(folder):
        raise TmazeError(f"{folder}: not a folder of maze files")
    names = sorted(
        n
        for n in os.listdir(folder)
        if not n.startswith(".") and os.path.isfile(os.path.join(folder, n))
    )
    if not names:
        raise TmazeError(f"{folder}: no maze files in it")
    paths = [os.path.join(folder, n) for n in names]
    return [(p, load(p).height) for p in paths]


# ------------------------------------------------------------------------------------------------
# Running


def learn_tmaze(maze, config, on_progress=None):
    """One learning run through the engine; `on_progress(Progress)` after every chunk."""
    return drive(Learner(maze, config), on_progress)


def reference_record(spec: RunSpec, maze, meta, move_cap) -> dict:
    """The same run through the plain Python + numpy reference (one agent), capped at move_cap."""
    out = reference.learn(maze, spec.config, move_cap=move_cap)
    spl = metrics.shortest_path_length(maze)
    result = {k: v for k, v in out.items() if k not in ("q", "mask")}
    result.update(
        compile_time_s=0.0,
        shortest_path_length=spl,
        optimal=out["path_length"] is not None and out["path_length"] == spl,
        config=replace(spec.config, agents=1, threads=1),
        threads=1,
        stop_reason="capped" if out["capped"] else "done",
    )
    return rec.make_record(
        maze,
        result,
        maze_meta=meta,
        impl="numpy-reference",
        capped=bool(out["capped"]),
        **_spec_extra(spec),
    )


def _spec_extra(spec: RunSpec) -> dict:
    return dict(
        experiment=spec.experiment,
        variant=spec.variant,
        row=spec.row,
        size=spec.size,
        repeat=spec.repeat,
    )


@dataclass
class SweepResult:
    """The records of the finished runs, and whether a Ctrl-C cut the sweep short."""

    records: list
    interrupted: bool = False
    runs_planned: int = 0
    exit_status: int = 0
    """0, or what the signal that cut the sweep short asks for: 130 (Ctrl-C), 143 (SIGTERM),
    129 (SIGHUP)."""
    compile_time_s: float | None = None
    """A packed sweep's compilation, once (its records say 0)."""
    launch_time_s: float | None = None
    """A packed sweep's wall seconds in its learning launches (what is not is Python and
    Taichi's start)."""


def _work(spec: RunSpec) -> float:
    """A rough relative cost of a run, for the time-left estimate."""
    c = spec.config
    return (spec.size or 20) ** 2 * max(1, c.episodes) / (1.0 if c.greedy else 0.2)


class _SweepStatus:
    """The progress line of a sweep: which run, how far into it, the time left (from the work
    done so far)."""

    def __init__(self, specs, progress):
        self.specs = specs
        self.progress = progress
        self.total = sum(_work(s) for s in specs) or 1.0
        self.done = 0.0
        self.t0 = time.monotonic()

    def show(self, i, extra="", force=False):
        spec = self.specs[i]
        elapsed = time.monotonic() - self.t0
        left = ""
        if self.done > 0:
            left = f", ~{elapsed * (self.total - self.done) / self.done:.0f} s left"
        text = (
            f"run {i + 1}/{len(self.specs)}: {spec.experiment} {spec.variant} size {spec.row} "
            f"repeat {spec.repeat + 1}{extra} ({elapsed:.0f} s{left})"
        )
        self.progress.update(self.done / self.total, text, force=force)

    def on_progress(self, i):
        """The callback for run i's learner."""
        covered = self.specs[i].config.until == "covered"

        def report(p):
            if p.coverage_pct is not None and covered:
                self.show(i, f", coverage {p.coverage_pct:.1f} %")
            else:
                frac = p.episode / p.episodes_total if p.episodes_total else 0
                self.show(i, f", episode {p.episode} ({100 * frac:.0f} %)")

        return report


def sweep(specs, runner=None, progress=None, reference_cap=None) -> SweepResult:
    """Run every spec; returns the records of the finished runs. A Ctrl-C (KeyboardInterrupt) or
    the CLI's SIGTERM (Terminated) ends the sweep after dropping the run in flight: the result
    then has interrupted=True and the signal's exit status.

    `runner(maze, config, on_progress) -> Result` defaults to the packed engine (learn_tmaze
    when a spec needs the async one); `reference_cap` (moves) also runs each spec through the
    numpy reference, capped."""
    if runner is None and all(unpackable(s.config) is None for s in specs):
        return _sweep_packed(specs, progress, reference_cap)
    runner = runner or learn_tmaze
    progress = progress or ProgressLine("bench", quiet=True)
    status = _SweepStatus(specs, progress)
    records = []
    mazes = {}
    try:
        for i, spec in enumerate(specs):
            key = spec.maze_key()
            if key not in mazes:
                mazes.clear()  # specs come grouped by maze: keep one
                maze = make_maze(spec)
                mazes[key] = (maze, maze_meta(spec, maze))
            maze, meta = mazes[key]
            status.show(i, force=i == 0)
            result = runner(maze, spec.config, status.on_progress(i))
            extra = _spec_extra(spec)
            records.append(rec.make_record(maze, result, maze_meta=meta, impl="tmaze", **extra))
            if reference_cap is not None:
                status.show(i, ", numpy reference")
                records.append(reference_record(spec, maze, meta, reference_cap))
            status.done += _work(spec)
    except (KeyboardInterrupt, Terminated) as e:
        progress.close()
        return SweepResult(records, True, len(specs), getattr(e, "exit_status", 130))
    progress.close()
    return SweepResult(records, runs_planned=len(specs))


def _sweep_packed(specs, progress, reference_cap) -> SweepResult:
    """Every spec through one packed sweep (tmaze.learning.many_runs, on the specs' --threads): each
    run's result depends on its maze and config only; records come in plan order. With many mazes, a
    child process makes them (and their BFS) while this one starts Taichi and compiles."""
    status = _SweepStatus(specs, progress or ProgressLine("bench", quiet=True))
    threads = specs[0].config.threads if specs else 0
    firsts = list({s.maze_key(): s for s in specs}.values())  # a spec of each maze
    made = prepare(firsts)
    compile_s = warm_up(threads, {s.config.exact for s in specs})  # a Ctrl-C here ends it all
    mazes = {s.maze_key(): m for s, m in zip(firsts, made(), strict=True)}
    jobs = [RunRequest(mazes[s.maze_key()][0], s.config) for s in specs]
    packed = PackedRuns(jobs, threads, shortest={m[1]["digest"]: m[2] for m in mazes.values()})
    records, last, interrupted, code = {}, 0, False, 0
    try:
        for done in packed.run(ticks=True):
            if done is None:
                status.show(last, f" ended, {len(records)} runs finished")
                continue
            last, spec = done.index, specs[done.index]
            maze, meta, _ = mazes[spec.maze_key()]
            extra = _spec_extra(spec)
            records[last] = [
                rec.make_record(maze, done.result, maze_meta=meta, impl="tmaze", **extra)
            ]
            if reference_cap is not None:
                records[last].append(reference_record(spec, maze, meta, reference_cap))
            status.done += _work(spec)
    except (KeyboardInterrupt, Terminated) as e:  # the runs in flight dropped, the finished kept
        interrupted, code = True, getattr(e, "exit_status", 130)  # Terminated: 143, 129
    status.progress.close()
    kept = [r for i in sorted(records) for r in records[i]]
    compile_s += packed.compile_time_s
    return SweepResult(kept, interrupted, len(specs), code, compile_s, packed.learning_time_s)


# ------------------------------------------------------------------------------------------------
# The experiments as functions (the Python API)


def run_experiment(
    name: str,
    sizes=None,
    repeats: int = 5,
    seed: int = 0,
    kind: str | None = None,
    reference_cap: int | None = None,
    progress: bool = False,
    **config,
) -> list[dict]:
    """Run one experiment of EXPERIMENTS ("heuristics", "init" or "scale") and return its records
    (plain dicts, the schema of tmaze.records.record; one per run). `sizes` defaults to the paper's,
    `config` holds LearnConfig values on top of the experiment's preset (what the experiment
    varies stays its own); `reference_cap` also runs the numpy reference, capped at that many
    moves; `progress` prints a progress line on stderr. A Ctrl-C returns the finished runs."""
    specs = plan((name,), sizes=sizes, repeats=repeats, seed=seed, overrides=config, kind=kind)
    line = ProgressLine(name, quiet=not progress)
    return sweep(specs, progress=line, reference_cap=reference_cap).records


def figure3(sizes=None, repeats: int = 5, **options) -> list[dict]:
    """The paper's Figure 3 (the four heuristics, fixed start, Table I): the records of
    run_experiment("heuristics")."""
    return run_experiment("heuristics", sizes=sizes, repeats=repeats, **options)


def figure4(sizes=None, repeats: int = 5, **options) -> list[dict]:
    """The paper's Figure 4 (fixed vs varied start, Table II): run_experiment("init")."""
    return run_experiment("init", sizes=sizes, repeats=repeats, **options)


def scale(sizes=None, repeats: int = 1, **options) -> list[dict]:
    """Seconds to full coverage of big perfect mazes, with and without replay: the records of
    run_experiment("scale")."""
    return run_experiment("scale", sizes=sizes, repeats=repeats, **options)
