"""The paper's experiments as data, and the plan of their runs: maze sizes, variants, repeats.

Two experiments (the paper's Tables I and II; docs/algorithm.md):

* `heuristics`: the paper's Figure 3. Fixed start, Table I, the four heuristics; time vs size.
* `init`: the paper's Figure 4. Fixed vs varied start, Table II; time and coverage % vs size.

`plan` lists a sweep's runs as RunSpecs (experiment, variant, size, repeat, seeds, config), the
built-in specs that tmaze.batch.experiment_runs turns into batch jobs and runs. Mazes are the
`paper` kind of tmaze.core.generate (what made the figures), square, with a seed derived from (base
seed, size, repeat), so every machine learns the same mazes; every variant of a (size, repeat)
learns the same maze with the same learning seed.

Results are records (tmaze.records.record); tmaze.records.report draws tables and plots from records
alone, so `tmaze report` redraws them from a file.
"""

import hashlib
import os
from dataclasses import dataclass, field

from tmaze.core.config import UNBOUNDED_EPISODES, make_config
from tmaze.core.errors import TmazeError
from tmaze.core.limits import MAX_RUNS
from tmaze.core.maze import load
from tmaze.core.sizes import check_sizes, integer
from tmaze.core.sizes import parse_sizes as parse_sizes  # (paper.parse_sizes, as before)
from tmaze.experiments.maze_prep import make_maze as make_maze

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
