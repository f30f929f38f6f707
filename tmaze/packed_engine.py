"""The packed engine: one kernel launch advances many independent learning runs.

Every run has its own slices of flat buffers (mazes of any size share them through offsets): values,
mask, start cells, agents and their random streams, counters. A worker thread claims a whole run and
advances it alone: its agents take turns in a fixed order, QUANTUM moves each, so a run's result
is a pure function of (maze, config, seed), whatever the threads, the packing or the machine.
Threads parallelise across runs. The per-move semantics are the asynchronous engine's
(tmaze/engine/): the same encoding of values, the same random stream per agent, the same update,
pruning and stop rules.

Flags that cost a predictable branch (dead-end pruning, greedy stop, varied start, tie-break, stop
when solved) are per-run values; only exact vs float values (the values' dtype) is compiled in.
"""

import types

import numpy as np

from tmaze.engine import agent_seeds, runtime
from tmaze.engine.layout import (
    AT_MAX_MOVES,
    BLOCK,
    EP_MOVES,
    EPISODE,
    EPISODES_ENDED,
    FINISHED,
    IN_EPISODE,
    MOVES,
    N_COUNTERS,
    NEEDS_EPISODE,
    NEXT_EPISODE,
    PHASE,
    POS,
    PREV,
    PRUNED,
    REACHED_GOAL,
    STOP,
)
from tmaze.metrics import UNKNOWN, initial_mask

QUANTUM = 64
"""Moves an agent takes per turn before the next agent of its run: part of a run's semantics."""

DONE = N_COUNTERS - 1
"""Counter slot set once no agent of the run has an episode left (unused by the async engine)."""

# run_i32 columns
CELL_OFF, START_OFF, N_STARTS, AGENT_OFF, N_AGENTS, WIDTH, START, GOAL, FLAGS = range(9)
N_RUN_I32 = 9
# run_i64 columns
EPISODES, MAX_MOVES = range(2)
# run_f64 columns
GAMMA, ALPHA, REWARD, EPS_MIN, EPS_MAX, DECAY = range(6)
# FLAGS bits
DEADEND, GREEDY, VARIED, TIE_FIRST, STOP_SOLVED = 1, 2, 4, 8, 16
# STOP values
STOPPED_GREEDY, STOPPED_SOLVED = 1, 2

_built = {}


def packed_kernels(threads: int):
    """The packed kernels, built once per process (a Taichi re-init resets them; they recompile
    at their next launch)."""
    ti = runtime.init(threads)
    if not _built:  # Taichi resets kernels on a re-init itself: built once per process
        _built[0] = _build_kernels(ti, _build_funcs(ti))
    return _built[0]


