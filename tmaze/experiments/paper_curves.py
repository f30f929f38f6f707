"""The paper's own numbers: the points of its Figures 3 and 4, drawn as reference curves.

Read from the vector plots of the paper's PDF through the axis ticks (about ±0.01 s); each point
is the mean of 5 learning runs on mazes of the authors' generator (the `paper` kind), start (1, 1),
default goal. Figure 4's "reach" (the fraction of states from which the greedy path finds the goal)
is given here as a percentage, comparable with tmaze's `coverage_pct`.

The paper reports seconds only. Its learning work in moves is estimated from them at the paper's
own time per move, PAPER_SECONDS_PER_MOVE: its code, run unchanged, takes 5.8 million moves for
77 x 77 default (and 1.9 million for 55 x 55 Table II fixed), which the paper timed at 31.68 s
(and 9.84 s): 5.5 (and 5.2) microseconds per move. The same code run on another machine has that
machine's rate, not the paper's, which would put the paper's curves too high or too low.
"""

FIGURE3_SIZES = (7, 17, 27, 37, 47, 57, 67, 77)
FIGURE4_SIZES = (10, 15, 20, 25, 30, 35, 40, 45, 50, 55)

PAPER = {
    "heuristics": {
        "learning_time_s": {
            "default": (0.81, 3.74, 8.23, 11.86, 15.97, 20.17, 27.36, 31.68),
            "greedy": (0.002, 0.06, 0.33, 0.81, 1.42, 3.30, 4.94, 8.55),
            "deadend": (0.56, 3.23, 8.16, 11.44, 15.64, 19.61, 25.18, 28.72),
            "greedy-deadend": (0.001, 0.06, 0.31, 1.02, 1.57, 2.66, 4.37, 6.20),
        },
    },
    "init": {
        "learning_time_s": {
            "fixed": (0.65, 1.58, 2.21, 3.69, 4.15, 5.73, 6.52, 8.41, 8.68, 9.84),
            "varied": (0.43, 0.95, 1.28, 2.24, 2.47, 3.74, 4.32, 5.03, 5.94, 5.92),
        },
        "coverage_pct": {
            "fixed": (91.4, 99.1, 99.5, 99.1, 99.8, 99.9, 99.6, 99.9, 99.1, 99.3),
            "varied": (97.1, 99.1, 99.5, 99.7, 99.8, 99.9, 99.9, 99.9, 99.9, 99.9),
        },
    },
}
"""{experiment: {metric: {variant: values at the figure's sizes}}}: tmaze's experiment, metric
and variant names."""

SIZES = {"heuristics": FIGURE3_SIZES, "init": FIGURE4_SIZES}
"""The sizes each figure plots."""

PAPER_SECONDS_PER_MOVE = 31.68 / 5.8e6
"""The paper's machine's time per agent move (about 5.5 microseconds): Figure 3's 77 x 77 default
time over the moves its code takes for that run."""


def paper_curve(experiment: str, metric: str, variant: str):
    """(sizes, values) of the paper's curve, or None when the paper has none. `moves` is
    estimated from its times at PAPER_SECONDS_PER_MOVE."""
    if metric == "moves":
        curve = paper_curve(experiment, "learning_time_s", variant)
        if curve is None:
            return None
        return curve[0], tuple(t / PAPER_SECONDS_PER_MOVE for t in curve[1])
    values = PAPER.get(experiment, {}).get(metric, {}).get(variant)
    return None if values is None else (SIZES[experiment], values)
