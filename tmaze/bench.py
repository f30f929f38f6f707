"""The paper's experiments as data: sweeps over maze sizes and variants, repeats, tables and plots.

Two experiments (DESIGN.md, "Parameters of the paper"):

* `heuristics`: the paper's Figure 3. Fixed start, Table I, the four heuristics; learning time vs size.
* `init`: the paper's Figure 4. Fixed vs varied start, Table II; learning time and coverage % vs size.

A sweep is a list of RunSpecs (experiment, variant, size, repeat, seeds, config). Mazes are the `paper`
kind of tmaze.generate (what made the figures), square, with a seed derived from (base seed, size,
repeat), so every machine learns the same mazes; every variant of a (size, repeat) learns the same maze
with the same learning seed. All runs share one process: Taichi starts once and the engine compiles once.

Results are records (tmaze.record); `render_tables(records)` and `render_plots(records)` work from
records alone, so `tmaze report` can redraw them from a file.
"""

import hashlib
import math
import os
import sys
import time
from dataclasses import dataclass, field, replace

import numpy as np

from tmaze import record as rec
from tmaze.errors import TmazeError
from tmaze.learn import UNBOUNDED_EPISODES

# ----------------------------------------------------------------------------------------------------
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
    ),
    # Not the paper: how far tabular learning scales (seconds to 100 % coverage of a perfect maze),
    # plain one-step updates vs trail replay. Not part of `all`: its big mazes take minutes.
    "scale": Experiment(
        name="scale",
        title="Scale: seconds to full coverage, perfect mazes, varied start, dead-end pruning",
        preset="table1",
        sizes=(101, 201, 401, 601, 1001),
        variants=(
            Variant("plain", dict(replay="off"), "P"),
            Variant("replay", dict(replay="respawn"), "R"),
        ),
        coverage=True,
        kind="perfect",
        # `tmaze train big.txt --start varied --heuristic deadend --replay --until covered`:
        # Table I's epsilon schedule and max moves, tmaze's default agents, random ties
        base=dict(heuristic="deadend", start="varied", until="covered",
                  episodes=UNBOUNDED_EPISODES, tie_break="random", time_limit_s=120.0),
    ),
}

PAPER_EXPERIMENTS = ("heuristics", "init")
"""What `--experiment all` runs."""

BASE = dict(tie_break="first")
"""What every experiment sets on top of its preset: first-index ties, as the paper's code."""


# ----------------------------------------------------------------------------------------------------
# Sizes and seeds


def parse_sizes(text: str) -> list[int]:
    """`A:B` (every size A..B), `A:B:STEP`, or a list `7,11,21`; sizes >= 5. TmazeError otherwise."""
    from tmaze.generate import MIN_SIZE

    text = text.strip()
    form = "expected A:B, A:B:STEP or a list like 7,11,21"
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) not in (2, 3) or not all(p.strip() for p in parts):
                raise ValueError
            a, b = int(parts[0]), int(parts[1])
            step = int(parts[2]) if len(parts) == 3 else 1
            if step < 1:
                raise TmazeError(f"sizes {text!r}: STEP must be >= 1")
            if a > b:
                raise TmazeError(f"sizes {text!r}: the range is empty (A must be <= B)")
            sizes = list(range(a, b + 1, step))
        else:
            if not text or not all(p.strip() for p in text.split(",")):
                raise ValueError
            sizes = [int(p) for p in text.split(",")]
    except ValueError:
        raise TmazeError(f"bad sizes {text!r}: {form}") from None
    small = [s for s in sizes if s < MIN_SIZE]
    if small:
        raise TmazeError(f"sizes {text!r}: mazes are at least {MIN_SIZE}x{MIN_SIZE} (got {small[0]})")
    return sizes