def _build_funcs(ti):
    """@ti.funcs over one run's slices: `vb` is its first value index, `mb` its first cell."""
    i32, u64 = ti.i32, ti.u64
    BIG = int(UNKNOWN)

    @ti.func
    def mix64(z):
        z = (z ^ (z >> u64(30))) * u64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> u64(27))) * u64(0x94D049BB133111EB)
        return z ^ (z >> u64(31))

    @ti.func
    def nth_action(bits, n):
        out = -1
        k = n
        for a in ti.static(range(4)):
            if (bits >> a) & 1:
                if k == 0:
                    out = a
                k -= 1
        return out

    @ti.func
    def step(a, width):
        return ti.select(a == 0, -width, ti.select(a == 1, width, ti.select(a == 2, -1, 1)))

    @ti.func
    def popcount4(bits):
        return (bits & 1) + ((bits >> 1) & 1) + ((bits >> 2) & 1) + ((bits >> 3) & 1)

    @ti.func
    def uniform_index(bits32, n):
        return ti.cast((bits32 * ti.cast(n, u64)) >> u64(32), i32)

    @ti.func
    def masked4(value: ti.template(), vb, s, bits, exact: ti.template()):
        worst = BIG + 1 if ti.static(exact) else -1.0
        return ti.Vector(
            [ti.select((bits >> a) & 1, value[vb + 4 * s + a], worst) for a in ti.static(range(4))]
        )

    @ti.func
    def best_of(v, exact: ti.template()):
        best = v[0]
        if ti.static(exact):
            best = ti.min(ti.min(v[0], v[1]), ti.min(v[2], v[3]))
        else:
            best = ti.max(ti.max(v[0], v[1]), ti.max(v[2], v[3]))
        return best

    @ti.func
    def best_value(value: ti.template(), mask: ti.template(), vb, mb, s, exact: ti.template()):
        best = best_of(masked4(value, vb, s, ti.cast(mask[mb + s], i32), exact), exact)
        if ti.static(exact):
            best = ti.min(best, BIG)
        else:
            best = ti.max(best, 0.0)
        return best

    @ti.func
    def is_valued(value: ti.template(), mask: ti.template(), vb, mb, s, exact: ti.template()):
        """Q(s, .) has a value: the greedy path from s reaches the goal."""
        known = False
        if ti.static(exact):
            known = best_value(value, mask, vb, mb, s, True) < BIG
        else:
            known = best_value(value, mask, vb, mb, s, False) > 0.0
        return known

    @ti.func
    def choose_action(value: ti.template(), vb, s, bits, r, thr, tie_first, exact: ti.template()):
        """Epsilon-greedy from 64 random bits: explore when the top 32 are below thr."""
        low = r & u64(0xFFFFFFFF)
        a = 0
        if (r >> u64(32)) < thr:
            a = nth_action(bits, uniform_index(low, popcount4(bits)))
        else:
            v = masked4(value, vb, s, bits, exact)
            best = best_of(v, exact)
            ties = (
                ti.cast(v[0] == best, i32)
                | (ti.cast(v[1] == best, i32) << 1)
                | (ti.cast(v[2] == best, i32) << 2)
                | (ti.cast(v[3] == best, i32) << 3)
            ) & bits
            a = nth_action(ties, 0)
            if not tie_first:
                n = popcount4(ties)
                if n > 1:
                    a = nth_action(ties, uniform_index(low, n))
        return a

    @ti.func
    def update(
        value: ti.template(),
        mask: ti.template(),
        run_f64: ti.template(),
        r,
        vb,
        mb,
        s,
        a,
        s2,
        goal,
        exact: ti.template(),
    ):
        """The Bellman update of Q(s, a) after the move s -> s2 (one thread per run: no atomics)."""
        if ti.static(exact):
            target = 0
            if s2 != goal:
                target = best_value(value, mask, vb, mb, s2, True)
                if target < BIG:
                    target += 1
            if target < value[vb + 4 * s + a]:
                value[vb + 4 * s + a] = target
        else:
            r2 = 0.0
            future = 0.0
            if s2 == goal:
                r2 = run_f64[r, REWARD]
            else:
                future = best_value(value, mask, vb, mb, s2, False)
            q = value[vb + 4 * s + a]
            alpha = run_f64[r, ALPHA]
            q_new = q + alpha * (r2 + run_f64[r, GAMMA] * future - q)
            if q_new > q:
                value[vb + 4 * s + a] = q_new

    return types.SimpleNamespace(
        mix64=mix64,
        nth_action=nth_action,
        step=step,
        uniform_index=uniform_index,
        is_valued=is_valued,
        choose_action=choose_action,
        update=update,
    )


