"""The asynchronous engine: N agents over one shared value array and mask, all threads on one run.

Every array is a numpy array owned by the Engine and passed to the kernels (zero-copy on the CPU);
callers get copies. Taichi is imported and initialised when the first Engine is made.
"""

import contextlib
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from tmaze.core.metrics import MASK_BITS, initial_mask, scores
from tmaze.engine import pages, readings, runtime
from tmaze.engine.frontier import Frontier, start_frontier
from tmaze.engine.layout import (
    AGENT_I32_COLUMNS,
    AGENT_I64_COLUMNS,
    ALPHA,
    AT_MAX_MOVES,
    CELLS,
    CLAIM_END,
    CLAIM_NEXT,
    DECAY,
    EPISODES,
    EPISODES_ENDED,
    EPS_MAX,
    EPS_MIN,
    FINISHED,
    FLOAT_WALL,
    FRONTIER_LEN,
    GAMMA,
    GOAL,
    IN_EPISODE,
    MAX_MOVES,
    MOVES,
    N_AGENTS,
    N_STARTS,
    NEXT_EPISODE,
    PHASE,
    POS,
    PRUNED,
    QUANTUM,
    REACHED_GOAL,
    REWARD,
    RNG,
    RUN_F64_COLUMNS,
    RUN_I32_COLUMNS,
    RUN_I64_COLUMNS,
    START,
    START_MODE,
    START_MODES,
    STOP,
    STRIDE,
    TRAIL_K,
    UNLEARNED,
    WALL,
    WIDTH,
    WORKER_COLUMNS,
    WORKERS,
    Compiled,
    reported,
    worker_column,
)


@dataclass(frozen=True)
class EngineParams:
    """The engine's knobs (tmaze.core.config.LearnConfig documents their meaning)."""

    agents: int
    threads: int
    seed: int
    episodes: int
    max_moves: int
    gamma: float
    alpha: float
    reward: float
    eps_min: float
    eps_max: float
    decay: float
    deadend: bool = False
    greedy: bool = False
    start_mode: str = "fixed"
    """One of layout.START_MODES."""
    tie_first: bool = False
    replay: bool = False
    respawn: bool = False
    trail_length: int = 2

    @property
    def exact(self) -> bool:
        """Learning rate 1: values are exact integer moves-to-goal D."""
        return self.alpha == 1.0


@dataclass(frozen=True)
class EngineStats:
    """The engine's counters after the last chunk."""

    episodes_claimed: int
    """Episodes started (the global episode counter; may pass the budget by the agents' claims)."""
    moves: int
    episodes_ended: int
    reached_goal: int
    at_max_moves: int
    pruned: int
    """Actions removed by dead-end pruning."""
    stopped: bool
    """The greedy heuristic stopped the run."""
    running: int
    """Agents with episodes left to run."""

    @property
    def finished(self) -> bool:
        """No agent has an episode left to run."""
        return self.running == 0


