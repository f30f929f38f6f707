"""Tables and terminal plots of result records, built from the records alone.

`tmaze bench` prints them after a sweep, `tmaze report` redraws them from files (the JSON lines of
`tmaze batch` or `tmaze bench --json`), and `table_rows` hands the same aggregates out as plain rows
(one dict per experiment, size and variant) for `--json` / `--csv`.

Records are grouped by experiment (the `experiment` key, or "runs" when absent); within one, a row
is a maze size (or a file name) and a column a variant (or the heuristic). Times are medians with
half the range; coverage is the median with the mean beside it (the paper averages 5 runs).
"""

import math

import numpy as np

from tmaze.core.printable import one_line
from tmaze.experiments.paper import EXPERIMENTS

REFERENCE_IMPL = "numpy-reference"
_SPARE_MARKERS = "ABCEHKMNPRSTUWYZ"


# ------------------------------------------------------------------------------------------------
# Grouping


def median(values) -> float:
    """The median of `values` as a float, NaN when there are none."""
    return float(np.median(values)) if len(values) else float("nan")


NOT_CONDITIONS = ("seed", "threads")
"""Config keys that do not make runs different conditions: the repeat's seed, the cores used."""


def _row_of(r) -> str:
    return str(r.get("row") or r.get("size") or r["maze"]["height"])


def _variant_of(r) -> str:
    """The record's own column label, unless its config says otherwise: a batch record's crossed
    values (`varied`) are read from its config, so a label never names values it does not have."""
    config = r["config"]
    varied = r.get("varied")
    if isinstance(varied, dict) and varied:
        actual = [config.get(k, v) for k, v in varied.items()]
        if actual != list(varied.values()):
            return "/".join(str(v) for v in actual)
    return r.get("variant") or config["heuristic"]


