"""Side-panel widgets: the status line and the numbers of a run, formatted from the learner's
Progress and RunStats."""

import re
from dataclasses import dataclass
from pathlib import Path

from rich.text import Text
from textual.widgets import Static

from tmaze.core.config import UNBOUNDED_EPISODES, LearnConfig
from tmaze.learning.learner import Progress, RunStats

LABEL_STYLE = "bold #6b7089"
GOOD, BAD = "bold #4ac16d", "#ff3e7f"


def si(number: float) -> str:
    """12345678 -> '12.3 M' (moves and rates stay short)."""
    for factor, suffix in ((1e9, " G"), (1e6, " M"), (1e3, " k")):
        if abs(number) >= factor:
            return f"{number / factor:.1f}{suffix}"
    return f"{number:.0f}"


def maze_name(source: str) -> str:
    """A file's name, or a generated maze's kind and seed (its size is in the maze box's title)."""
    if source.startswith("generated:"):
        parts = source.split(":")[1:]
        return " ".join(p.replace("=", " ") for p in parts if not re.fullmatch(r"\d+x\d+", p))
    return Path(source).name


@dataclass(frozen=True)
class RunView:
    """Everything the stats panel shows about the run, as the app knows it."""

    config: LearnConfig
    progress: Progress | None
    result: RunStats | None
    shortest: int | None
    """BFS optimum, once the worker has computed it."""
    agents: int
    """Agents actually used (0: not known yet)."""
    speed: str
    maze: str
    show_timings: bool = True


def stats_text(run: RunView) -> Text:
    """The numbers of the run, one per line: the RunStats's once finished, else the last
    Progress's."""
    c, p, r = run.config, run.progress, run.result
    text = Text()

    def row(key: str, value: str, style: str = "") -> None:
        text.append(f"{key:<11}", style=LABEL_STYLE)
        text.append(value + "\n", style=style)

    def pick(result_value, progress_value, default):
        return result_value if r else (progress_value if p else default)

    budget = f"/ {c.episodes}" if c.episodes < UNBOUNDED_EPISODES else f"(until {c.until})"
    row("episode", f"{pick(r and r.episodes, p and p.episode, 0)} {budget}")
    row("epsilon", f"{p.epsilon:.3f}" if p else "-")
    row("moves", si(pick(r and r.moves, p and p.moves, 0)))
    if run.show_timings:
        row("moves/s", si(pick(r and r.moves_per_s, p and p.moves_per_s, 0.0)))
        row("elapsed", f"{pick(r and r.learning_time_s, p and p.elapsed_s, 0.0):.1f} s")
    solved = pick(r and r.solved, p and p.solved, False)
    row("solved", "yes" if solved else "no", GOOD if solved else BAD)
    row(
        "path",
        path_text(
            pick(r and r.path_length, p and p.path_length, None),
            r.shortest_path_length if r else run.shortest,
        ),
    )
    row("pruned", f"{pick(r and r.pruned_actions, p and p.pruned_actions, 0)} actions")
    coverage = pick(r and r.coverage_pct, p and p.coverage_pct, None)
    row("coverage", "-" if coverage is None else f"{coverage:.1f} %  ({c.start} start)")
    text.append("\n")
    row("heuristic", c.heuristic)
    row("start", c.start)
    row("agents", str(run.agents or c.agents) if (run.agents or c.agents) else "auto")
    row("speed", run.speed)
    row("maze", run.maze)
    if r:
        row("stopped", r.stop_reason)
    text.rstrip()
    return text


def path_text(path: int | None, optimum: int | None) -> str:
    """'57 (optimum 55)  +2', '55 (optimum 55)  optimal', '- (optimum ?)'."""
    shown = "-" if path is None else str(path)
    if optimum is None:
        return f"{shown} (optimum ?)"
    verdict = ""
    if path is not None:
        verdict = "  optimal" if path == optimum else f"  +{path - optimum}"
    return f"{shown} (optimum {optimum}){verdict}"


def summary(source: str, result: RunStats | None) -> str:
    """One line about a finished run (printed by `tmaze tui` after the screen closes)."""
    r = result
    if r is None:
        return f"{source}: no finished run"
    path = "no path" if r.path_length is None else f"path {r.path_length}"
    c = r.config
    return (
        f"{source}: {r.stop_reason} after {r.episodes} episodes, {r.moves} moves, {path} "
        f"(optimum {r.shortest_path_length}), coverage {r.coverage_pct:.1f} %, "
        f"{r.pruned_actions} pruned actions ({c.heuristic}, {c.start} start)"
    )


STATES = {
    # state: (text, style)
    "running": ("▶ learning", "bold #4ac16d"),
    "paused": ("⏸ paused (space: run, s: step)", "bold #ff9f1c"),
    "done": ("■ done", "bold #00e5ff"),
    "error": ("✖ error (r: restart)", "bold #ff3e7f"),
    "loading": ("⧗ {}", "bold #ff9f1c"),
}


class StatusLine(Static):
    """One line: learning, paused, done, error, or what is loading."""

    DEFAULT_CSS = "StatusLine { height: 1; padding: 0 1; text-style: bold; }"

    def show(self, state: str, detail: str = "") -> None:
        text, style = STATES[state]
        self.update(Text(text.format(detail), style=style))


class Stats(Static):
    """The numbers of the run, one per line."""

    DEFAULT_CSS = """
    Stats {
        height: auto;
        padding: 0 1;
    }
    """

    _shape: tuple[int, int] | None = None

    def show(self, run: RunView) -> None:
        text = stats_text(run)
        # A layout pass renders every widget of the screen again: only when
        # the text's shape, so its height where lines wrap, may have changed.
        lines = text.plain.split("\n")
        shape = (len(lines), max(len(line) for line in lines))
        self.update(text, layout=shape != self._shape)
        self._shape = shape