def _build_kernels(ti, f):
    i32, i64, u8, u64, f64 = ti.i32, ti.i64, ti.u8, ti.u64, ti.f64
    nd = ti.types.ndarray
    GOLDEN = 0x9E3779B97F4A7C15

    @ti.func
    def agent_turn(
        i,
        r,
        value: ti.template(),
        mask: ti.template(),
        starts: ti.template(),
        agent_i32: ti.template(),
        agent_i64: ti.template(),
        agent_eps: ti.template(),
        rng: ti.template(),
        run_i32: ti.template(),
        run_i64: ti.template(),
        run_f64: ti.template(),
        counters: ti.template(),
        exact: ti.template(),
    ):
        """Agent i of run r takes up to QUANTUM moves; returns 1 while it has episodes left."""
        mb = run_i32[r, CELL_OFF]
        vb = 4 * mb
        width, start, goal = run_i32[r, WIDTH], run_i32[r, START], run_i32[r, GOAL]
        flags = run_i32[r, FLAGS]
        episodes, max_moves = run_i64[r, EPISODES], run_i64[r, MAX_MOVES]
        eps_min, eps_max = run_f64[r, EPS_MIN], run_f64[r, EPS_MAX]
        phase, s, prev = agent_i32[i, PHASE], agent_i32[i, POS], agent_i32[i, PREV]
        k, e, eps, z = agent_i64[i, EP_MOVES], agent_i64[i, EPISODE], agent_eps[i], rng[i]
        thr = ti.cast(eps * 4294967296.0, u64)
        moves = i64(0)
        stop = counters[r, STOP]  # only this agent can set it during its turn
        while moves < QUANTUM and phase != FINISHED:
            if phase == NEEDS_EPISODE:
                e = i64(episodes)
                if stop == 0:
                    e = counters[r, NEXT_EPISODE]
                    counters[r, NEXT_EPISODE] = e + 1
                if e < episodes:
                    phase, k, prev = IN_EPISODE, i64(0), -1
                    eps = eps_min + (eps_max - eps_min) * ti.exp(
                        -run_f64[r, DECAY] * ti.cast(e, f64)
                    )
                    thr = ti.cast(eps * 4294967296.0, u64)
                    s = start
                    if flags & VARIED:
                        z += u64(GOLDEN)
                        pick = f.uniform_index(f.mix64(z) >> u64(32), run_i32[r, N_STARTS])
                        s = starts[run_i32[r, START_OFF] + pick]
                else:
                    phase = FINISHED
                continue
            if stop != 0:
                phase = FINISHED  # the run stopped: episodes in flight are abandoned
                continue
            bits = ti.cast(mask[mb + s], i32)
            ended = bits == 0  # a cell with no way out: the episode cannot go on
            if not ended:
                z += u64(GOLDEN)
                a = f.choose_action(value, vb, s, bits, f.mix64(z), thr, flags & TIE_FIRST, exact)
                s2 = s + f.step(a, width)
                moves += 1
                k += 1
                pruned = False
                if flags & DEADEND:
                    # s -> s2 goes straight back and this is s's only action: s is a dead end
                    if s2 == prev and bits == (1 << a) and s2 != goal:
                        back = 1 << (a ^ 1)
                        old = ti.cast(mask[mb + s2], i32)
                        mask[mb + s2] = ti.cast(old & ~back & 15, u8)
                        if old & back:
                            counters[r, PRUNED] += 1
                        pruned = True
                if not pruned:
                    f.update(value, mask, run_f64, r, vb, mb, s, a, s2, goal, exact)
                    # Q(start, .) changes only on a move from the start: solved is seen at once
                    if flags & STOP_SOLVED and s == start:
                        if f.is_valued(value, mask, vb, mb, start, exact):
                            stop = STOPPED_SOLVED
                prev, s = s, s2
                if s2 == goal:
                    ended = True
                    counters[r, REACHED_GOAL] += 1
                elif k >= max_moves:
                    ended = True
                    counters[r, AT_MAX_MOVES] += 1
            if ended:
                counters[r, EPISODES_ENDED] += 1
                phase = NEEDS_EPISODE
                if flags & GREEDY:  # the greedy heuristic: stop once Q(start) has a value
                    if f.is_valued(value, mask, vb, mb, start, exact):
                        stop = STOPPED_GREEDY
        agent_i32[i, PHASE], agent_i32[i, POS], agent_i32[i, PREV] = phase, s, prev
        agent_i64[i, EP_MOVES], agent_i64[i, EPISODE], agent_eps[i], rng[i] = k, e, eps, z
        counters[r, MOVES] += moves
        counters[r, STOP] = stop
        return ti.cast(phase != FINISHED, i32)

    @ti.kernel
    def run_packed(
        value: nd(),
        mask: nd(dtype=u8, ndim=1),
        starts: nd(dtype=i32, ndim=1),
        agent_i32: nd(dtype=i32, ndim=2),
        agent_i64: nd(dtype=i64, ndim=2),
        agent_eps: nd(dtype=f64, ndim=1),
        rng: nd(dtype=u64, ndim=1),
        run_i32: nd(dtype=i32, ndim=2),
        run_i64: nd(dtype=i64, ndim=2),
        run_f64: nd(dtype=f64, ndim=2),
        counters: nd(dtype=i64, ndim=2),
        claim: nd(dtype=i32, ndim=1),
        n_workers: i32,
        rounds: i32,
        exact: ti.template(),
    ):
        """Advance every run not done by up to `rounds` turns of each of its agents."""
        n_runs = run_i32.shape[0]
        for w in range(n_workers * BLOCK):
            if w % BLOCK == 0:
                # a worker claims whole runs, one at a time: which thread takes one never matters
                r = ti.atomic_add(claim[0], 1)
                while r < n_runs:
                    first, n = run_i32[r, AGENT_OFF], run_i32[r, N_AGENTS]
                    turn = 0
                    while turn < rounds and counters[r, DONE] == 0:
                        running = 0
                        for j in range(n):
                            running += agent_turn(
                                first + j,
                                r,
                                value,
                                mask,
                                starts,
                                agent_i32,
                                agent_i64,
                                agent_eps,
                                rng,
                                run_i32,
                                run_i64,
                                run_f64,
                                counters,
                                exact,
                            )
                        if running == 0:
                            counters[r, DONE] = 1
                        turn += 1
                    r = ti.atomic_add(claim[0], 1)

    return types.SimpleNamespace(run_packed=run_packed)


