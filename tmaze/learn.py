"""Learning: LearnConfig (the paper's parameters), the Learner's episode loop around the kernels, stop
rules and progress events.

A Learner is driven through its generator `run()`: it yields a Progress after every chunk of moves
(a chunk lasts about `chunk_s` wall seconds), so a caller pauses by not asking for the next event,
steps by asking for one, and cancels with `cancel()` (the generator then ends after the current chunk).
When `run()` is exhausted, `result()` holds the final Result.
"""

from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from tmaze.errors import TmazeError

HEURISTICS = ("default", "greedy", "deadend", "greedy-deadend")
STARTS = ("fixed", "varied")
TIE_BREAKS = ("random", "first")
UNTILS = ("budget", "solved", "optimal", "covered")
REPLAYS = ("off", "trail", "respawn")


@dataclass(frozen=True)
class LearnConfig:
    """Every knob of a learning run. Defaults are the paper's Table I."""

    episodes: int = 10000
    """Episode budget, exact whatever the agent count."""
    max_moves: int = 100000
    """Moves after which an episode ends without reaching the goal."""
    gamma: float = 0.9
    """Discount factor, 0 < gamma < 1."""
    eps_max: float = 1.0
    """Epsilon at episode 0."""
    eps_min: float = 0.05
    """Epsilon the exponential decay tends to."""
    decay: float = 0.0005
    """epsilon(e) = eps_min + (eps_max - eps_min) * exp(-decay * e), e the global episode index."""
    alpha: float = 1.0
    """Learning rate; 1 is the paper's eq. 2 (learned exactly as integer moves-to-goal), < 1 is eq. 1."""
    reward: float = 100.0
    """Reward on entering the goal (0 elsewhere)."""
    heuristic: str = "default"
    """default, greedy (stop once Q(start) > 0), deadend (prune dead ends), greedy-deadend."""
    start: str = "fixed"
    """fixed: every episode starts at the maze's start; varied: uniform over free cells but the goal."""
    agents: int = 8
    """Independent agents stepping in parallel over the one shared Q field."""
    threads: int = 0
    """CPU threads for the kernels; 0 = all cores."""
    seed: int = 0
    """Seed of every agent's random stream (agent i gets its own stream derived from it)."""
    tie_break: str = "random"
    """Among equal Q values: random, or first (lowest action index, as the paper's code)."""
    until: str = "budget"
    """Stop rule on top of the budget: budget, solved (greedy path exists), optimal, covered (100 %)."""
    time_limit_s: float = 0.0
    """Stop after this many seconds of learning; 0 = no limit."""
    replay: str = "off"
    """off (the paper); trail: replay an agent's recent moves backwards on reaching a valued cell;
    respawn: trail, and the episode ends there (the next one starts elsewhere)."""
    trail_length: int = 4096
    """Moves an agent remembers for replay."""

    @property
    def greedy(self) -> bool:
        return self.heuristic in ("greedy", "greedy-deadend")

    @property
    def deadend(self) -> bool:
        return self.heuristic in ("deadend", "greedy-deadend")

    @property
    def exact(self) -> bool:
        """Learning rate 1: Q = reward * gamma^D with D an exact integer (no underflow at any size)."""
        return self.alpha == 1.0


PRESETS = {
    "table1": dict(episodes=10000, max_moves=100000, decay=0.0005),
    "table2": dict(episodes=5000, max_moves=50000, decay=0.001),
}
"""The paper's Table I (heuristic comparison) and Table II (fixed vs varied start)."""


def make_config(preset: str | None = None, **overrides) -> LearnConfig:
    """A validated LearnConfig: a named preset (table1, table2) with overrides (None = keep)."""
    values = {}
    if preset is not None:
        if preset not in PRESETS:
            raise TmazeError(f"unknown preset {preset!r} (choose from {', '.join(PRESETS)})")
        values.update(PRESETS[preset])
    known = {f.name for f in fields(LearnConfig)}
    for key, value in overrides.items():
        if key not in known:
            raise TmazeError(f"unknown learning option {key!r}")
        if value is not None:
            values[key] = value
    config = LearnConfig(**values)
    validate(config)
    return config


