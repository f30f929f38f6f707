"""The cell inspector: what the agents have learned at one cell, and the panel that shows it.

`inspect` reads a Learner (its values, mask and the greedy path from the cell) on the thread that
runs it, or on the UI thread once the run has ended; the app's frames carry the result. The values
are the engine's own (`Learner.values()`): D, the moves to the goal after the action, in exact mode,
Q otherwise.
"""

from dataclasses import dataclass

import numpy as np
from rich.text import Text
from textual.widgets import Static

from tmaze.core import metrics
from tmaze.core.maze import Action, Maze
from tmaze.core.metrics import UNKNOWN
from tui.maze_view import MazeView
from tui.widgets import BAD, GOOD, LABEL_STYLE

ACTION_NAMES = tuple(a.name.lower() for a in Action)  # up, down, left, right


@dataclass(frozen=True, eq=False)  # compared by identity: a frame's rows are made for one
class CellInfo:
    cell: tuple[int, int]
    block: tuple[int, int, int, int] | None
    """(first row, last row, first column, last column) of the cells the cursor stands for on a
    scaled-down maze, else None."""
    free: bool
    distance: int | None
    """BFS moves to the goal; None for a wall or a cell that cannot reach it."""
    exact: bool
    values: tuple | None
    """The four actions' values in the engine's encoding (None before learning starts)."""
    states: tuple[str, ...]
    """Per action: wall, pruned or available."""
    path: np.ndarray | None
    """(L, 2) greedy path from the cell (None before learning starts or on a wall)."""
    reaches_goal: bool = False

    @property
    def path_moves(self) -> int | None:
        """Moves of the greedy path when it reaches the goal, else None."""
        if self.path is None or not len(self.path):
            return None
        return len(self.path) - 1 if self.reaches_goal else None


def action_states(maze: Maze, cell: tuple[int, int], mask: int | None) -> tuple[str, ...]:
    """wall (off the grid or into a wall), pruned (dead-end pruning removed it) or available."""
    r, c = cell
    states = []
    for a in Action:
        dr, dc = a.offset
        rr, cc = r + dr, c + dc
        open_ = (
            maze.grid[r, c] != 0
            and 0 <= rr < maze.height
            and 0 <= cc < maze.width
            and maze.grid[rr, cc] != 0
        )
        if not open_:
            states.append("wall")
        elif mask is not None and not (mask >> a) & 1:
            states.append("pruned")
        else:
            states.append("available")
    return tuple(states)


def block_of(maze: Maze, cell: tuple[int, int], shrink: int) -> tuple[int, int, int, int] | None:
    if shrink <= 1:
        return None
    r0, c0 = cell[0] - cell[0] % shrink, cell[1] - cell[1] % shrink
    return (r0, min(r0 + shrink, maze.height) - 1, c0, min(c0 + shrink, maze.width) - 1)


def cell_in_block(maze: Maze, cell: tuple[int, int], shrink: int) -> tuple[int, int]:
    """The cell the cursor shows in its block: the first open one (row by row), else the block's
    first cell."""
    block = block_of(maze, cell, shrink)
    if block is None:
        return cell
    r0, r1, c0, c1 = block
    free = np.argwhere(maze.grid[r0 : r1 + 1, c0 : c1 + 1] != 0)
    if not len(free):
        return (r0, c0)
    return (r0 + int(free[0][0]), c0 + int(free[0][1]))


def inspect(
    maze: Maze,
    cell: tuple[int, int],
    *,
    learner=None,
    distances: np.ndarray | None = None,
    shrink: int = 1,
) -> CellInfo:
    """What is known at `cell` (already the block's shown cell on a scaled-down maze). learner:
    a started Learner, or None; distances: the maze's BFS distances (metrics.bfs_distances)."""
    r, c = cell
    free = bool(maze.grid[r, c] != 0)
    distance = None
    if distances is not None and free and distances[r, c] >= 0:
        distance = int(distances[r, c])
    values = path = mask = None
    exact = False
    if learner is not None:
        try:
            values = tuple(learner.values()[r, c].tolist())
            mask = int(learner.mask()[r, c])
            exact = learner.exact
            if free:
                path = learner.greedy_path_from(cell)
        except RuntimeError:  # not started yet
            values = path = mask = None
    reaches = path is not None and len(path) > 0 and tuple(path[-1]) == tuple(maze.goal)
    return CellInfo(
        cell=cell,
        block=block_of(maze, cell, shrink),
        free=free,
        distance=distance,
        exact=exact,
        values=values,
        states=action_states(maze, cell, mask),
        path=path,
        reaches_goal=reaches,
    )


def value_text(value, exact: bool) -> str:
    """D as an integer, Q to 4 digits, '-' where nothing is learned."""
    if value is None:
        return "-"
    if exact:
        return "-" if value >= UNKNOWN else str(int(value))
    return "-" if value <= 0 else f"{value:.4g}"