def derive_seed(*parts) -> int:
    """A 31-bit seed from the parts (same on every machine and Python version)."""
    digest = hashlib.blake2b(":".join(map(str, parts)).encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") & 0x7FFFFFFF


def maze_seed(base: int, size: int, repeat: int) -> int:
    return derive_seed("tmaze-bench-maze", base, size, repeat)


def learn_seed(base: int, size: int, repeat: int) -> int:
    return derive_seed("tmaze-bench-learn", base, size, repeat)


# ----------------------------------------------------------------------------------------------------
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


def plan(experiments=PAPER_EXPERIMENTS, sizes=None, repeats=5, seed=0, overrides=None,
         mazes_dir=None, kind=None, preset=None, same_maze=False) -> list[RunSpec]:
    """Every run of a sweep, in the order they run: experiment, size, repeat, variant (so whole
    rows finish first and an interrupted sweep has complete rows). `preset` replaces each
    experiment's own (table1 / table2); `overrides` are LearnConfig values on top of it, except
    what a variant sets (the experiment varies that). `kind` replaces the experiments' generator;
    `same_maze` learns one maze per size `repeats` times (the paper's protocol) instead of a maze
    per size and repeat."""
    from tmaze.learn import make_config

    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    overrides.pop("seed", None)  # the base seed is `seed`; each run's own seed is derived from it
    if repeats < 1:
        raise TmazeError("repeats must be >= 1")
    files = _maze_files(mazes_dir) if mazes_dir is not None else None
    specs = []
    for name in experiments:
        if name not in EXPERIMENTS:
            raise TmazeError(f"unknown experiment {name!r} (choose from {', '.join(EXPERIMENTS)}, all)")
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
                    specs.append(RunSpec(
                        experiment=name, variant=v.name, row=row, size=size, repeat=repeat,
                        config=config, path=path, kind=kind or exp.kind,
                        maze_seed=None if path else maze_seed(seed, size,
                                                              0 if same_maze else repeat)))
    return specs


def _maze_files(folder) -> list[tuple[str, int]]:
    """(path, height) of every maze file in `folder`, read now so that a bad file stops the sweep
    before it starts."""
    from tmaze.maze import load

    if not os.path.isdir(folder):
        raise TmazeError(f"{folder}: not a folder of maze files")
    names = sorted(n for n in os.listdir(folder)
                   if not n.startswith(".") and os.path.isfile(os.path.join(folder, n)))
    if not names:
        raise TmazeError(f"{folder}: no maze files in it")
    paths = [os.path.join(folder, n) for n in names]
    return [(p, load(p).height) for p in paths]


def make_maze(spec: RunSpec):
    """The spec's maze: generated (paper kind by default) or loaded from the user's file."""
    if spec.path is not None:
        from tmaze.maze import load

        return load(spec.path)
    from tmaze.generate import generate

    return generate(spec.size, spec.size, kind=spec.kind, seed=spec.maze_seed)


def _maze_meta(spec: RunSpec, maze) -> dict:
    if spec.path is not None:
        return rec.maze_info(maze, path=spec.path)
    return rec.maze_info(maze, generator=spec.kind, seed=spec.maze_seed)


# ----------------------------------------------------------------------------------------------------
# Running


def learn_tmaze(maze, config, on_progress=None):
    """One learning run through the engine; `on_progress(Progress)` after every chunk."""
    from tmaze.learn import Learner

    learner = Learner(maze, config)
    try:
        # with --until covered, progress is coverage (episodes are no measure there)
        for p in learner.run(chunk_s=0.5, coverage=config.until == "covered"):
            if on_progress is not None:
                on_progress(p)
    except KeyboardInterrupt:
        learner.cancel()
        raise
    return learner.result()


def _load_reference():
    """bench/reference_numpy.py of the source tree (it is a benchmark script, not part of tmaze)."""
    import importlib.util

    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    path = os.environ.get("TMAZE_REFERENCE") or os.path.join(here, "bench", "reference_numpy.py")
    if not os.path.isfile(path):
        raise TmazeError(f"{path}: the numpy reference is not there (it lives in the source tree's "
                         "bench/; set TMAZE_REFERENCE to its path)")
    spec = importlib.util.spec_from_file_location("tmaze_reference_numpy", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def reference_record(spec: RunSpec, maze, meta, move_cap, module=None) -> dict:
    """The same run through the plain Python + numpy reference (one agent), capped at move_cap."""
    from tmaze import metrics

    module = module or _load_reference()
    out = module.learn(maze, spec.config, move_cap=move_cap)
    spl = metrics.shortest_path_length(maze)
    result = {k: v for k, v in out.items() if k not in ("q", "mask")}
    result.update(compile_time_s=0.0, shortest_path_length=spl,
                  optimal=out["path_length"] is not None and out["path_length"] == spl,
                  config=replace(spec.config, agents=1, threads=1), threads=1,
                  stop_reason="capped" if out["capped"] else "done")
    return rec.make_record(maze, result, maze_meta=meta, impl="numpy-reference",
                           capped=bool(out["capped"]), **_spec_extra(spec))


def _spec_extra(spec: RunSpec) -> dict:
    return dict(experiment=spec.experiment, variant=spec.variant, row=spec.row,
                size=spec.size, repeat=spec.repeat)


@dataclass
class SweepResult:
    records: list
    interrupted: bool = False
    runs_planned: int = 0


def _work(spec: RunSpec) -> float:
    """A rough relative cost of a run, for the time-left estimate."""
    c = spec.config
    return (spec.size or 20) ** 2 * max(1, c.episodes) / (1.0 if c.greedy else 0.2)


def sweep(specs, runner=None, progress=None, reference_cap=None, reference_module=None) -> SweepResult:
    """Run every spec; returns the records of the finished runs. A Ctrl-C (KeyboardInterrupt) ends
    the sweep after dropping the run in flight: the result then has interrupted=True.

    `runner(maze, config, on_progress) -> Result` defaults to learn_tmaze; `reference_cap` (moves)
    also runs each spec through the numpy reference, capped."""
    from tmaze.progress import ProgressLine

    runner = runner or learn_tmaze
    progress = progress or ProgressLine("bench", quiet=True)
    if reference_cap is not None and reference_module is None:
        reference_module = _load_reference()
    records = []
    mazes = {}
    total_work = sum(_work(s) for s in specs) or 1.0
    done_work = 0.0
    t0 = time.monotonic()

    def status(i, spec, extra=""):
        elapsed = time.monotonic() - t0
        left = ""
        if done_work > 0:
            left = f", ~{elapsed * (total_work - done_work) / done_work:.0f} s left"
        return (f"run {i + 1}/{len(specs)}: {spec.experiment} {spec.variant} size {spec.row} "
                f"repeat {spec.repeat + 1}{extra} ({elapsed:.0f} s{left})")

    try:
        for i, spec in enumerate(specs):
            key = spec.maze_key()
            if key not in mazes:
                mazes.clear()  # specs come grouped by maze: keep one
                maze = make_maze(spec)
                mazes[key] = (maze, _maze_meta(spec, maze))
            maze, meta = mazes[key]
            progress.update(done_work / total_work, status(i, spec), force=i == 0)

            def on_progress(p, i=i, spec=spec):
                if p.coverage_pct is not None and spec.config.until == "covered":
                    what = f", coverage {p.coverage_pct:.1f} %"
                else:
                    frac = p.episode / p.episodes_total if p.episodes_total else 0
                    what = f", episode {p.episode} ({100 * frac:.0f} %)"
                progress.update(done_work / total_work, status(i, spec, what))

            result = runner(maze, spec.config, on_progress)
            records.append(rec.make_record(maze, result, maze_meta=meta, impl="tmaze",
                                           **_spec_extra(spec)))
            if reference_cap is not None:
                progress.update(done_work / total_work, status(i, spec, ", numpy reference"))
                records.append(reference_record(spec, maze, meta, reference_cap, reference_module))
            done_work += _work(spec)
    except KeyboardInterrupt:
        progress.close()
        return SweepResult(records, interrupted=True, runs_planned=len(specs))
    progress.close()
    return SweepResult(records, runs_planned=len(specs))


# ----------------------------------------------------------------------------------------------------
# Tables


def _fmt_s(x: float) -> str:
    if x >= 100:
        return f"{x:.0f}"
    if x >= 10:
        return f"{x:.1f}"
    if x >= 1:
        return f"{x:.2f}"
    return f"{x:.2g}" if x < 0.001 else f"{x:.3f}"


def _fmt_rate(x: float) -> str:
    for unit, scale in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if x >= scale:
            return f"{x / scale:.3g}{unit}"
    return f"{x:.0f}"


def _median(values):
    return float(np.median(values)) if len(values) else float("nan")


def _groups(records):
    """{experiment: {"rows": [...], "variants": [...], "cells": {(row, variant, impl): [records]}}}"""
    out = {}
    for r in records:
        exp = r.get("experiment") or "runs"
        g = out.setdefault(exp, {"rows": [], "variants": [], "cells": {}, "sizes": {}})
        row = str(r.get("row") or r.get("size") or r["maze"]["height"])
        variant = r.get("variant") or r["config"]["heuristic"]
        if row not in g["rows"]:
            g["rows"].append(row)
            g["sizes"][row] = r.get("size") or r["maze"]["height"]
        if variant not in g["variants"]:
            g["variants"].append(variant)
        g["cells"].setdefault((row, variant, r.get("impl", "tmaze")), []).append(r)
    for exp, g in out.items():
        known = EXPERIMENTS.get(exp)
        if known:  # the experiment's order, not the order of arrival
            order = [v.name for v in known.variants]
            g["variants"].sort(key=lambda v: order.index(v) if v in order else len(order))
        if all(isinstance(g["sizes"][row], int) for row in g["rows"]):
            g["rows"].sort(key=lambda row: g["sizes"][row])
    return out


def _table(header, rows, align_first="r") -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    def line(cells):
        out = []
        for i, (c, w) in enumerate(zip(cells, widths)):
            out.append(str(c).rjust(w) if i or align_first == "r" else str(c).ljust(w))
        return " | ".join(out)
    sep = "-+-".join("-" * w for w in widths)
    return "\n".join([line(header), sep] + [line(r) for r in rows])


def _time_cell(runs) -> str:
    t = [r["learning_time_s"] for r in runs]
    med = _median(t)
    digits = 4 if med < 0.01 else 3 if med < 1 else 2 if med < 10 else 1 if med < 100 else 0
    if len(t) == 1:
        return f"{med:.{digits}f}"
    return f"{med:.{digits}f} ±{(max(t) - min(t)) / 2:.{digits}f}"


def render_tables(records) -> str:
    """One block per experiment: learning time (median ±half range, s), coverage % (when the
    experiment has it), then episodes / moves/s / solved / optimal; with reference records, the
    reference's times and the speedup. Works from records alone."""
    blocks = []
    for exp, g in _groups(records).items():
        known = EXPERIMENTS.get(exp)
        variants, rows, cells = g["variants"], g["rows"], g["cells"]
        tm = [r for rs in cells.values() for r in rs if r.get("impl", "tmaze") == "tmaze"]
        if not tm:
            continue
        c0 = tm[0]["config"]
        repeats = max(len(rs) for k, rs in cells.items() if k[2] == "tmaze")
        title = known.title if known else f"experiment {exp}"
        head = (f"{title}: {c0['episodes']} episodes, {c0['max_moves']} max moves, decay "
                f"{c0['decay']:g}, gamma {c0['gamma']:g}, {c0['agents']} agents, "
                f"{tm[0].get('threads') or c0['threads'] or 'all'} threads, ties "
                f"{c0['tie_break']}; {repeats} repeat{'s' * (repeats > 1)} per cell")
        lines = [head, ""]

        def grid(cell_fn, impl="tmaze"):
            out = []
            for row in rows:
                out.append([row] + [cell_fn(cells.get((row, v, impl), [])) for v in variants])
            return out

        lines.append("learning time [s], median ±half range")
        lines.append(_table(["size"] + variants,
                            grid(lambda rs: _time_cell(rs) if rs else "-")))
        if (known and known.coverage) or any(r["config"]["start"] == "varied" for r in tm):
            lines.append("")
            lines.append("coverage [% of free cells whose greedy path reaches the goal], median "
                         "(mean, as the paper averages)")

            def cov(rs):
                if not rs:
                    return "-"
                c = [r["coverage_pct"] for r in rs]
                return f"{_median(c):.1f}" + (f" ({float(np.mean(c)):.1f})" if len(c) > 1 else "")

            lines.append(_table(["size"] + variants, grid(cov)))
        lines.append("")
        lines.append("episodes run (median) / moves per s (median) / solved / optimal")

        def detail(rs):
            if not rs:
                return "-"
            eps = _median([r["episodes"] for r in rs])
            mps = _median([r["moves_per_s"] for r in rs])
            solved = sum(bool(r["solved"]) for r in rs)
            optimal = sum(bool(r["optimal"]) for r in rs)
            return f"{eps:.0f} / {_fmt_rate(mps)} / {solved}/{len(rs)} / {optimal}/{len(rs)}"

        lines.append(_table(["size"] + variants, grid(detail)))
        if any(k[2] == "numpy-reference" for k in cells):
            lines.append("")
            lines.append("numpy reference (one agent, Python loop): median time [s] and speedup "
                         "= reference time / tmaze time; '>' = reference capped (a lower bound)")

            def ref_cell(row, v):
                ref = cells.get((row, v, "numpy-reference"), [])
                ours = cells.get((row, v, "tmaze"), [])
                if not ref:
                    return "-"
                t_ref = _median([r["learning_time_s"] for r in ref])
                capped = any(r.get("capped") for r in ref)
                mark = ">" if capped else ""
                cell = f"{mark}{_fmt_s(t_ref)}"
                if ours:
                    t = _median([r["learning_time_s"] for r in ours])
                    if t > 0:
                        cell += f" x{mark}{t_ref / t:.3g}"
                return cell

            lines.append(_table(["size"] + variants,
                                [[row] + [ref_cell(row, v) for v in variants] for row in rows]))
            caps = [r["moves"] for rs in cells.values() for r in rs if r.get("capped")]
            if caps:
                lines.append(f"capped reference runs: {len(caps)} (stopped at {max(caps)} moves)")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks) + ("\n" if blocks else "")


# ----------------------------------------------------------------------------------------------------
# Plots


def ascii_plot(series, width=60, height=14, title="", ylabel="", xlabel="size", from_zero=True,
               ymax=None) -> str:
    """A plain-character plot: `series` = [(label, marker, xs, ys)]; lines of '.', points as markers
    ('*' where two series meet). Linear axes, y from 0 as the paper's figures (or, with
    from_zero=False, from just below the lowest point), up to `ymax` or the highest point."""
    pts = [(x, y) for _, _, xs, ys in series for x, y in zip(xs, ys) if np.isfinite(y)]
    if not pts:
        return ""
    xmin = min(p[0] for p in pts)
    xmax = max(p[0] for p in pts)
    lo = min(p[1] for p in pts)
    ymax = max(p[1] for p in pts) if ymax is None else ymax
    if from_zero:
        ymin = min(0.0, lo)
    else:  # zoom in, as the paper's coverage axis: a margin below the lowest point
        ymin = lo - max(0.05 * (ymax - lo), 1e-9)
        ymin = math.floor(ymin) if ymax - ymin > 5 else ymin
    if ymax <= ymin:
        ymax = ymin + 1.0
    if xmax == xmin:
        xmax = xmin + 1
    canvas = [[" "] * width for _ in range(height)]

    def col(x):
        return int(round((x - xmin) / (xmax - xmin) * (width - 1)))

    def row(y):
        return height - 1 - int(round((y - ymin) / (ymax - ymin) * (height - 1)))

    for _, _, xs, ys in series:
        good = [(x, y) for x, y in sorted(zip(xs, ys)) if np.isfinite(y)]
        for (xa, ya), (xb, yb) in zip(good, good[1:]):
            ca, cb = col(xa), col(xb)
            for c in range(ca + 1, cb):
                y = ya + (yb - ya) * (c - ca) / (cb - ca)
                if canvas[row(y)][c] == " ":
                    canvas[row(y)][c] = "."
    for _, marker, xs, ys in series:
        for x, y in zip(xs, ys):
            if not np.isfinite(y):
                continue
            r, c = row(y), col(x)
            here = canvas[r][c]
            canvas[r][c] = marker if here in (" ", ".", marker) else "*"
    label_w = max(len(_fmt_s(ymax)), len(_fmt_s(ymin)), len(ylabel)) + 1
    out = []
    if title:
        out.append(title)
    out.append(ylabel.rjust(label_w - 1))
    for i, line in enumerate(canvas):
        if i == 0:
            lab = _fmt_s(ymax)
        elif i == height - 1:
            lab = _fmt_s(ymin)
        elif i == (height - 1) // 2:
            lab = _fmt_s((ymax + ymin) / 2)
        else:
            lab = ""
        out.append(lab.rjust(label_w - 1) + " |" + "".join(line).rstrip())
    out.append(" " * label_w + "+" + "-" * width)
    # x ticks: the plotted sizes, as many as fit
    ticks = [" "] * (width + 8)
    xs_all = sorted({p[0] for p in pts})
    last_end = -2
    for x in xs_all:
        label = f"{x:g}"
        c = col(x)
        start = max(0, c - len(label) // 2)
        if start > last_end + 1:
            ticks[start:start + len(label)] = list(label)
            last_end = start + len(label) - 1
    out.append(" " * (label_w + 1) + "".join(ticks).rstrip())
    out.append(" " * (label_w + 1) + xlabel.center(width).rstrip())
    out.append("  ".join(f"{marker} {label}" for label, marker, _, _ in series))
    return "\n".join(out)


def render_plots(records, width=60, height=14) -> str:
    """Learning time vs size per variant (and coverage vs size where the experiment has it), in
    plain characters, from records alone."""
    blocks = []
    for exp, g in _groups(records).items():
        known = EXPERIMENTS.get(exp)
        markers = {v.name: v.marker for v in known.variants} if known else {}
        spare = iter("ABCEHKMNPRSTUWYZ")
        sizes = g["sizes"]
        if not all(isinstance(sizes[row], int) for row in g["rows"]):
            continue  # user's files of mixed shapes: no size axis
        def series(metric):
            out = []
            for v in g["variants"]:
                xs, ys = [], []
                for row in g["rows"]:
                    rs = g["cells"].get((row, v, "tmaze"), [])
                    if rs:
                        xs.append(sizes[row])
                        ys.append(_median([r[metric] for r in rs]))
                if xs:
                    out.append((v, markers.get(v) or next(spare), xs, ys))
            return out
        title = known.title if known else f"experiment {exp}"
        blocks.append(ascii_plot(series("learning_time_s"), width, height,
                                 title=f"{title}: learning time vs size (median)",
                                 ylabel="time [s]", xlabel="maze size (width = height)"))
        has_cov = (known and known.coverage) or any(
            r["config"]["start"] == "varied" for rs in g["cells"].values() for r in rs)
        if has_cov:
            blocks.append(ascii_plot(series("coverage_pct"), width, height,
                                     title=f"{title}: coverage vs size (median)",
                                     ylabel="coverage [%]", xlabel="maze size (width = height)",
                                     from_zero=False, ymax=100.0))
    blocks = [b for b in blocks if b]
    return "\n\n".join(blocks) + ("\n" if blocks else "")


# ----------------------------------------------------------------------------------------------------
# The command


def run_command(experiments, sizes=None, repeats=5, seed=0, overrides=None, mazes_dir=None,
                kind=None, json_path=None, csv_path=None, reference_cap=None, plot=True,
                quiet=False, out=None, runner=None, preset=None, same_maze=False) -> int:
    """`tmaze bench`: plan, sweep with progress, write files, print tables and plots.
    Returns the exit status (130 after a Ctrl-C, with the finished runs kept)."""
    out = out or sys.stdout
    specs = plan(experiments, sizes=sizes, repeats=repeats, seed=seed, overrides=overrides,
                 mazes_dir=mazes_dir, kind=kind, preset=preset, same_maze=same_maze)
    reference_module = _load_reference() if reference_cap is not None else None
    from tmaze.progress import ProgressLine

    progress = ProgressLine("bench", quiet=quiet)
    t0 = time.monotonic()
    result = sweep(specs, runner=runner, progress=progress, reference_cap=reference_cap,
                   reference_module=reference_module)
    wall_s = time.monotonic() - t0
    records = result.records
    if json_path:
        rec.write_records(json_path, records)
    if csv_path:
        rec.write_csv(csv_path, records)
    finished = sum(1 for r in records if r.get("impl") == "tmaze")
    text = render_tables(records)
    if plot and records:
        text += "\n" + render_plots(records)
    out.write(text)
    status = f"{finished} of {result.runs_planned} runs in {wall_s:.1f} s"
    tm = [r for r in records if r.get("impl") == "tmaze"]
    if tm:
        status += (f"; learning {sum(r['learning_time_s'] for r in tm):.3f} s, compile and set-up "
                   f"{sum(r['compile_time_s'] for r in tm):.2f} s")
    if result.interrupted:
        print(f"tmaze: interrupted: kept {status}", file=sys.stderr)
        return 130
    out.write(status + "\n")
    out.flush()
    return 0
