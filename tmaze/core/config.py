"""LearnConfig, the one source of every learning knob: its fields, presets and validation.

Each field has a docstring under it. The CLI's options (`--max-moves`), the batch spec's keys
(`max_moves`) and the record's `config` keys are generated from `dataclasses.fields(LearnConfig)`
and those docstrings, so a knob has one name and one description everywhere (CleanRL's `Args`).
"""

import ast
import functools
import inspect
import math
import numbers
import os
import textwrap
from dataclasses import dataclass, fields, replace

from tmaze.core.errors import TmazeError, did_you_mean

HEURISTICS = ("default", "greedy", "deadend", "greedy-deadend")
STARTS = ("fixed", "varied", "frontier")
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
    """Learning rate; 1 is the paper's eq. 2 (learned exactly as integer moves-to-goal), < 1 is
    eq. 1."""
    reward: float = 100.0
    """Reward on entering the goal (0 elsewhere)."""
    heuristic: str = "default"
    """default; greedy: stop once Q(start) > 0; deadend: prune dead ends; greedy-deadend: both."""
    start: str = "fixed"
    """fixed: every episode starts at the maze's start; varied: uniform over the free cells but the
    goal; frontier: a cell next to the learned region (no value yet, a valued neighbour), so the
    region grows outward from the goal (pair it with --replay); uniform once nothing is left."""
    agents: int = 0
    """Independent agents stepping in parallel over the one shared Q field; 0 = AUTO_AGENTS (8),
    the same number on every host, so a config means one run wherever it runs."""
    threads: int = 0
    """CPU threads for the kernels; 0 = all cores."""
    seed: int = 0
    """Seed of every agent's random stream (agent i gets its own stream derived from it)."""
    tie_break: str = "random"
    """Among equal Q values: random, or first (lowest action index, as the paper's code)."""
    until: str = "budget"
    """Stop rule on top of the budget: budget, solved (greedy path exists), optimal, covered
    (every cell that can reach the goal does: 100 % unless some are cut off from it); a stop rule
    without an episode budget given runs until it holds."""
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
        """Learning rate 1: Q = reward * gamma^D, D an exact integer (no underflow at any size)."""
        return self.alpha == 1.0


UNBOUNDED_EPISODES = 10**12
"""The episode budget of a run that a stop rule (`until`) ends instead: in effect none."""

PRESETS = {
    "table1": dict(episodes=10000, max_moves=100000, decay=0.0005),
    "table2": dict(episodes=5000, max_moves=50000, decay=0.001),
}
"""The paper's Table I (heuristic comparison) and Table II (fixed vs varied start)."""

CHOICES = {
    "heuristic": HEURISTICS,
    "start": STARTS,
    "tie_break": TIE_BREAKS,
    "until": UNTILS,
    "replay": REPLAYS,
}
"""The fields that take one of a few names."""

I64_MAX = 2**63 - 1
I32_MAX = 2**31 - 1
INT_RANGES = {
    # The kernels count episodes and moves in i64 (plus up to one episode per agent past the
    # budget), index agents and trails in i32, and seed with a u64.
    "episodes": (0, 2**62),
    "max_moves": (1, 2**62),
    "agents": (0, I32_MAX),
    "threads": (0, 1024),  # a thread pool this size is already far past any CPU we run on
    "seed": (0, 2**64 - 1),
    "trail_length": (2, I32_MAX),
}
"""Inclusive bounds of every int field: what the kernels' integer types hold."""


def config_fields() -> tuple[str, ...]:
    """The knob names in declaration order: CLI flags are these with `-`, spec and record keys as
    they are."""
    return tuple(f.name for f in fields(LearnConfig))


