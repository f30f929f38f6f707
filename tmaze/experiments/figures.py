"""Figure files (PNG and SVG, drawn by matplotlib) of result records, in the paper's layout.

One figure per experiment found in the records:

* `figure3-heuristics`: learning work against maze size, one curve per heuristic (Figure 3);
* `figure4-init`: learning work and coverage against size, fixed against varied start, side by
  side (Figure 4);
* `scale`: seconds to full coverage and moves per free cell against size;
* any other experiment (a batch sweep): learning work (and coverage) against size per variant.

Each curve is the median over repeats with the range shaded; where the paper has numbers
(tmaze.experiments.paper_curves) they are drawn dashed in the same colour. Learning work is measured
in moves by default: tmaze runs far faster than the paper's Python code, so in seconds its
curves lie flat under the paper's, while moves are the same amount of work on any machine and put
both on one axis (the paper's moves estimated from its times at its own time per move).
`measure="time"` plots seconds instead, and `log` puts the work (or time) axis on a log scale. A
caption under each figure says what is plotted and which protocol made tmaze's runs. matplotlib is
the optional extra `plot`; it draws through its Agg canvas, no display needed.
"""

import functools
import os
import re

from tmaze.core import io
from tmaze.core.errors import TmazeError
from tmaze.experiments.paper_curves import PAPER_SECONDS_PER_MOVE, paper_curve
from tmaze.records import report

FORMATS = ("png", "svg")
_MISSING = 'figures need matplotlib, which is not installed: pip install "tmaze[plot]"'


def require_matplotlib() -> None:
    """TmazeError (one line, with the install command) when matplotlib is missing; a command
    calls this before it starts work that would end in figures."""
    try:
        import matplotlib  # noqa: F401  (only whether it imports)
    except ImportError:
        raise TmazeError(_MISSING) from None


def _new_figure(panels: int):
    """A matplotlib Figure on an Agg canvas (no pyplot: no global state, no display), its axes;
    room at the bottom for a caption."""
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4 * panels, 5.4), layout="constrained")
    fig.get_layout_engine().set(rect=(0, 0.1, 1, 0.9))
    FigureCanvasAgg(fig)
    return fig, [fig.add_subplot(1, panels, i + 1) for i in range(panels)]


MEASURES = {
    "moves": ("moves", "learning work [million moves]", 1e-6),
    "time": ("learning_time_s", "learning time [s]", 1.0),
}
"""measure -> (record metric, axis label, factor from the metric to the axis)."""


def _panel(
    ax, exp, g, metric, ylabel, log=False, value=None, paper=True, factor=1.0, reduce=report.median
):
    """One axes: `reduce` (the median) of `metric` (or `value(record)`) per size and variant, its
    range shaded, the paper's curve dashed beside it; values times `factor`."""
    import numpy as np

    def scaled(ys):
        return [y * factor for y in ys]

    lows = {v: ys for v, _, ys in report.series(g, metric, value=value, reduce=np.min)}
    highs = {v: ys for v, _, ys in report.series(g, metric, value=value, reduce=np.max)}
    for variant, xs, ys in report.series(g, metric, value=value, reduce=reduce):
        (line,) = ax.plot(xs, scaled(ys), marker="o", markersize=4, label=variant)
        if len(xs) > 1:
            ax.fill_between(
                xs,
                scaled(lows[variant]),
                scaled(highs[variant]),
                color=line.get_color(),
                alpha=0.15,
            )
        ref = paper_curve(exp, metric, variant) if paper else None
        if ref is not None:
            ax.plot(
                ref[0],
                scaled(ref[1]),
                linestyle="--",
                color=line.get_color(),
                linewidth=1,
                label=f"{variant} (paper)",
            )
    ax.set_xlabel("maze size (width = height)")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if log:
        ax.set_yscale("log")
    ax.legend(fontsize="small")


def _work_panel(ax, exp, g, log, measure):
    metric, ylabel, factor = MEASURES[measure]
    _panel(ax, exp, g, metric, ylabel, log, factor=factor)