class PackedRun:
    """One run of the packed engine: its initial numpy state until a PackedEngine takes it, then
    a row of the engine's flat buffers (see Engine for the arguments; `stop_solved` ends the run
    as soon as Q(start) has a value, as `until solved`)."""

    def __init__(
        self,
        grid,
        start,
        goal,
        *,
        agents,
        seed,
        episodes,
        max_moves,
        gamma,
        alpha,
        reward,
        eps_min,
        eps_max,
        decay,
        deadend,
        greedy,
        varied,
        tie_first,
        stop_solved,
    ):
        h, w = grid.shape
        self.exact = alpha == 1.0
        self.cells = h * w
        free = np.asarray(grid, dtype=bool).ravel()
        starts = np.flatnonzero(free & (np.arange(h * w) != goal)).astype(np.int32)
        agent_i32 = np.zeros((agents, 5), np.int32)
        agent_i32[:, POS] = start
        flags = (
            DEADEND * deadend
            | GREEDY * greedy
            | VARIED * varied
            | TIE_FIRST * tie_first
            | STOP_SOLVED * stop_solved
        )
        self.initial = {
            "value": np.full(4 * h * w, UNKNOWN, np.int32)
            if self.exact
            else np.zeros(4 * h * w, np.float64),
            "mask": initial_mask(grid),
            "starts": starts,
            "agent_i32": agent_i32,
            "agent_i64": np.zeros((agents, 2), np.int64),
            "agent_eps": np.zeros(agents, np.float64),
            "rng": agent_seeds(seed, agents),  # the async engine's streams, agent for agent
            "run_i32": np.array([[0, 0, starts.size, 0, agents, w, start, goal, flags]], np.int32),
            "run_i64": np.array([[episodes, max_moves]], np.int64),
            "run_f64": np.array([[gamma, alpha, reward, eps_min, eps_max, decay]], np.float64),
            "counters": np.zeros((1, N_COUNTERS), np.int64),
        }
        self.agents = agents
        self.engine = None
        self.row = -1

    def counter(self, index: int) -> int:
        return int(self.engine.flat["counters"][self.row, index])

    @property
    def done(self) -> bool:
        """No agent has an episode left."""
        return bool(self.counter(DONE))

    @property
    def value(self) -> np.ndarray:
        """The run's values (a view of the engine's buffer)."""
        at = self.engine.flat["run_i32"][self.row, CELL_OFF]
        return self.engine.flat["value"][4 * at : 4 * (at + self.cells)]

    @property
    def mask(self) -> np.ndarray:
        at = self.engine.flat["run_i32"][self.row, CELL_OFF]
        return self.engine.flat["mask"][at : at + self.cells]