class Engine:
    """The Taichi side of one learning run: arrays, kernels, and chunked stepping.

    grid: (H, W) uint8, 1 = free; start, goal: cell indices r * W + c. Boolean params and the start
    mode are compile-time: each combination is compiled once per process (and cached on disk).
    """

    def __init__(self, grid, start: int, goal: int, params: EngineParams, *, load=True):
        """load: load the kernels first, on a stand-in maze of two cells (False: the stand-in)."""
        if params.start_mode not in START_MODES:
            raise ValueError(f"start_mode must be one of {START_MODES}")
        p = self.params = params
        self._workers = workers(p, grid.size)
        # The arrays are whole-maze numpy work, which lets other threads run; Taichi's start and
        # the loading of the kernels hold the GIL. A thread builds the arrays meanwhile, and the
        # kernels load on a stand-in's arrays (kernels over ndarrays compile once for all shapes).
        # Each of the thread's numpy calls waits for the GIL, which Taichi's frontend (Python)
        # hands over once a switch interval: a shorter one meanwhile keeps those waits short.
        with _short_switch_interval(), ThreadPoolExecutor(1) as pool:
            building = pool.submit(_initial_arrays, grid, start, goal, p, self._workers)
            runtime.init(p.threads)
            from tmaze.engine import advance  # after init: it uses taichi

            if load:
                Engine(_STAND_IN_GRID, 0, 1, p, load=False).compile()
            arrays = building.result()
        self._advance = advance.advance
        self.width, self.start, self.goal = grid.shape[1], start, goal
        self.exact = p.exact
        frontier = p.start_mode == "frontier"
        self._mask, self._grid, self._initial_mask = arrays["mask"], grid, None
        self._value = arrays["value"]
        self._lists, self._seen = arrays["lists"], arrays["seen"]
        self._agent_i32, self._agent_i64 = arrays["agent_i32"], arrays["agent_i64"]
        self._trail = arrays["trail"]
        self._run_i32, self._run_i64, self._run_f64 = (arrays[n] for n in RUN_TABLES)
        self._run_i32[0, WORKERS] = self._workers
        n_starts = int(self._run_i32[0, N_STARTS])
        self._frontier = Frontier(
            self._seen, self._lists[n_starts:], self._run_i64[0], STRIDE, frontier, self._workers
        )
        self._control = np.zeros(1, np.int64)
        self._path = None
        self._compiled = Compiled(
            exact=self.exact,
            stride=STRIDE,
            deadend=p.deadend,
            greedy=p.greedy,
            start_mode=START_MODES.index(p.start_mode),
            tie_first=p.tie_first,
            replay=p.replay,
            respawn=p.respawn,
            track=frontier,
        )

    turn_moves = QUANTUM
    """Moves of an agent's turn before the next agent of its worker moves: a chunk of whole turns
    ends where a packed run's round does, so a one-worker run is the packed run, move for move
    (but for the greedy heuristic's stop, seen a few moves later)."""

    def run_chunk(self, moves_per_agent: int) -> None:
        """Advance every agent by up to `moves_per_agent` moves (0 compiles and does nothing)."""
        self._control[0] = moves_per_agent
        self._advance(
            self._value,
            self._mask,
            self._lists,
            self._seen,
            self._agent_i32,
            self._agent_i64,
            self._trail,
            self._run_i32,
            self._run_i64,
            self._run_f64,
            self._control,
            self._compiled,
        )
        if self._frontier.enabled:
            self._frontier.compact()  # between chunks: no kernel is appending

    def compile(self) -> None:
        """Compile (or load from Taichi's offline cache) the kernels a run launches, moving
        nothing: the chunk, and the readings its results take (the greedy walk, the coverage
        count), so that none compiles at the end of a run, outside the compile time a run
        reports."""
        self.run_chunk(0)
        readings.compile_readings(self.exact, counted=self._frontier.enabled)

    def _counter(self, index: int) -> int:
        return int(self._run_i64[0, index * STRIDE])

    def _episodes_claimed(self) -> int:
        """The run's counter less the indices its workers claimed and have not handed out."""
        unused = sum(
            self._counter(worker_column(w, CLAIM_END)) - self._counter(worker_column(w, CLAIM_NEXT))
            for w in range(self._workers)
        )
        return self._counter(NEXT_EPISODE) - unused

    def moves(self) -> int:
        """Moves so far (cheaper than stats() where only this is needed)."""
        return self._counter(MOVES)

    def stats(self) -> EngineStats:
        return EngineStats(
            episodes_claimed=self._episodes_claimed(),
            moves=self._counter(MOVES),
            episodes_ended=self._counter(EPISODES_ENDED),
            reached_goal=self._counter(REACHED_GOAL),
            at_max_moves=self._counter(AT_MAX_MOVES),
            pruned=self._counter(PRUNED),
            stopped=bool(self._counter(STOP)),
            running=int(np.count_nonzero(self._agent_i32[:, PHASE] != FINISHED)),
        )

    def values(self) -> np.ndarray:
        """(cells * 4,) copy of the values: int32 D in exact mode (UNKNOWN where not learned),
        float64 Q otherwise (0 where not learned)."""
        return reported(self._value, self.exact)

    def mask(self) -> np.ndarray:
        """(cells,) uint8 copy of the action mask."""
        return self._mask.copy()

    def is_valued(self, cell: int) -> bool:
        """Some available action at `cell` has a learned value (reads only that cell)."""
        row = scores(reported(self._value[4 * cell : 4 * cell + 4], self.exact), self.exact)[0]
        bits = (int(self._mask[cell]) >> np.arange(4)) & 1
        return bool(np.isfinite(row[bits.astype(bool)]).any())

    def valued_cells(self) -> int:
        """Exact mode: how many cells but the goal have a learned available action (frontier
        starts count them as they learn: no scan)."""
        if self._frontier.enabled:
            return self._frontier.valued_cells
        return self.covered_cells()

    def covered_cells(self) -> int:
        """Free cells but the goal whose greedy path reaches the goal, by tmaze.engine.readings'
        rule: in exact mode the valued cells (frontier starts' count, else a parallel count), in
        float mode a walk over the maze."""
        counted = self._frontier.valued_cells if self._frontier.enabled else None
        return readings.covered_cells(self._value, self._mask, self.goal, self.width, counted)

    def cell_view(self) -> tuple[np.ndarray, np.ndarray]:
        """For a live view, in one parallel pass: (cells,) the best value over the available
        actions (int32 least D, UNKNOWN where nothing is learned, in exact mode; else float64
        largest Q, 0 where nothing is learned) and (cells,) bool pruned (dead-end pruning removed
        an action into the cell)."""
        from tmaze.engine import view_kernels  # a live view's kernel: loaded when first asked for

        best = np.empty(self._mask.size, self._value.dtype)
        pruned = np.zeros(self._mask.size, np.uint8)
        if self._initial_mask is None:  # what pruning started from, made when a view asks
            self._initial_mask = initial_mask(self._grid) if self.params.deadend else self._mask
        view_kernels.cell_view(
            self._value, self._mask, self._initial_mask, best, pruned, self.width, self.exact
        )
        return reported(best, self.exact), pruned.view(bool)

    def frontier_size(self) -> int | None:
        """Frontier starts: cells on the frontier after the last chunk (0: nothing reachable is
        left to learn); None for the other start modes."""
        return self._frontier.live if self._frontier.enabled else None

    def frontier_cells(self) -> np.ndarray:
        """Frontier starts: the cells on the frontier after the last chunk (a copy)."""
        return self._frontier.cells()

    def greedy_path(self, start: int, max_moves: int) -> np.ndarray:
        """Cells of the greedy path from `start` (first best action, ties to the lowest index), at
        most `max_moves` moves; it ends at the goal when the policy leads there."""
        if self._path is None or self._path.size != max_moves + 1:
            self._path = np.zeros(max_moves + 1, np.int32)
        path = readings.greedy_path(
            self._value, self._mask, start, self.goal, self.width, self._path
        )
        return path.copy()

    def agent_cells(self) -> np.ndarray:
        """Cell indices of the agents in an episode."""
        return self._agent_i32[self._agent_i32[:, PHASE] == IN_EPISODE, POS].copy()