@functools.cache
def field_docs() -> dict[str, str]:
    """Each field's docstring (the string literal under it), whitespace collapsed to one line."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(LearnConfig)))
    except (OSError, TypeError):  # no source (a frozen build): the knobs still work, undocumented
        return {}
    docs, body = {}, tree.body[0].body
    for node, after in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            docs[node.target.id] = " ".join(after.value.value.split())
    return docs


@functools.cache
def _field_types() -> dict:
    return {f.name: f.type for f in fields(LearnConfig)}


def check_value(name: str, value):
    """`value` as the type of field `name` (an int for a float field becomes a float); TmazeError
    naming the knob when it has the wrong type, is not finite or is out of range."""
    kinds = _field_types()
    if name not in kinds:
        raise TmazeError(f"unknown learning option {name!r}{did_you_mean(name, kinds)}")
    kind, flag = kinds[name], name.replace("_", "-")
    if type(value) is not kind:  # (the ABC checks are slow: a sweep validates every job)
        integral = isinstance(value, numbers.Integral) and not isinstance(value, bool)
        if (
            kind is float
            and (integral or isinstance(value, numbers.Real))
            and not isinstance(value, bool)
        ):
            value = float(value)
        elif kind is int and integral:
            value = int(value)
    if type(value) is not kind:
        raise TmazeError(f"{flag} must be {kind.__name__}, not {value!r}")
    if kind is float and not math.isfinite(value):
        raise TmazeError(f"{flag} must be a finite number, not {value!r}")
    if name in INT_RANGES:
        lo, hi = INT_RANGES[name]
        if not lo <= value <= hi:
            raise TmazeError(f"{flag} must be in {lo}..{hi}, not {value}")
    if name in CHOICES and value not in CHOICES[name]:
        raise TmazeError(
            f"{flag} must be one of {', '.join(CHOICES[name])}, not {value!r}"
            f"{did_you_mean(value, CHOICES[name])}"
        )
    return value


def make_config(preset: str | None = None, **overrides) -> LearnConfig:
    """A validated LearnConfig: a named preset (table1, table2) with overrides (None = keep).

    Unknown names and wrong values raise TmazeError with one line (and a "did you mean" for a
    misspelt name), so a batch spec can be checked key by key with it."""
    values = {}
    if preset is not None:
        if not isinstance(preset, str) or preset not in PRESETS:
            raise TmazeError(
                f"unknown preset {preset!r} (choose from {', '.join(PRESETS)})"
                f"{did_you_mean(str(preset), PRESETS)}"
            )
        values.update(PRESETS[preset])
    known = config_fields()
    for key, value in overrides.items():
        if key not in known:
            raise TmazeError(f"unknown learning option {key!r}{did_you_mean(key, known)}")
        if value is not None:
            values[key] = value
    config = LearnConfig(**{k: check_value(k, v) for k, v in values.items()})
    validate(config)
    return config


def validate(config: LearnConfig) -> None:
    """Refuse wrong types, non-finite numbers and impossible combinations with one clear line."""
    for name in _field_types():
        check_value(name, getattr(config, name))
    c = config
    checks = [
        (0.0 < c.gamma < 1.0, "gamma must be in (0, 1)"),
        (0.0 <= c.eps_min <= c.eps_max <= 1.0, "need 0 <= eps-min <= eps-max <= 1"),
        (c.decay >= 0.0, "decay must be >= 0"),
        (0.0 < c.alpha <= 1.0, "alpha must be in (0, 1]"),
        (c.reward > 0.0, "reward must be > 0"),
        (c.time_limit_s >= 0.0, "time-limit-s must be >= 0"),
        (
            not (c.greedy and c.start != "fixed"),
            "the greedy heuristic needs a fixed start: it stops once Q(start) > 0",
        ),
        (
            c.replay == "off" or c.exact,
            "replay needs alpha = 1 (it is exact only for learning rate 1)",
        ),
    ]
    for ok, message in checks:
        if not ok:
            raise TmazeError(message)


AUTO_AGENTS = 8
"""What `agents = 0` means everywhere (train, tui, bench, batch, the API): a fixed number, never
taken from the host, so a config names the same run on any machine (8 fills 2 cores: with fewer,
the last long episodes of a run leave a thread idle)."""


def config_dict(config: LearnConfig) -> dict:
    """The fields as a dict: a shallow copy, for every value is plain (asdict would deep-copy each
    one, for every job and record of a sweep)."""
    return {f.name: getattr(config, f.name) for f in fields(config)}


def resolve_agents(config: LearnConfig) -> LearnConfig:
    """The config with `agents = 0` made AUTO_AGENTS: the part of `resolve` that a job's identity
    may depend on (threads are an execution setting)."""
    return config if config.agents else replace(config, agents=AUTO_AGENTS)


def resolve(config: LearnConfig) -> LearnConfig:
    """The config with automatic values made concrete, the one place they are: agents 0 =
    AUTO_AGENTS, threads 0 = all cores. Results carry this one, so a run can be repeated
    elsewhere."""
    return replace(resolve_agents(config), threads=config.threads or os.cpu_count() or 1)


def memory_needed(config: LearnConfig, cells: int) -> int:
    """Bytes a run of a maze of `cells` cells holds at its peak: the maze, the engine's values,
    masks, start list, greedy path, frontier and agents, and beside them the BFS of the shortest
    path or, in float mode, the numpy reading of coverage."""
    c = resolve(config)
    # values, the mask and the one pruning started from (a live view's), the start list, the
    # greedy path
    engine = 4 * (4 if c.exact else 8) + 1 + 1 + 4 + 4
    frontier = 1 + 4 if c.start == "frontier" else 0  # a state byte and a buffer slot a cell
    # a big maze's walk: a bit a cell (rounded up) and a queue of fixed size; from
    # reach.CHILD_BFS_CELLS up in a child process, which gets a copy of the bits
    bfs = 1
    # float mode reads coverage through numpy (the result does, at least once): float64 copies
    # and scores of every action, greedy actions and successors, beside the engine (90 bytes a
    # cell measured)
    readings = 0 if c.exact else 96
    per_cell = 1 + engine + frontier + max(bfs, readings)  # the maze's grid first
    per_agent = 5 * 4 + 2 * 8 + 8 + 8 + 4 * (c.trail_length if c.replay != "off" else 1)
    return cells * per_cell + c.agents * per_agent


def available_memory() -> int | None:
    """Bytes of memory the machine can still give (MemAvailable; else physical), None if unknown."""
    try:
        with open("/proc/meminfo", "rb") as f:
            for line in f:
                if line.startswith(b"MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None


def check_memory(config: LearnConfig, cells: int) -> None:
    """Refuse (TmazeError) a run whose agents x trail length x cells would not fit in memory."""
    need, have = memory_needed(config, cells), available_memory()
    if have is not None and need > have:
        c = resolve(config)
        trails = f" with trails of {c.trail_length} moves" if c.replay != "off" else ""
        raise TmazeError(
            f"{c.agents} agents{trails} on {cells} cells need {need / 2**30:.1f} GiB; the machine "
            f"has {have / 2**30:.1f} GiB available"
        )