_FIELDS = (
    "value",
    "mask",
    "starts",
    "agent_i32",
    "agent_i64",
    "agent_eps",
    "rng",
    "run_i32",
    "run_i64",
    "run_f64",
    "counters",
)
_OFFSET_OF = {"mask": CELL_OFF, "starts": START_OFF, "agent_i32": AGENT_OFF}
"""run_i32 columns that say where a run's slice of a buffer begins."""


class PackedEngine:
    """Flat buffers for a changing set of PackedRuns (all exact, or all float), advanced together
    by `launch`. Runs are appended into spare capacity; a removed run's row is only skipped (it
    is done) until the buffers fill up, then the live runs are copied into new ones."""

    def __init__(self, threads: int):
        self.threads = threads
        self._kernels = packed_kernels(threads)
        self.runs: list = []
        """Row r of the buffers holds runs[r] (None once removed)."""
        self.flat: dict = {}
        self._used: dict = {}
        self._claim = np.zeros(1, np.int32)

    def add(self, run) -> None:
        if not self.flat or any(
            self._used[n] + len(run.initial[n]) > len(self.flat[n]) for n in _FIELDS
        ):
            self._repack(extra=run)
        at = {}
        for name in _FIELDS:
            src = run.initial[name]
            at[name] = self._used[name]
            self.flat[name][at[name] : at[name] + len(src)] = src
            self._used[name] += len(src)
        row = at["run_i32"]
        for name, col in _OFFSET_OF.items():
            self.flat["run_i32"][row, col] = at[name]
        run.engine, run.row, run.initial = self, row, None
        self.runs.append(run)

    def remove(self, run) -> None:
        """Forget a run (its row is skipped from now on); its arrays are read before this."""
        self.flat["counters"][run.row, DONE] = 1
        self.runs[run.row] = None

    def _repack(self, extra) -> None:
        """New buffers with room for twice the live runs and `extra`; the live runs move there."""
        live = [r for r in self.runs if r is not None]
        sizes = {n: len(extra.initial[n]) for n in _FIELDS}
        old = self.flat
        for r in live:
            for n in _FIELDS:
                sizes[n] += self._extent(r, n)[1]
        new = {}
        for n in _FIELDS:
            proto = extra.initial[n]
            new[n] = np.zeros((2 * sizes[n] + 8,) + proto.shape[1:], proto.dtype)
        new["counters"][:, DONE] = 1  # rows not in use are skipped by the kernel
        used = dict.fromkeys(_FIELDS, 0)
        at = {}
        for row, r in enumerate(live):
            for n in _FIELDS:
                start, length = self._extent(r, n)
                new[n][used[n] : used[n] + length] = old[n][start : start + length]
                at[n] = used[n]
                used[n] += length
            for n, col in _OFFSET_OF.items():  # after run_i32 itself was copied
                new["run_i32"][row, col] = at[n]
            r.row = row
        self.flat, self._used, self.runs = new, used, live

    def _extent(self, run, name) -> tuple[int, int]:
        """(first index, length) of a run's slice of buffer `name`."""
        meta = self.flat["run_i32"][run.row]
        if name in ("run_i32", "run_i64", "run_f64", "counters"):
            return run.row, 1
        if name in ("agent_i32", "agent_i64", "agent_eps", "rng"):
            return int(meta[AGENT_OFF]), int(meta[N_AGENTS])
        if name == "starts":
            return int(meta[START_OFF]), int(meta[N_STARTS])
        scale = 4 if name == "value" else 1
        return scale * int(meta[CELL_OFF]), scale * run.cells

    def launch(self, rounds: int) -> None:
        """Advance every run not done by up to `rounds` turns of each of its agents (rounds = 0
        compiles and moves nothing)."""
        if not self.flat:
            return
        self._claim[0] = 0
        fl = self.flat
        live = sum(r is not None for r in self.runs)
        self._kernels.run_packed(
            fl["value"],
            fl["mask"],
            fl["starts"],
            fl["agent_i32"],
            fl["agent_i64"],
            fl["agent_eps"],
            fl["rng"],
            fl["run_i32"],
            fl["run_i64"],
            fl["run_f64"],
            fl["counters"],
            self._claim,
            max(1, min(self.threads, live)),
            int(rounds),
            self.exact,
        )

    @property
    def exact(self) -> bool:
        return self.flat["value"].dtype == np.int32