def validate(config: LearnConfig) -> None:
    """Refuse impossible combinations with one clear line (TmazeError)."""
    c = config
    checks = [
        (c.heuristic in HEURISTICS, f"heuristic must be one of {', '.join(HEURISTICS)}"),
        (c.start in STARTS, f"start must be one of {', '.join(STARTS)}"),
        (c.tie_break in TIE_BREAKS, f"tie-break must be one of {', '.join(TIE_BREAKS)}"),
        (c.until in UNTILS, f"until must be one of {', '.join(UNTILS)}"),
        (c.replay in REPLAYS, f"replay must be one of {', '.join(REPLAYS)}"),
        (c.episodes >= 0, "episodes must be >= 0"),
        (c.max_moves >= 1, "max-moves must be >= 1"),
        (0.0 < c.gamma < 1.0, "gamma must be in (0, 1)"),
        (0.0 <= c.eps_min <= c.eps_max <= 1.0, "need 0 <= eps-min <= eps-max <= 1"),
        (c.decay >= 0.0, "decay must be >= 0"),
        (0.0 < c.alpha <= 1.0, "alpha must be in (0, 1]"),
        (c.reward > 0.0, "reward must be > 0"),
        (c.agents >= 1, "agents must be >= 1"),
        (c.threads >= 0, "threads must be >= 0 (0 = all cores)"),
        (c.seed >= 0, "seed must be >= 0"),
        (c.time_limit_s >= 0.0, "time-limit must be >= 0"),
        (c.trail_length >= 2, "trail-length must be >= 2"),
        (not (c.greedy and c.start == "varied"),
         "the greedy heuristic needs a fixed start: it stops once Q(start) > 0"),
        (c.replay == "off" or c.exact, "replay needs alpha = 1 (it is exact only for learning rate 1)"),
    ]
    for ok, message in checks:
        if not ok:
            raise TmazeError(message)


@dataclass(frozen=True)
class Snapshot:
    """Numpy copies of the learner's state, for a UI. Never Taichi objects."""

    agents: np.ndarray
    """(N, 2) int32 row, col of every agent still in an episode."""
    value: np.ndarray
    """(H, W) float64 max Q over the available actions (0 where nothing is known)."""
    mask: np.ndarray
    """(H, W) uint8 bits of the actions still available (bit a: action a = up, down, left, right)."""
    pruned: np.ndarray
    """(H, W) bool: cells that dead-end pruning cut off (some action into them was removed)."""
    greedy_path: list
    """Cells (r, c) of the greedy path from the start (ends at the goal when solved)."""


@dataclass(frozen=True)
class Progress:
    """What the learner reports after each chunk."""

    episode: int
    """Episodes started so far (global episode counter)."""
    episodes_total: int
    moves: int
    elapsed_s: float
    """Learning seconds so far (compilation excluded)."""
    moves_per_s: float
    epsilon: float
    """Epsilon of the newest episode."""
    solved: bool
    """Q(start) has a value: the greedy path from the start reaches the goal."""
    pruned_actions: int
    coverage_pct: float | None = None
    """Only when asked for (`run(coverage=True)`)."""
    path_length: int | None = None
    """Greedy path length from the start, when solved and coverage was asked for."""
    snapshot: Snapshot | None = None
    done: bool = False


@dataclass(frozen=True)
class Result:
    """The outcome of a run; `to_record()` gives the JSON names of DESIGN.md."""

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
    """budget, greedy, solved, optimal, covered, time_limit or cancelled."""
    config: LearnConfig = field(repr=False)
    threads: int = 0
    """Threads actually used."""

    def to_record(self) -> dict:
        record = asdict(self)
        record["config"] = asdict(self.config)
        record["seed"] = self.config.seed
        return record


__all__ = ["LearnConfig", "PRESETS", "make_config", "validate", "Snapshot", "Progress", "Result",
           "Learner", "replace"]


class Learner:
    """Learns one maze with one config. Construct, iterate `run()`, read `result()`.

    Interface (implementation lands with the engine issue):
      Learner(maze, config)
      run(chunk_s=0.05, coverage=False, snapshot=False) -> Iterator[Progress]   (last one has done=True)
      cancel()            ask run() to stop after the current chunk (stop_reason "cancelled")
      result() -> Result  after run() is exhausted (partial if cancelled)
      policy() -> Policy  numpy copies of the learned Q / moves-to-goal and mask (tmaze.policy)
    """