SWITCH_INTERVAL_S = 0.0005
"""The interpreter's switch interval while an Engine is built (Python's default: 5 ms)."""
_switching = threading.Lock()
_builds = [0, None]
"""Engines being built now, and the switch interval from before the first of them."""


@contextlib.contextmanager
def _short_switch_interval():
    """SWITCH_INTERVAL_S while any Engine is built (engines built at once in two threads, as a
    compare view does, give the interval back when the last ends)."""
    with _switching:
        if _builds[0] == 0:
            _builds[1] = sys.getswitchinterval()
            sys.setswitchinterval(SWITCH_INTERVAL_S)
        _builds[0] += 1
    try:
        yield
    finally:
        with _switching:
            _builds[0] -= 1
            if _builds[0] == 0:
                sys.setswitchinterval(_builds[1])


RUN_TABLES = ("run_i32", "run_i64", "run_f64")
START_BLOCK = 1 << 21
"""Cells a block of run_arrays' search for free cells spans. Its indices, 16 MiB of int64, come
back from the allocator's heap block after block: 4 M cells made 32 MiB, which glibc maps fresh
each time (run_arrays 0.46-0.72 s at 8001 x 8001 against 0.24). Smaller blocks are faster alone
(256 K cells: 0.18 s) but beside Taichi's start each block's numpy calls wait for the GIL: the
engine's build took 1.34 s against 1.15 (medians of 7)."""
_STAND_IN_GRID = np.ones((1, 2), np.uint8)
"""The maze of two cells whose engine loads the kernels (start 0, goal 1)."""


