"""Learning: the Learner's episode loop around the kernels, stop rules and progress events.
LearnConfig and its validation live in tmaze.core.config (re-exported here).

A Learner is driven through its generator `run()`: it yields a Progress after every chunk of moves
(a chunk lasts about `chunk_s` wall seconds), so a caller pauses by not asking for the next event,
steps by asking for one, and cancels with `cancel()` (the generator then ends after the current
chunk). When `run()` is exhausted, `result()` holds the final RunStats.
"""

import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from tmaze.core import metrics
from tmaze.core.args import choice_arg, instance_arg, int_arg, number_arg
from tmaze.core.config import (  # noqa: F401  (re-exported: the config's historical home)
    CHOICES,
    HEURISTICS,
    PRESETS,
    REPLAYS,
    STARTS,
    TIE_BREAKS,
    UNBOUNDED_EPISODES,
    UNTILS,
    LearnConfig,
    check_memory,
    make_config,
    resolve,
    validate,
)
from tmaze.core.maze import Maze, free_cell
from tmaze.engine import Engine, EngineParams, readings
from tmaze.learning.policy import Policy
from tmaze.learning.reach import Reach
from tmaze.learning.run_stats import RunStats, finished_run  # noqa: F401  (re-exported)


@dataclass(frozen=True)
class Snapshot:
    """Numpy copies of the learner's state, for a UI. Never Taichi objects."""

    agents: np.ndarray
    """(N, 2) int32 row, col of every agent still in an episode."""
    value: np.ndarray
    """(H, W) float64 max Q over the available actions (0 where nothing is known)."""
    mask: np.ndarray
    """(H, W) uint8 bits of the actions still available (bit a: action a, up, down, left, right)."""
    pruned: np.ndarray
    """(H, W) bool: cells that dead-end pruning cut off (some action into them was removed)."""
    greedy_path: np.ndarray
    """(L, 2) int32 row, col of the cells of the greedy path from the start (ends at the goal
    when solved)."""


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
    """Only when asked for (`run(coverage=True)`); on big mazes without frontier starts it may
    be a reading from a few chunks ago (see CHECK_SHARE)."""
    path_length: int | None = None
    """Greedy path length from the start, when solved and coverage was asked for (on big mazes
    it may be that of a walk a few chunks ago: see CHECK_SHARE)."""
    snapshot: Snapshot | None = None
    done: bool = False


def engine_params(config: LearnConfig) -> EngineParams:
    """The engine's knobs of a resolved config."""
    c = config
    return EngineParams(
        agents=c.agents,
        threads=c.threads,
        seed=c.seed,
        episodes=c.episodes,
        max_moves=c.max_moves,
        gamma=c.gamma,
        alpha=c.alpha,
        reward=c.reward,
        eps_min=c.eps_min,
        eps_max=c.eps_max,
        decay=c.decay,
        deadend=c.deadend,
        greedy=c.greedy,
        start_mode=c.start,
        tie_first=c.tie_break == "first",
        replay=c.replay != "off",
        respawn=c.replay == "respawn",
        trail_length=c.trail_length,
    )


CHECK_SHARE = 0.02
"""Readings that cost a pass over a big maze (the greedy path's walk; coverage by a scan where
frontier starts do not count it) are taken again, for progress events, only while such readings
have taken at most this share of the learning time; past it an event gives the last reading."""
CHECK_ALWAYS_CELLS = 1 << 20
"""Mazes of fewer cells (1024 x 1024) take every reading afresh: it costs microseconds there, and
every progress event is then exact, whatever the machine's load."""


class _Reading:
    """A reading of the learned state that costs a pass over the maze, repeated only when moves
    were made since it was taken, and, unless asked for fresh, only within CHECK_SHARE."""

    def __init__(self, take, cells: int):
        self._take = take
        self._always = cells < CHECK_ALWAYS_CELLS
        self._spent_s = 0.0
        self._last = None  # (moves then, value)

    def read(self, moves: int, learning_s: float, fresh: bool):
        last = self._last
        if last is not None and (
            last[0] == moves
            or (not (fresh or self._always) and self._spent_s > CHECK_SHARE * learning_s)
        ):
            return last[1]
        t = time.perf_counter()
        self._last = moves, self._take()
        self._spent_s += time.perf_counter() - t
        return self._last[1]