def _show(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def config_differences(records) -> dict:
    """{experiment: [config keys]}: the keys whose values differ between records that would
    share one table cell (the same experiment, row, column and impl), seeds and threads aside;
    such records are kept in separate columns."""
    cells = {}
    for r in records:
        key = (r.get("experiment") or "runs", _row_of(r), _variant_of(r), r.get("impl", "tmaze"))
        cells.setdefault(key, []).append(r["config"])
    out = {}
    for (exp, *_), configs in cells.items():
        names = {k for c in configs for k in c if k not in NOT_CONDITIONS}
        for name in names:
            if len({repr(c.get(name)) for c in configs}) > 1:
                out.setdefault(exp, set()).add(name)
    order = list(records[0]["config"]) if records else []
    return {
        exp: sorted(keys, key=lambda k: order.index(k) if k in order else len(order))
        for exp, keys in out.items()
    }


def config_notes(records) -> list[str]:
    """One line per experiment whose records differ in config where they would share a column:
    which keys, with their values (for `tmaze report` to warn)."""
    notes = []
    for exp, keys in config_differences(records).items():
        runs = [r for r in records if (r.get("experiment") or "runs") == exp]
        values = "; ".join(
            f"{k}: {', '.join(_distinct(_show(r['config'].get(k)) for r in runs))}" for k in keys
        )
        notes.append(f"{exp}: records of different configs ({values}) are kept in separate columns")
    return notes


def _distinct(values) -> list:
    return list(dict.fromkeys(values))


def group_records(records) -> dict:
    """{experiment: {"rows", "variants", "sizes": {row: size}, "cells": {(row, variant, impl):
    [records]}, "base": {variant: the records' own variant}}}, rows sorted by size and variants
    in the experiment's order when known. Records whose configs differ where they would share a
    column (config_differences) get a column each, labelled with those keys' values."""
    split = config_differences(records)
    out = {}
    for r in records:
        exp = r.get("experiment") or "runs"
        g = out.setdefault(exp, {"rows": [], "variants": [], "cells": {}, "sizes": {}, "base": {}})
        row = _row_of(r)
        base = _variant_of(r)
        keys = split.get(exp, ())
        variant = base
        if keys:
            variant += " " + ",".join(f"{k}={_show(r['config'].get(k))}" for k in keys)
        if row not in g["rows"]:
            g["rows"].append(row)
            g["sizes"][row] = r.get("size") or r["maze"]["height"]
        if variant not in g["variants"]:
            g["variants"].append(variant)
            g["base"][variant] = base
        g["cells"].setdefault((row, variant, r.get("impl", "tmaze")), []).append(r)
    for exp, g in out.items():
        # the experiment's order when known, else the order of arrival, of the records' own
        # variants: the columns split from one variant stay side by side (a stable sort)
        known = EXPERIMENTS.get(exp)
        order = [v.name for v in known.variants] if known else []
        order += [b for b in _distinct(g["base"].values()) if b not in order]
        g["variants"].sort(key=lambda v: order.index(g["base"][v]))
        if all(isinstance(g["sizes"][row], int) for row in g["rows"]):
            g["rows"].sort(key=lambda row: g["sizes"][row])
    return out


def _title(exp: str) -> str:
    known = EXPERIMENTS.get(exp)
    return known.title if known else f"experiment {exp}"


def _short_title(exp: str) -> str:
    """What fits above a terminal plot: 'Figure 3 (heuristics)'."""
    known = EXPERIMENTS.get(exp)
    head = known.title.split(":")[0] if known else "experiment"
    return f"{head} ({exp})" if head != exp.capitalize() else head


def _tmaze_runs(g) -> list:
    return [r for key, rs in g["cells"].items() if key[2] == "tmaze" for r in rs]


def has_size_axis(g) -> bool:
    """Every row is a square size (not a user's file of its own shape): a plot has an x axis."""
    return all(isinstance(g["sizes"][row], int) for row in g["rows"])


def has_coverage(exp: str, g) -> bool:
    """The experiment plots coverage, or some run starts anywhere (coverage then says something)."""
    known = EXPERIMENTS.get(exp)
    return bool(known and known.coverage) or any(
        r["config"]["start"] == "varied" for r in _tmaze_runs(g)
    )


# ------------------------------------------------------------------------------------------------
# Rows (the aggregated table as data)


def table_rows(records) -> list[dict]:
    """The aggregated tables as plain rows, one per (experiment, row, variant, impl): the number
    of runs, learning time (median, min, max), coverage (median, mean), episodes and moves/s
    (medians), how many runs were solved and optimal, and whether a reference run was capped."""
    rows = []
    for exp, g in group_records(records).items():
        for row in g["rows"]:
            for variant in g["variants"]:
                for impl in ("tmaze", REFERENCE_IMPL):
                    runs = g["cells"].get((row, variant, impl))
                    if runs:
                        rows.append(_row(exp, row, g["sizes"][row], variant, impl, runs))
    return rows


def _row(exp, row, size, variant, impl, runs) -> dict:
    times = [r["learning_time_s"] for r in runs]
    coverage = [r["coverage_pct"] for r in runs]
    return {
        "experiment": exp,
        "row": row,
        "size": size,
        "variant": variant,
        "impl": impl,
        "runs": len(runs),
        "learning_time_s_median": median(times),
        "learning_time_s_min": float(min(times)),
        "learning_time_s_max": float(max(times)),
        "coverage_pct_median": median(coverage),
        "coverage_pct_mean": float(np.mean(coverage)),
        "episodes_median": median([r["episodes"] for r in runs]),
        "moves_median": median([r["moves"] for r in runs]),
        "moves_per_s_median": median([r["moves_per_s"] for r in runs]),
        "solved": sum(bool(r["solved"]) for r in runs),
        "optimal": sum(bool(r["optimal"]) for r in runs),
        "capped": any(bool(r.get("capped")) for r in runs),
    }


# ------------------------------------------------------------------------------------------------
# Tables


def fmt_seconds(x: float) -> str:
    """Seconds with as many digits as their size deserves."""
    if x >= 100:
        return f"{x:.0f}"
    if x >= 10:
        return f"{x:.1f}"
    if x >= 1:
        return f"{x:.2f}"
    return f"{x:.2g}" if x < 0.001 else f"{x:.3f}"


def fmt_rate(x: float) -> str:
    """A rate with a k / M / G suffix: 2k, 41.5M."""
    for unit, scale in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if x >= scale:
            return f"{x / scale:.3g}{unit}"
    return f"{x:.0f}"


def format_table(header, rows) -> str:
    """Columns separated by ' | ', right-aligned, a dashed line under the header."""
    header = [one_line(x) for x in header]  # a cell may hold a string from a records file
    rows = [[one_line(x) for x in row] for row in rows]
    widths = [max(len(x) for x in col) for col in zip(header, *rows, strict=True)]

    def line(cells):
        return " | ".join(c.rjust(w) for c, w in zip(cells, widths, strict=True))

    sep = "-+-".join("-" * w for w in widths)
    return "\n".join([line(header), sep] + [line(r) for r in rows])


def _time_cell(runs) -> str:
    if not runs:
        return "-"
    t = [r["learning_time_s"] for r in runs]
    med = median(t)
    digits = 4 if med < 0.01 else 3 if med < 1 else 2 if med < 10 else 1 if med < 100 else 0
    if len(t) == 1:
        return f"{med:.{digits}f}"
    return f"{med:.{digits}f} ±{(max(t) - min(t)) / 2:.{digits}f}"


def _coverage_cell(runs) -> str:
    if not runs:
        return "-"
    c = [r["coverage_pct"] for r in runs]
    return f"{median(c):.1f}" + (f" ({float(np.mean(c)):.1f})" if len(c) > 1 else "")


def _detail_cell(runs) -> str:
    if not runs:
        return "-"
    eps = median([r["episodes"] for r in runs])
    mps = median([r["moves_per_s"] for r in runs])
    solved = sum(bool(r["solved"]) for r in runs)
    optimal = sum(bool(r["optimal"]) for r in runs)
    return f"{eps:.0f} / {fmt_rate(mps)} / {solved}/{len(runs)} / {optimal}/{len(runs)}"


def _reference_cell(ref, ours) -> str:
    if not ref:
        return "-"
    t_ref = median([r["learning_time_s"] for r in ref])
    mark = ">" if any(r.get("capped") for r in ref) else ""
    cell = f"{mark}{fmt_seconds(t_ref)}"
    if ours:
        t = median([r["learning_time_s"] for r in ours])
        if t > 0:
            cell += f" x{mark}{t_ref / t:.3g}"
    return cell


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'s' * (n != 1)}"


