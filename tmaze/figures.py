"""Figure files (PNG and SVG, drawn by matplotlib) of result records, in the paper's layout.

One figure per experiment found in the records:

* `figure3-heuristics`: learning time against maze size, one curve per heuristic (Figure 3);
* `figure4-init`: learning time and coverage against size, fixed against varied start, side by
  side (Figure 4);
* `scale`: seconds to full coverage and moves per free cell against size;
* any other experiment (a batch sweep): learning time (and coverage) against size per variant.

Each curve is the median over repeats with the range shaded; where the paper has numbers
(tmaze.paper_figures) they are drawn dashed in the same colour. `log` puts time (and moves) on a
log scale. matplotlib is the optional extra `plot`; it draws through its Agg canvas, no display
needed.
"""

import functools
import os
import re

from tmaze import io, report
from tmaze.errors import TmazeError
from tmaze.paper_figures import paper_curve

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
    """A matplotlib Figure on an Agg canvas (no pyplot: no global state, no display), its axes."""
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4 * panels, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, [fig.add_subplot(1, panels, i + 1) for i in range(panels)]


def _panel(ax, exp, g, metric, ylabel, log=False, value=None, paper=True):
    """One axes: the median of `metric` (or `value(record)`) per size and variant, its range
    shaded, the paper's curve dashed beside it."""
    import numpy as np

    lows = {v: ys for v, _, ys in report.series(g, metric, value=value, reduce=np.min)}
    highs = {v: ys for v, _, ys in report.series(g, metric, value=value, reduce=np.max)}
    for variant, xs, ys in report.series(g, metric, value=value):
        (line,) = ax.plot(xs, ys, marker="o", markersize=4, label=variant)
        if len(xs) > 1:
            ax.fill_between(xs, lows[variant], highs[variant], color=line.get_color(), alpha=0.15)
        ref = paper_curve(exp, metric, variant) if paper else None
        if ref is not None:
            ax.plot(
                *ref,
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


def _figure3(g, log):
    fig, (ax,) = _new_figure(1)
    _panel(ax, "heuristics", g, "learning_time_s", "learning time [s]", log)
    ax.set_title("Learning time by heuristic, fixed initial state (Table I)")
    return fig


def _figure4(g, log):
    fig, (time_ax, cov_ax) = _new_figure(2)
    _panel(time_ax, "init", g, "learning_time_s", "learning time [s]", log)
    time_ax.set_title("Learning time")
    _panel(cov_ax, "init", g, "coverage_pct", "states with a path to the goal [%]")
    cov_ax.set_title("Coverage")
    fig.suptitle("Learning with fixed and varied initial states (Table II)")
    return fig


def _moves_per_cell(record) -> float:
    return record["moves"] / record["maze"]["free_cells"]


def _scale(g, log):
    fig, (time_ax, moves_ax) = _new_figure(2)
    _panel(time_ax, "scale", g, "learning_time_s", "seconds to full coverage", log)
    time_ax.set_title("Learning time")
    _panel(moves_ax, "scale", g, "moves", "moves per free cell", log, value=_moves_per_cell)
    moves_ax.set_title("Work per cell")
    fig.suptitle("Scale: perfect mazes, varied start, dead-end pruning")
    return fig


def _generic(exp, g, log):
    coverage = report.has_coverage(exp, g)
    fig, axes = _new_figure(2 if coverage else 1)
    _panel(axes[0], exp, g, "learning_time_s", "learning time [s]", log)
    if coverage:
        _panel(axes[1], exp, g, "coverage_pct", "coverage [%]")
    fig.suptitle(f"experiment {exp}")
    return fig


_LAYOUTS = {
    "heuristics": ("figure3-heuristics", _figure3),
    "init": ("figure4-init", _figure4),
    "scale": ("scale", _scale),
}
"""Experiment -> (file name, drawing function(group, log))."""


def write_figures(records, folder, log: bool = False, formats=FORMATS) -> list[str]:
    """Write each experiment's figure into `folder` (created if missing) as PNG and SVG, each
    file atomically; returns the paths written. Experiments without a size axis (a user's maze
    files of their own shapes) get none."""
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
        fig = draw(g, log)
        for fmt in formats:
            path = os.path.join(folder, f"{name}.{fmt}")
            # SVG text stays text (searchable, editable), not outlines
            with io.atomic_open(path, "wb") as f, matplotlib.rc_context({"svg.fonttype": "none"}):
                fig.savefig(f, format=fmt, dpi=150)
            written.append(path)
    return written