class Learner:
    """Learns one maze with one config: construct, iterate `run()`, then read `result()`.

    The Taichi engine is created when `run()` starts, on the thread that iterates it. Drive
    learners from one thread at a time (several in turn on one thread is fine): kernels compile
    through Taichi's process-wide state, which two threads compiling at once corrupt (tmaze.train
    runs its calls one at a time for this).
    """

    def __init__(self, maze: Maze, config: LearnConfig, *, shortest: int | None | str = "bfs"):
        """shortest: the maze's BFS shortest path length if the caller knows it (None: the goal
        is out of reach); by default ("bfs") a BFS here (seconds of a 1001 x 1001 maze)."""
        instance_arg("Learner", "maze", maze, Maze, "a tmaze.Maze")
        instance_arg("Learner", "config", config, LearnConfig, "a tmaze.LearnConfig")
        if isinstance(shortest, str):
            choice_arg("Learner", "shortest", shortest, ("bfs",))
        elif shortest is not None:  # a path from the start to another cell, visiting each once
            shortest = int_arg("Learner", "shortest", shortest, 1, maze.free_cells - 1)
        validate(config)
        check_memory(config, maze.height * maze.width)  # before any array: --agents 10**9 in bench
        self.maze = maze
        self.config = resolve(config)
        self.threads = self.config.threads
        self._engine = None
        self._cancelled = False
        self._result: RunStats | None = None
        self._grid = np.asarray(maze.grid)
        w = maze.width
        self._start = maze.start[0] * w + maze.start[1]
        self._goal = maze.goal[0] * w + maze.goal[1]
        # "bfs": computed once run() has started Taichi (a big maze's BFS is a kernel, which
        # would otherwise start Taichi first with another thread count)
        self._shortest = shortest
        self._learning_time_s = 0.0
        self._compile_time_s = 0.0
        self._reach = None

    # -- driving -------------------------------------------------------------------------------

    def cancel(self) -> None:
        """Stop after the current chunk; the result is then partial (stop_reason "cancelled")."""
        self._cancelled = True

    def run(
        self, chunk_s: float = 0.05, coverage: bool = False, snapshot: bool = False
    ) -> Iterator[Progress]:
        """Learn, yielding a Progress after every chunk of about `chunk_s` seconds; the last one has
        done=True and `result()` is then set."""
        chunk_s = number_arg("Learner.run", "chunk_s", chunk_s, positive=True)
        c = self.config
        # The TUI changes these between chunks: its speed keys, and coverage and snapshots only
        # when a frame is due (a snapshot's cost grows with the maze).
        self.chunk_s, self.want_coverage, self.want_snapshot = chunk_s, coverage, snapshot
        t0 = time.perf_counter()
        # one BFS for both the shortest path and the coverage `until covered` waits for
        if self._shortest == "bfs" or c.until == "covered":
            self._reach = Reach(self.maze)
            self._reach.begin()  # in a child beside the build (a big maze), or here after it
        engine = Engine(self._grid, self._start, self._goal, engine_params(c))
        engine.compile()
        self._engine = engine
        self._compile_time_s = time.perf_counter() - t0
        self._reach_known(wait=False)
        cells = self.maze.height * self.maze.width
        self._walk = _Reading(lambda: self._walked_length(engine), cells)
        self._scan = _Reading(lambda: self._scanned_coverage_pct(engine), cells)

        turn = engine.turn_moves  # chunks of whole turns: a one-thread run is the packed run
        moves_per_agent = whole_turns(20_000 // c.agents, turn)  # small; then sized by wall time
        rate = 20e6  # moves/s until chunks long enough to time say better (a low guess)
        while True:
            t = time.perf_counter()
            moves_before = engine.moves()
            engine.run_chunk(moves_per_agent)
            kernel_s = time.perf_counter() - t
            stats = engine.stats()
            moved = stats.moves - moves_before
            if moved > 0:
                # A short chunk's wall time is mostly the launch (milliseconds after an idle
                # pause) and, under a UI thread, waits for the GIL, so its reading is low: it may
                # only raise the rate, else every next chunk would shrink, down to one move per
                # agent. Only a chunk planned long (10 ms and more) may lower it, by half at most
                # (one stall is not the new speed).
                measured = moved / kernel_s
                planned_long = moved / rate >= 0.01
                rate = max(measured, rate / 2) if planned_long else max(rate, measured)
            chunk_s = self.chunk_s
            chunk_time_s = time.perf_counter() - t
            if c.time_limit_s:  # the last chunk ends at the limit, not a whole chunk past it
                left = c.time_limit_s - self._learning_time_s - chunk_time_s
                chunk_s = min(chunk_s, max(left, 0.001))
            # per agent still running: once most agents have finished, dividing by all of them
            # made the last episodes crawl a move or two per kernel call
            moves_per_agent = int(np.clip(rate * chunk_s / max(1, stats.running), 1, 2**40))
            if engine.frontier_size():
                # frontier starts: a chunk plans no more than the work left (a few tens of moves
                # per cell still without a value), so a run stops close to its full coverage
                left = 16 * (self.maze.free_cells - 1 - engine.valued_cells())
                moves_per_agent = min(moves_per_agent, max(64, left // max(1, stats.running)))
            moves_per_agent = whole_turns(moves_per_agent, turn)
            self._learning_time_s += chunk_time_s  # the stop rules see this chunk's time too
            reason = self._stop_reason(engine, stats)
            self._learning_time_s += time.perf_counter() - t - chunk_time_s
            progress = self._progress(
                engine,
                stats,
                self.want_coverage or reason is not None,
                self.want_snapshot or (snapshot and reason is not None),
                done=reason is not None,
            )
            if reason is not None:
                self._result = self._make_result(engine, reason, progress)
                yield progress
                return
            yield progress

    def result(self) -> RunStats:
        if self._result is None:
            raise RuntimeError("result() before run() finished")
        return self._result

    # -- reading the learned state ---------------------------------------------------------------

    def _reach_known(self, wait: bool) -> bool:
        """The BFS's numbers are in, or not needed (Reach.known). The learning does not wait for
        a child's: only a stop rule that needs them does (_stop_reason), and the result."""
        if self._reach is None or not self._reach.known(wait):
            return self._reach is None
        if self._shortest == "bfs":
            self._shortest = self._reach.shortest
        return True

    def _stop_reason(self, engine, stats) -> str | None:
        known = self._reach_known(wait=False)
        reason = self._first_stop(engine, stats, known)
        if reason is not None and not known:
            # the run stops: whether it is covered or optimal by now needs the BFS's numbers
            self._reach_known(wait=True)
            reason = self._first_stop(engine, stats, True)
        return reason

    def _first_stop(self, engine, stats, reach_known: bool) -> str | None:
        """The first stop rule that holds; without the BFS's numbers (`reach_known` False) a
        run is covered only at 100 % and never optimal."""
        c = self.config
        if stats.stopped:
            return "greedy"
        if stats.finished:
            return "budget"
        if c.until == "solved" and self._solved(engine):
            return "solved"
        if c.until == "optimal" and reach_known and self._path_length(engine) == self._shortest:
            return "optimal"
        # exact coverage only grows: a reading from a few chunks ago can only stop a run late
        if c.until == "covered" and self._coverage_pct(engine, fresh=not c.exact) >= (
            self._most_coverage() if reach_known else 100.0
        ):
            return "covered"
        if engine.frontier_size() == 0 and self._coverage_pct(engine) < 100.0:
            return "frontier_empty"  # frontier starts: what is left cannot reach the goal
        if c.time_limit_s and self._learning_time_s >= c.time_limit_s:
            return "time_limit"
        if self._cancelled:
            return "cancelled"
        return None

    def _most_coverage(self) -> float:
        """The coverage once every cell that can reach the goal does (100 % unless some cells are
        cut off from it): what `until covered` waits for."""
        return self._reach.reachable_pct

    def _scores(self, engine) -> np.ndarray:
        """(cells, 4) float: higher is better, -inf where nothing is learned."""
        return metrics.scores(engine.values(), engine.exact)

    def _solved(self, engine) -> bool:
        """Q(start) has a value."""
        return engine.is_valued(self._start)

    def _path_length(self, engine, fresh: bool = True) -> int | None:
        """The greedy path's length (None: it does not reach the goal). The walk is serial and as
        long as the path (millions of moves in a big maze): a _Reading, fresh for stop rules."""
        if not self._solved(engine):
            return None
        return self._walk.read(engine.moves(), self._learning_time_s, fresh)

    def _walked_length(self, engine) -> int | None:
        path = engine.greedy_path(self._start, self.maze.free_cells)
        return readings.path_length(path, self._goal)

    def _masked_scores(self, engine) -> np.ndarray:
        return metrics.masked_scores(self._scores(engine), engine.mask())

    def _coverage_pct(self, engine, valued: int | None = None, fresh: bool = True) -> float:
        """valued: the exact mode's count of valued cells if known (a snapshot counts them).
        Frontier starts count valued cells as they learn; otherwise coverage is a pass over the
        maze, a _Reading."""
        if engine.exact and (valued is not None or engine.frontier_size() is not None):
            valued = engine.valued_cells() if valued is None else valued
            return readings.coverage_pct(valued, self.maze.free_cells)
        return self._scan.read(engine.moves(), self._learning_time_s, fresh)

    def _scanned_coverage_pct(self, engine) -> float:
        return readings.coverage_pct(engine.covered_cells(), self.maze.free_cells)

    def _progress(self, engine, stats, coverage: bool, snapshot: bool, done: bool) -> Progress:
        c = self.config
        moves = stats.moves
        t = self._learning_time_s
        episode = min(stats.episodes_claimed, c.episodes)
        snap, valued = self._snapshot(engine) if snapshot else (None, None)
        return Progress(
            episode=episode,
            episodes_total=c.episodes,
            moves=moves,
            elapsed_s=t,
            moves_per_s=moves / t if t > 0 else 0.0,
            epsilon=epsilon(c, max(0, episode - 1)),
            solved=self._solved(engine),
            pruned_actions=stats.pruned,
            coverage_pct=self._coverage_pct(engine, valued, fresh=done) if coverage else None,
            path_length=self._path_length(engine, fresh=done) if coverage else None,
            snapshot=snap,
            done=done,
        )

    def _snapshot(self, engine) -> tuple[Snapshot, int]:
        """The snapshot, and the cells but the goal with a learned available action (exact mode).

        Cheap at every size, for a UI thread that runs beside this one: the per-cell values and
        pruning come from one parallel kernel, and the rest is a few whole-array numpy operations,
        which let other threads run (numpy over (cells, 4) scores is too slow for a big maze's
        frames)."""
        h, w = self.maze.height, self.maze.width
        best, pruned = engine.cell_view()
        known = best < metrics.UNKNOWN if engine.exact else best > 0
        valued = int(np.count_nonzero(known)) - int(known[self._goal])
        if engine.exact:  # Q = reward * gamma^D as exp(D log gamma); 0 where nothing is learned
            value = self.config.reward * np.exp(best * np.log(self.config.gamma)) * known
        else:
            value = best
        agents, path = engine.agent_cells(), engine.greedy_path(self._start, self.maze.free_cells)
        snapshot = Snapshot(
            agents=np.stack([agents // w, agents % w], axis=1).astype(np.int32),
            value=value.reshape(h, w),
            mask=engine.mask().reshape(h, w),
            pruned=pruned.reshape(h, w),
            greedy_path=np.stack([path // w, path % w], axis=1).astype(np.int32),
        )
        return snapshot, valued

    def _make_result(self, engine, reason: str, last: Progress) -> RunStats:
        """The result from the last Progress (which carries coverage and the path length)."""
        self._reach_known(wait=True)
        return finished_run(
            self.config,
            episodes=last.episode,
            moves=last.moves,
            learning_time_s=last.elapsed_s,
            compile_time_s=self._compile_time_s,
            path_length=last.path_length,
            shortest=self._shortest,
            coverage_pct=last.coverage_pct,
            pruned=last.pruned_actions,
            stop_reason=reason,
            threads=self.threads,
            engine="async",
        )

    def _q(self, score: np.ndarray, exact: bool) -> np.ndarray:
        return metrics.q_from_scores(score, exact, self.config.reward, self.config.gamma)

    def _started_engine(self) -> Engine:
        if self._engine is None:
            raise RuntimeError("the learned state before run() started")
        return self._engine

    @property
    def exact(self) -> bool:
        """Values are exact integer moves-to-goal D (learning rate 1), else float64 Q."""
        return self.config.exact

    def values(self) -> np.ndarray:
        """(H, W, 4) copy of the learned values in the engine's encoding (see
        tmaze.core.metrics)."""
        return self._started_engine().values().reshape(self.maze.height, self.maze.width, 4)

    def mask(self) -> np.ndarray:
        """(H, W) uint8 copy of the available actions (bit a: Action a)."""
        return self._started_engine().mask().reshape(self.maze.height, self.maze.width)

    def greedy_path_from(self, cell: tuple[int, int]) -> np.ndarray:
        """(L, 2) int32 row, col of the greedy path from `cell`, by the snapshot's rule (first
        best available action); it ends at the goal when the policy leads there. Call it on the
        thread that runs the learner (it shares the engine's path buffer). `cell` must be a free
        cell of the maze (TmazeError, TmazeTypeError otherwise)."""
        r, c = free_cell("cell", cell, self.maze.grid, self.maze.source)
        w = self.maze.width
        path = self._started_engine().greedy_path(r * w + c, self.maze.free_cells)
        return np.stack([path // w, path % w], axis=1).astype(np.int32)

    def policy(self) -> Policy:
        """The learned greedy policy, numpy copies (see tmaze.learning.policy)."""
        return Policy(
            value=self.values(),
            mask=self.mask(),
            exact=self.exact,
            maze_digest=self.maze.digest(),
            config=self.config,
        )

    def q_values(self) -> np.ndarray:
        """(H, W, 4) float64 Q of every action (0 where unknown or unavailable)."""
        q = self._q(self._masked_scores(self._started_engine()), self.exact)
        return q.reshape(self.maze.height, self.maze.width, 4)


def epsilon(config: LearnConfig, episode: int) -> float:
    """Exploration rate of global episode `episode` (the paper's Algorithm 2)."""
    c = config
    return c.eps_min + (c.eps_max - c.eps_min) * float(np.exp(-c.decay * episode))


def whole_turns(moves: int, turn: int) -> int:
    """`moves` per agent rounded up to whole turns of `turn` moves (at least one)."""
    return max(1, -(-moves // turn)) * turn