def _given_name(maze: dict) -> str | None:
    """A maze's name unless it was generated: its file's path, or the source of a caller's grid."""
    return None if "generator" in maze else str(maze.get("path") or maze["source"])


def protocol(g) -> dict:
    """How a group's tmaze runs were made, from their records: agents per run, repeats per cell,
    and which mazes (generated: a maze per size and repeat, or one maze per size learned every
    repeat; the others by name). Tables, figures and the reproduced block name it."""
    tm = _tmaze_runs(g)
    cells = [rs for k, rs in g["cells"].items() if k[2] == "tmaze"]
    counts = [len(rs) for rs in cells]
    given = sorted({_given_name(r["maze"]) for r in tm} - {None})  # the same maze every repeat
    made = [[r["maze"]["digest"] for r in rs if "generator" in r["maze"]] for rs in cells]
    made = [digests for digests in made if digests]
    mazes = "a maze per size and repeat"
    if min(map(len, made), default=0) > 1 and {len(set(d)) for d in made} == {1}:
        mazes = "one maze per size, learned every repeat"
    if not has_size_axis(g):
        mazes = "the maze files given"
    elif given:
        listed = ", ".join(one_line(n) for n in given[:3]) + (", ..." if len(given) > 3 else "")
        named = f"maze{'s' * (len(given) > 1)} {listed}"
        mazes = f"{mazes}, {named}" if made else named
    return {
        "agents": sorted({r["config"]["agents"] for r in tm}),
        "repeats": max(counts, default=0),
        "fewest_repeats": min(counts, default=0),
        "mazes": mazes,
    }