def caption(g, measure: str, paper: bool = True, coverage: bool = False) -> str:
    """What a figure plots, in words: the measure, the statistic, tmaze's protocol, and how the
    paper's curves were made comparable."""
    p = report.protocol(g)
    made = (
        f"tmaze (solid): median of {p['repeats']} run{'s' * (p['repeats'] != 1)} per size, "
        f"range shaded; {report.agents_text(p['agents'])} per run, {p['mazes']}."
    )
    if measure == "moves":
        what = "Learning work in agent moves, the same on any machine."
        theirs = (
            f" Paper (dashed): mean of 5 runs, its times / {PAPER_SECONDS_PER_MOVE * 1e6:.1f} µs, "
            "its time per move (31.7 s for the 5.8 M moves of 77 x 77 default)."
        )
    else:
        what = "Learning time in seconds, JIT compilation excluded."
        theirs = (
            " Paper (dashed): mean of 5 runs, Python + NumPy, about 100x slower than tmaze: "
            "compare the shapes on a log axis or in moves."
        )
    text = f"{what} {made}" + (theirs if paper else "")
    if coverage:
        text += " Coverage: the mean of the runs" + (", as the paper's." if paper else ".")
    return text


def _add_caption(fig, text: str) -> None:
    fig.text(0.5, 0.01, text, ha="center", va="bottom", wrap=True, fontsize="small")


def _figure3(g, log, measure="moves"):
    fig, (ax,) = _new_figure(1)
    _work_panel(ax, "heuristics", g, log, measure)
    ax.set_title("Figure 3: heuristics, fixed initial state (Table I)")
    _add_caption(fig, caption(g, measure))
    return fig


def _figure4(g, log, measure="moves"):
    import numpy as np

    fig, (work_ax, cov_ax) = _new_figure(2)
    _work_panel(work_ax, "init", g, log, measure)
    work_ax.set_title("Learning work" if measure == "moves" else "Learning time")
    _panel(cov_ax, "init", g, "coverage_pct", "states with a path to the goal [%]", reduce=np.mean)
    cov_ax.set_title("Coverage (mean of the runs)")
    fig.suptitle("Figure 4: fixed and varied initial states (Table II)")
    _add_caption(fig, caption(g, measure, coverage=True))
    return fig


def _moves_per_cell(record) -> float:
    return record["moves"] / record["maze"]["free_cells"]


def _scale(g, log, measure="moves"):
    """Seconds and moves per cell side by side, whatever the measure."""
    fig, (time_ax, moves_ax) = _new_figure(2)
    _panel(time_ax, "scale", g, "learning_time_s", "seconds to full coverage", log)
    time_ax.set_title("Learning time")
    _panel(moves_ax, "scale", g, "moves", "moves per free cell", log, value=_moves_per_cell)
    moves_ax.set_title("Work per cell")
    fig.suptitle("Scale: perfect mazes, varied start, dead-end pruning")
    _add_caption(fig, f"tmaze: median per size, range shaded; {report.protocol_text(g)}.")
    return fig


def _generic(exp, g, log, measure="moves"):
    coverage = report.has_coverage(exp, g)
    fig, axes = _new_figure(2 if coverage else 1)
    _work_panel(axes[0], exp, g, log, measure)
    if coverage:
        _panel(axes[1], exp, g, "coverage_pct", "coverage [%]")
    fig.suptitle(f"experiment {exp}")
    _add_caption(fig, caption(g, measure, paper=False))
    return fig


_LAYOUTS = {
    "heuristics": ("figure3-heuristics", _figure3),
    "init": ("figure4-init", _figure4),
    "scale": ("scale", _scale),
}
"""Experiment -> (file name, drawing function(group, log, measure))."""


def write_figures(
    records, folder, log: bool = False, formats=FORMATS, measure: str = "moves"
) -> list[str]:
    """Write each experiment's figure into `folder` (created if missing) as PNG and SVG, each
    file atomically; returns the paths written. `measure` is "moves" (learning work, the
    default) or "time" (seconds). Experiments without a size axis (a user's maze files of their
    own shapes) get none."""
    require_matplotlib()
    import matplotlib

    io.check_output_folder(folder, "figures folder")  # a file, a dangling link: named as such
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise TmazeError(f"{folder}: cannot create the figures folder ({e.strerror})") from None
    written = []
    for exp, g in report.group_records(records).items():
        if not report.has_size_axis(g) or not report.series(g, "learning_time_s"):
            continue
        # a batch sweep's name becomes a file name: keep it to safe characters
        safe = re.sub(r"[^\w.-]+", "_", exp)
        name, draw = _LAYOUTS.get(exp, (safe, functools.partial(_generic, exp)))
        fig = draw(g, log, measure)
        for fmt in formats:
            path = os.path.join(folder, f"{name}.{fmt}")
            # SVG text stays text (searchable, editable), not outlines
            with io.atomic_open(path, "wb") as f, matplotlib.rc_context({"svg.fonttype": "none"}):
                fig.savefig(f, format=fmt, dpi=150)
            written.append(path)
    return written
