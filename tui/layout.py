"""Where the maze and the side panel go: the maze first.

The maze box gets the width its best scale needs (computed as if the panel were at its narrowest)
and at least half the screen; the panel takes what is left, up to SIDE_MAX columns. When less than
SIDE_MIN columns are left, the panel moves below the maze. The plots show only when the panel has
room for them under the numbers.
"""

from collections.abc import Callable
from typing import NamedTuple

from textual.geometry import Size

SIDE_MAX = 44
SIDE_MIN = 30
BORDER = 2
FOOTER = 1
NUMBERS_ROWS = 19
"""Status line, progress bar and the stats: what the panel shows before the plots."""
PLOT_MIN_ROWS = 7
BELOW_MIN_ROWS = 6


class Layout(NamedTuple):
    side_width: int
    """Columns of the panel beside the maze (0: hidden or below)."""
    below: bool = False
    side_height: int = 0
    """Rows of the panel below the maze."""
    plots: bool = False


def plan_layout(
    width: int,
    height: int,
    needed: Callable[[int, int], Size],
    *,
    panel: bool = True,
    plots: bool = True,
) -> Layout:
    """The layout of a width x height screen; needed(cols, rows) is the maze's content size at the
    scale it gets in cols x rows."""
    rows = height - FOOTER
    if not panel:
        return Layout(0)
    box = needed(width - SIDE_MIN - BORDER, rows - BORDER).width + BORDER
    side = min(SIDE_MAX, width - max(box, width // 2))
    if side >= SIDE_MIN:
        return Layout(side, plots=plots and rows - NUMBERS_ROWS >= 2 * PLOT_MIN_ROWS)
    maze_rows = needed(width - BORDER, rows - BORDER - BELOW_MIN_ROWS).height + BORDER
    side_height = max(BELOW_MIN_ROWS, min(rows - maze_rows, rows // 2))
    return Layout(
        0,
        below=True,
        side_height=side_height,
        plots=plots and side_height - NUMBERS_ROWS >= 2 * PLOT_MIN_ROWS,
    )