def agents_text(agents) -> str:
    """'1 agent', '8 agents', or '1-8 agents' of the sorted agent counts of some runs."""
    low, high = agents[0], agents[-1]
    return _plural(low, "agent") if low == high else f"{low}-{high} agents"


def protocol_text(g) -> str:
    """'1 agent, 5 repeats per cell, a maze per size and repeat' ('3-5 repeats' where cells
    differ)."""
    p = protocol(g)
    low, high = p["fewest_repeats"], p["repeats"]
    repeats = f"{low}-{high} repeats" if low != high else _plural(high, "repeat")
    return f"{agents_text(p['agents'])}, {repeats} per cell, {p['mazes']}"


def _heading(exp, g) -> str:
    """The settings of the block's runs: each value as the runs have it (`3000 or 4000` where
    they differ), and the runs per cell as counted."""
    tm = _tmaze_runs(g)

    def values(get) -> str:
        return " or ".join(_distinct(_show(get(r)) for r in tm))

    def config(key) -> str:
        return values(lambda r: r["config"][key])

    threads = values(lambda r: r.get("threads") or r["config"]["threads"] or "all")
    return (
        f"{_title(exp)}: {config('episodes')} episodes, {config('max_moves')} max moves, decay "
        f"{config('decay')}, gamma {config('gamma')}, ties {config('tie_break')}, "
        f"{threads} thread{'' if threads == '1' else 's'}; {protocol_text(g)}"
    )


def _experiment_tables(exp, g) -> str:
    variants, rows, cells = g["variants"], g["rows"], g["cells"]
    header = ["size"] + variants

    def grid(cell_fn, impl="tmaze"):
        return [[row] + [cell_fn(cells.get((row, v, impl), [])) for v in variants] for row in rows]

    lines = [
        _heading(exp, g),
        "",
        "learning time [s], median ±half range",
        format_table(header, grid(_time_cell)),
    ]
    if has_coverage(exp, g):
        lines += [
            "",
            "coverage [% of free cells whose greedy path reaches the goal], median "
            "(mean, as the paper averages)",
            format_table(header, grid(_coverage_cell)),
        ]
    lines += [
        "",
        "episodes run (median) / moves per s (median) / solved / optimal",
        format_table(header, grid(_detail_cell)),
    ]
    if any(k[2] == REFERENCE_IMPL for k in cells):
        lines += [
            "",
            "numpy reference (one agent, Python loop): median time [s] and speedup "
            "= reference time / tmaze time; '>' = reference capped (a lower bound)",
        ]
        ref_rows = [
            [row]
            + [
                _reference_cell(
                    cells.get((row, v, REFERENCE_IMPL), []), cells.get((row, v, "tmaze"), [])
                )
                for v in variants
            ]
            for row in rows
        ]
        lines.append(format_table(header, ref_rows))
        caps = [r["moves"] for rs in cells.values() for r in rs if r.get("capped")]
        if caps:
            lines.append(f"capped reference runs: {len(caps)} (stopped at {max(caps)} moves)")
    return "\n".join(lines)


def render_tables(records) -> str:
    """One block per experiment: learning time (median ±half range, s), coverage % (when the
    experiment has it), then episodes / moves/s / solved / optimal; with reference records, the
    reference's times and the speedup."""
    blocks = [
        _experiment_tables(exp, g) for exp, g in group_records(records).items() if _tmaze_runs(g)
    ]
    return "\n\n".join(blocks) + ("\n" if blocks else "")