def workers(p: EngineParams, cells: int) -> int:
    """The asynchronous engine's workers: a thread each, at most one per agent, and with frontier
    starts no more than leave room in the kernels' int32 indices for a frontier segment of the
    maze's `cells` each (7 at 16001 x 16001)."""
    n = max(1, min(p.agents, p.threads))
    if p.start_mode == "frontier":
        n = max(1, min(n, (2**31 - 1) // cells - 1))
    return n


def _initial_arrays(grid, start: int, goal: int, p: EngineParams, n_workers: int) -> dict:
    """The asynchronous engine's arrays (run_arrays) and values."""
    k = p.trail_length if p.replay else 1
    track = p.start_mode == "frontier"
    value = None
    if p.deadend:
        value = np.zeros(4 * grid.size, np.int32 if p.exact else np.float64)
        pages.populate(value)  # mapped from now on, beside Taichi's start, not by the agents
    arrays = run_arrays(grid, start, goal, p, STRIDE, track, k, False, n_workers)
    # without pruning the mask never changes: non-actions hold a wall value, so the kernels read
    # a cell's mask from its values (one cache line per step); callers still see UNKNOWN / 0 there
    arrays["value"] = wall_values(arrays["mask"], p.exact) if value is None else value
    return arrays


def run_arrays(
    grid, start, goal, p: EngineParams, stride, track, trail_k, all_seen, workers=0
) -> dict:
    """A run's initial arrays but its values (tmaze.engine.layout), both engines' layout: mask,
    lists (the start cells: free cells but the goal; then with `track` the frontier buffer, a
    segment of the run's cells per worker, zeros: pages only the entries written take), seen
    (frontier flags: every cell's with `track` or `all_seen`, else a placeholder), agent_i32,
    agent_i64, trail (`trail_k` moves per agent) and the run's row of each table (its counters
    `stride` apart; with `workers`, the asynchronous engine's, their columns after the run's);
    offsets into the flat buffers are 0."""
    h, w = grid.shape
    cells = h * w
    # the free cells but the goal, in increasing order, found a block of cells at a time: no
    # cell-sized index array (2 GB at 16001 x 16001); nonzero of a bool block (several times
    # faster than of the uint8 grid)
    flat = np.asarray(grid).ravel()
    n_starts = int(np.count_nonzero(flat)) - bool(flat[goal])
    segments = max(1, workers)
    lists = np.zeros(n_starts + (segments * cells if track else 0), np.int32)
    n = 0
    for lo in range(0, cells, START_BLOCK):
        found = np.flatnonzero(flat[lo : lo + START_BLOCK] != 0)
        found += lo
        if lo <= goal < lo + START_BLOCK:
            found = found[found != goal]
        lists[n : n + found.size] = found
        n += found.size
    mask = initial_mask(grid)
    seen = np.zeros(cells if track or all_seen else 1, np.uint8)
    agent_i32 = np.zeros((p.agents, AGENT_I32_COLUMNS), np.int32)
    agent_i32[:, POS] = start
    agent_i64 = np.zeros((p.agents, AGENT_I64_COLUMNS), np.int64)
    # agent i's stream starts at a splitmix64 hash of (seed, i): independent per agent
    agent_i64[:, RNG] = agent_seeds(p.seed, p.agents).view(np.int64)
    run_i32 = np.zeros((1, RUN_I32_COLUMNS), np.int32)
    columns = [N_STARTS, N_AGENTS, WIDTH, START, GOAL, CELLS, START_MODE, TRAIL_K]
    run_i32[0, columns] = (n_starts, p.agents, w, start, goal, cells, 0, trail_k)
    run_i32[0, START_MODE] = START_MODES.index(p.start_mode)
    run_i64 = np.zeros((1, (RUN_I64_COLUMNS + WORKER_COLUMNS * workers) * stride), np.int64)
    run_i64[0, [EPISODES * stride, MAX_MOVES * stride]] = p.episodes, p.max_moves
    if track:
        first = start_frontier(seen, lists[n_starts:], mask, goal, w)
        run_i64[0, FRONTIER_LEN * stride] = first
    run_f64 = np.zeros((1, RUN_F64_COLUMNS), np.float64)
    run_f64[0, [GAMMA, ALPHA, REWARD, EPS_MIN, EPS_MAX, DECAY]] = (
        p.gamma,
        p.alpha,
        p.reward,
        p.eps_min,
        p.eps_max,
        p.decay,
    )
    return {
        "mask": mask,
        "lists": lists,
        "seen": seen,
        "agent_i32": agent_i32,
        "agent_i64": agent_i64,
        "trail": np.zeros(p.agents * trail_k, np.int32),
        "run_i32": run_i32,
        "run_i64": run_i64,
        "run_f64": run_f64,
    }


def wall_values(mask: np.ndarray, exact: bool) -> np.ndarray:
    """Initial values of cells with these masks: not learned (UNLEARNED, or 0.0) for an action, the
    wall value for a non-action. One lookup per cell of its mask's four values (a new big
    maze waits for it)."""
    return _WALL_VALUES[exact][mask].ravel()


_WALL_VALUES = {
    True: np.where(MASK_BITS, UNLEARNED, WALL).astype(np.int32),
    False: np.where(MASK_BITS, 0.0, FLOAT_WALL),
}
"""wall_values' (16, 4) table of each mask's four values, exact and float."""


def agent_seeds(seed: int, agents: int) -> np.ndarray:
    """splitmix64 of (seed, agent index): a distinct, reproducible stream start per agent."""
    with np.errstate(over="ignore"):
        x = np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.arange(
            agents, dtype=np.uint64
        ) * np.uint64(0xD1B54A32D192ED03)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return x ^ (x >> np.uint64(31))