def inspector_text(info: CellInfo | None) -> Text:
    text = Text()

    def row(key: str, value: str, style: str = "") -> None:
        text.append(f"{key:<13}", style=LABEL_STYLE)
        text.append(value + "\n", style=style)

    if info is None:
        text.append("no cell", style=LABEL_STYLE)
        return text
    r, c = info.cell
    row("cell", f"({r}, {c})")
    if info.block is not None:
        r0, r1, c0, c1 = info.block
        row("block", f"rows {r0}-{r1}, cols {c0}-{c1}")
    if not info.free:
        row("BFS distance", "- (a wall)")
    else:
        row("BFS distance", "unreachable" if info.distance is None else str(info.distance))
    if info.path is None:
        row("greedy path", "-")
    elif info.path_moves is None:
        row("greedy path", f"{len(info.path) - 1} moves, does not reach the goal", BAD)
    else:
        moves = info.path_moves
        if info.distance is None:
            verdict, style = "", ""
        elif moves == info.distance:
            verdict, style = "  optimal", GOOD
        else:
            verdict, style = f"  +{moves - info.distance} (BFS {info.distance})", BAD
        row("greedy path", f"{moves} moves{verdict}", style)
    text.append("\n")
    kind = "D" if info.exact else "Q"
    text.append(f"{'action':<8}{kind + ' value':<10}state\n", style=LABEL_STYLE)
    values = info.values or (None,) * 4
    for name, value, state in zip(ACTION_NAMES, values, info.states, strict=True):
        shown = value_text(value, info.exact) if state != "wall" else "-"
        style = {"available": "", "pruned": "#ff9f1c", "wall": "#6b7089"}[state]
        text.append(f"{name:<8}{shown:<10}", style="bold")
        text.append(state + "\n", style=style)
    text.append("\narrows move, click picks, c or esc leaves", style=LABEL_STYLE)
    return text


class Inspector(Static):
    """The inspected cell's numbers (shown instead of the run's while inspecting)."""

    DEFAULT_CSS = """
    Inspector {
        height: auto;
        padding: 0 1;
    }
    """

    def show(self, info: CellInfo | None) -> None:
        self.update(inspector_text(info))


class InspectorKeys:
    """The app's side of the inspector (mixed into TmazeApp): the cursor's keys and click, and
    where the cell's numbers are read. Uses the app's maze, view, inspector, stats, control,
    learner and state."""

    def distances(self, maze: Maze):
        """The maze's BFS distances to the goal, computed once per maze (on either thread)."""
        known = self._distances
        if known is None or known[0] is not maze:
            known = self._distances = (maze, metrics.bfs_distances(maze.grid, maze.goal))
        return known[1]

    def inspect_now(self, cell: tuple[int, int], learner=None) -> CellInfo:
        """The CellInfo of `cell` (learner: read on the thread that runs it, or after the run)."""
        return inspect(
            self.maze,
            cell,
            learner=learner,
            distances=self.distances(self.maze),
            shrink=self.view.scale.shrink,
        )

    def show_inspection(self, info: CellInfo | None, redraw: bool = True) -> None:
        self.inspection = info
        self.inspector.show(info)
        if redraw:
            self.view.set_inspection(info)

    def set_cursor(self, cell: tuple[int, int] | None) -> None:
        """Inspect `cell` (None: leave the inspector). The panel and the drawing follow at once
        with what needs no learner; the values come from the worker's next frame, or from the
        learner here once its run has ended (no thread runs it then)."""
        if cell is not None:
            cell = cell_in_block(self.maze, cell, self.view.scale.shrink)
        self.inspect_cell = cell
        inspecting = cell is not None
        self.inspector.display = inspecting
        self.stats.display = not inspecting
        if not inspecting:
            self.show_inspection(None)
            return
        ended = self.state in ("done", "error")
        self.show_inspection(self.inspect_now(cell, self.learner if ended else None))
        if not ended:
            self.control.refresh()

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        if action in ("move_cursor", "leave_inspector"):
            return self.inspect_cell is not None
        return True

    def action_inspect(self) -> None:
        if self.inspect_cell is None:
            self.set_cursor(self.maze.start)
        else:
            self.set_cursor(None)

    def action_leave_inspector(self) -> None:
        self.set_cursor(None)

    def action_move_cursor(self, dr: int, dc: int) -> None:
        if self.inspect_cell is None:
            return
        step = self.view.scale.shrink  # one dot of a scaled-down maze
        r, c = self.inspect_cell
        r = min(max(r - r % step + dr * step, 0), self.maze.height - 1)
        c = min(max(c - c % step + dc * step, 0), self.maze.width - 1)
        self.set_cursor((r, c))

    def on_maze_view_cell_clicked(self, message: MazeView.CellClicked) -> None:
        self.set_cursor(message.cell)