# ------------------------------------------------------------------------------------------------
# Terminal plots (plotext)


def series(g, metric: str, impl: str = "tmaze", value=None, reduce=median) -> list[tuple]:
    """[(variant, sizes, values)] of one group: `reduce` (the median; min, max, ...) of `metric`
    (or of `value(record)`) per size, for every variant that has runs."""
    get = value or (lambda r: r[metric])
    out = []
    for v in g["variants"]:
        xs, ys = [], []
        for row in g["rows"]:
            runs = g["cells"].get((row, v, impl), [])
            if runs:
                xs.append(g["sizes"][row])
                ys.append(float(reduce([get(r) for r in runs])))
        if xs:
            out.append((v, xs, ys))
    return out


def text_plot(
    lines, title, ylabel, markers=None, width=72, height=18, color=False, log=False, ylim=None
) -> str:
    """A terminal plot of `lines` = [(label, xs, ys)] drawn by plotext: points joined by lines,
    each series its own marker and a legend. `ylim` = (low, high), either may be None."""
    import plotext

    markers = markers or {}
    spare = iter(m for m in _SPARE_MARKERS if m not in markers.values())
    fig = plotext.figure
    fig.clear()
    fig.theme("simple")  # colours on the series only: the terminal's own background stays
    fig.plot_size(width, height)
    ys_drawn = []
    sizes = sorted({x for _, xs, _ in lines for x in xs})
    for label, xs, ys in lines:
        pts = [
            (x, y) for x, y in zip(xs, ys, strict=True) if math.isfinite(y) and (y > 0 or not log)
        ]
        if not pts:
            continue
        signal = fig.signal(
            [p[0] for p in pts], [p[1] for p in pts], marker=markers.get(label) or next(spare, "*")
        )
        fig.draw(signal.label(one_line(label)).lines())
        ys_drawn += [p[1] for p in pts]
    if not ys_drawn:
        return ""
    fig.title(one_line(title))
    fig.label("maze size (width = height)", axis="x")
    fig.label(ylabel, axis="y")
    ticks = sizes[:: max(1, math.ceil(len(sizes) / 10))]  # the sizes run, as many as fit
    fig.ruler("x").ticks(ticks, [f"{x:g}" for x in ticks])
    if log and len(set(ys_drawn)) > 1:  # plotext widens one value to [0, 2v]: no log of that
        fig.ruler("y").scale("log")
    elif ylim is not None:
        fig.ruler("y").lim(*ylim)
    text = fig.build().string(colorless=not color)
    fig.clear()
    return "\n".join(line.rstrip() for line in text.splitlines())


def render_plots(records, width=72, height=18, color=False, log=False) -> str:
    """Learning time vs size per variant (and coverage vs size where the experiment has it) as
    terminal plots, from records alone. `log` draws the time axis on a log scale."""
    blocks = []
    for exp, g in group_records(records).items():
        if not has_size_axis(g):
            continue  # user's files of mixed shapes: no size axis
        known = EXPERIMENTS.get(exp)
        markers = {v.name: v.marker for v in known.variants} if known else {}
        opts = dict(markers=markers, width=width, height=height, color=color)
        blocks.append(
            text_plot(
                series(g, "learning_time_s"),
                f"{_short_title(exp)}: learning time vs size (median)",
                "time [s]",
                log=log,
                ylim=(0, None),
                **opts,
            )
        )
        if has_coverage(exp, g):
            blocks.append(
                text_plot(
                    series(g, "coverage_pct"),
                    f"{_short_title(exp)}: coverage vs size (median)",
                    "coverage [%]",
                    ylim=(None, 100),
                    **opts,
                )
            )
    blocks = [b for b in blocks if b]
    return "\n\n".join(blocks) + ("\n" if blocks else "")
