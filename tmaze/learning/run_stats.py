"""A finished run's outcome, whichever engine learned it: RunStats, and finished_run, the one
place a finished run becomes one (tmaze.learning.learner's Learner, tmaze.learning.many_runs)."""

from dataclasses import dataclass, field, fields

from tmaze.core.config import LearnConfig, config_dict


@dataclass(frozen=True)
class RunStats:
    """The outcome of a run; `to_record()` gives the record's JSON names (docs/formats.md)."""

    episodes: int
    moves: int
    learning_time_s: float
    compile_time_s: float
    moves_per_s: float
    solved: bool
    path_length: int | None
    shortest_path_length: int | None
    optimal: bool
    coverage_pct: float
    pruned_actions: int
    stop_reason: str
    """budget, greedy, solved, optimal, covered, frontier_empty (frontier starts: the cells left
    cannot reach the goal), time_limit, timed_out (a packed run past its kill timer) or
    cancelled."""
    config: LearnConfig = field(repr=False)
    threads: int = 0
    """Threads actually used."""
    engine: str = "async"
    """Which engine learned it: "async" (all threads on this one run, agents racing: the result
    may depend on the threads) or "packed" (one thread, agents in turn: the same result
    anywhere)."""

    def to_record(self) -> dict:
        # shallow: every field, the config's included, is a plain value
        record = {f.name: getattr(self, f.name) for f in fields(self)}
        record["config"] = config_dict(self.config)
        record["seed"] = self.config.seed
        return record


def finished_run(
    config: LearnConfig,
    *,
    episodes: int,
    moves: int,
    learning_time_s: float,
    compile_time_s: float,
    path_length: int | None,
    shortest: int | None,
    coverage_pct: float,
    pruned: int,
    stop_reason: str,
    threads: int,
    engine: str,
) -> RunStats:
    """The one way a finished run becomes a RunStats, whichever engine ran it: `episodes` are
    those started (at most the budget); solved, optimal and moves/s follow from the rest."""
    solved = path_length is not None
    return RunStats(
        episodes=min(episodes, config.episodes),
        moves=moves,
        learning_time_s=learning_time_s,
        compile_time_s=compile_time_s,
        moves_per_s=moves / learning_time_s if learning_time_s > 0 else 0.0,
        solved=solved,
        path_length=path_length,
        shortest_path_length=shortest,
        optimal=solved and path_length == shortest,
        coverage_pct=coverage_pct,
        pruned_actions=pruned,
        stop_reason=stop_reason,
        config=config,
        threads=threads,
        engine=engine,
    )
