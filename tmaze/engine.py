"""Taichi kernels: many epsilon-greedy agents over one shared, masked Q field. The only module that
imports taichi, and only when an Engine is made, so the CLI, parsing and metrics start instantly.

Representation (cell index s = r * W + c; action a: 0 up, 1 down, 2 left, 3 right; opposite = a ^ 1):
  mask[s]        u8, bit a set while action a exists (it leads into a free cell and was not pruned)
  value[4s + a]  exact mode (learning rate 1): i32 D = moves to the goal after taking a, UNKNOWN if not
                 learned; Q = reward * gamma^D exactly, so a larger Q is a smaller D and the Bellman
                 update max is an atomic min. Float mode (alpha < 1): f64 Q itself (eq. 1).
  Values of removed actions are never read (every max looks at the mask first).
Every array is a numpy array owned by the Engine and passed to the kernels (zero-copy on the CPU);
callers get copies.
"""

import contextlib
import io
import os

import numpy as np

UNKNOWN = np.int32(2**30)
"""D of an action whose value is not learned yet (Q = 0)."""

# agent_i32 columns
POS, PREV, PHASE, TRAIL_HEAD, TRAIL_LEN = range(5)
# agent phases
NEEDS_EPISODE, IN_EPISODE, FINISHED = 0, 1, 2
# agent_i64 columns
EP_MOVES, EPISODE = range(2)
# counters
NEXT_EPISODE, MOVES, EPISODES_ENDED, PRUNED, STOP, AT_MAX_MOVES, REACHED_GOAL = range(7)
N_COUNTERS = 8
STRIDE = 8
"""Counters sit 64 bytes apart: the stop flag is read every move, the others written often."""

# A parallel range-for of fewer than ~1024 iterations runs on one thread, so the worker loop runs over
# n_workers * BLOCK iterations and only every BLOCK-th one does work (with 512, two workers still
# often shared one thread: measured).
BLOCK = 1024

_ti = None
_kernels = None
_threads = None


def _taichi(threads: int):
    """Import and init Taichi once per process (again only if the thread count changes)."""
    global _ti, _kernels, _threads
    if _ti is None:
        os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
        os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
        import taichi

        _ti = taichi
    if _threads != threads:
        if _threads is not None:
            _ti.reset()
        # ti.init prints "[Taichi] Starting on arch" with a bare print: keep stdout clean for --json.
        with contextlib.redirect_stdout(io.StringIO()):
            _ti.init(arch=_ti.cpu, cpu_max_num_threads=threads, default_ip=_ti.i32, default_fp=_ti.f64,
                     log_level=_ti.ERROR)
        _threads = threads
        _kernels = _build_kernels(_ti)
    return _kernels


def _build_kernels(ti):
    """Define the kernels (they need taichi imported, hence a function)."""
    i32, i64, u8, u64, f64 = ti.i32, ti.i64, ti.u8, ti.u64, ti.f64
    nd = ti.types.ndarray
    BIG = int(UNKNOWN)

    @ti.func
    def mix64(z):
        """splitmix64 output function: agent streams are z, z + GOLDEN, z + 2 GOLDEN, ... hashed."""
        z = (z ^ (z >> u64(30))) * u64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> u64(27))) * u64(0x94D049BB133111EB)
        return z ^ (z >> u64(31))

    @ti.func
    def nth_action(bits, n):
        """The n-th (0-based) set bit of a 4-bit action mask."""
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
        """Cell index offset of action a (up, down, left, right)."""
        return ti.select(a == 0, -width, ti.select(a == 1, width, ti.select(a == 2, -1, 1)))

    @ti.func
    def popcount4(bits):
        return (bits & 1) + ((bits >> 1) & 1) + ((bits >> 2) & 1) + ((bits >> 3) & 1)

    @ti.func
    def uniform_index(bits32, n):
        """Uniform in [0, n) from 32 random bits (multiply-shift)."""
        return ti.cast((bits32 * ti.cast(n, u64)) >> u64(32), i32)

    @ti.func
    def masked4(value: ti.template(), s, bits, exact: ti.template()):
        """The four action values at s, a sentinel worse than any value where an action is not
        available (they share a cache line: reading and selecting beats branching per action)."""
        worst = BIG + 1 if ti.static(exact) else -1.0
        return ti.Vector([ti.select((bits >> a) & 1, value[4 * s + a], worst)
                          for a in ti.static(range(4))])

    @ti.func
    def best_of(v, exact: ti.template()):
        """The best of four values: the least D, or the largest Q."""
        best = v[0]
        if ti.static(exact):
            best = ti.min(ti.min(v[0], v[1]), ti.min(v[2], v[3]))
        else:
            best = ti.max(ti.max(v[0], v[1]), ti.max(v[2], v[3]))
        return best

    @ti.func
    def best_value(value: ti.template(), mask: ti.template(), s, exact: ti.template()):
        """max Q over the actions available at s: min D (UNKNOWN if none) or max Q (0 if none)."""
        best = best_of(masked4(value, s, ti.cast(mask[s], i32), exact), exact)
        if ti.static(exact):
            best = ti.min(best, BIG)
        else:
            best = ti.max(best, 0.0)
        return best

    @ti.func
    def greedy_action(value: ti.template(), s, bits, bits32, exact: ti.template(),
                      tie_first: ti.template()):
        """argmax Q over the available actions; ties at random (or the first, as the paper's code)."""
        v = masked4(value, s, bits, exact)
        best = best_of(v, exact)
        ties = (ti.cast(v[0] == best, i32) | (ti.cast(v[1] == best, i32) << 1)
                | (ti.cast(v[2] == best, i32) << 2) | (ti.cast(v[3] == best, i32) << 3)) & bits
        choice = 0
        if ti.static(tie_first):
            choice = nth_action(ties, 0)
        else:
            n = popcount4(ties)
            choice = nth_action(ties, 0)
            if n > 1:
                choice = nth_action(ties, uniform_index(bits32, n))
        return choice

    @ti.func
    def replay_trail(i, s, head, n, value: ti.template(), mask: ti.template(),
                     trail: ti.template()):
        """Walk agent i's n recorded moves backwards from s, a Bellman update on each. Exact for
        learning rate 1: each recorded move really happened."""
        K = trail.shape[1]
        nxt = s
        j = n - 1
        while j >= 0:
            slot = head + j
            if slot >= K:
                slot -= K
            code = trail[i, slot]
            sj = code >> 2
            aj = code & 3
            target = best_value(value, mask, nxt, True) + 1
            if target < value[4 * sj + aj]:
                ti.atomic_min(value[4 * sj + aj], target)
            # no early stop where nothing improves: a random walk doubles back all the time, and
            # the moves before such a loop still gain from the value the trail brought
            nxt = sj
            j -= 1

    @ti.kernel
    def run_chunk(value: nd(), mask: nd(dtype=u8, ndim=1), starts: nd(dtype=i32, ndim=1),
                  agent_i32: nd(dtype=i32, ndim=2), agent_i64: nd(dtype=i64, ndim=2),
                  agent_eps: nd(dtype=f64, ndim=1), rng: nd(dtype=u64, ndim=1),
                  trail: nd(dtype=i32, ndim=2), counters: nd(dtype=i64, ndim=1),
                  n_workers: i32, budget: i64, episodes: i64, max_moves: i64,
                  start_cell: i32, goal_cell: i32, width: i32,
                  gamma: f64, alpha: f64, reward: f64, eps_min: f64, eps_max: f64, decay: f64,
                  exact: ti.template(), deadend: ti.template(), greedy: ti.template(),
                  varied: ti.template(), tie_first: ti.template(), replay: ti.template(),
                  respawn: ti.template()):
        n_agents = agent_i32.shape[0]
        K = trail.shape[1]
        for w in range(n_workers * BLOCK):
            if w % BLOCK == 0:
                i = w // BLOCK
                while i < n_agents:
                    # an agent's state lives in registers for the chunk: agents of other threads
                    # share cache lines of these arrays, and per-move writes there would thrash
                    phase = agent_i32[i, PHASE]
                    s = agent_i32[i, POS]
                    prev = agent_i32[i, PREV]
                    head = agent_i32[i, TRAIL_HEAD]
                    tlen = agent_i32[i, TRAIL_LEN]
                    k = agent_i64[i, EP_MOVES]
                    e = agent_i64[i, EPISODE]
                    eps = agent_eps[i]
                    z = rng[i]
                    thr = ti.cast(eps * 4294967296.0, u64)
                    moves = i64(0)
                    ended_count = i64(0)
                    reached_count = i64(0)
                    maxed_count = i64(0)
                    while moves < budget and phase != FINISHED:
                        if phase == NEEDS_EPISODE:
                            # the next global episode: an atomic counter keeps the budget exact
                            e = i64(episodes)
                            if counters[STOP * STRIDE] == 0:
                                e = ti.atomic_add(counters[NEXT_EPISODE * STRIDE], i64(1))
                            if e < episodes:
                                phase = IN_EPISODE
                                k = 0
                                prev = -1
                                head = 0
                                tlen = 0
                                eps = eps_min + (eps_max - eps_min) * ti.exp(-decay * ti.cast(e, f64))
                                thr = ti.cast(eps * 4294967296.0, u64)
                                if ti.static(varied):
                                    z += u64(0x9E3779B97F4A7C15)
                                    r0 = mix64(z)
                                    s = starts[uniform_index(r0 >> u64(32), starts.shape[0])]
                                else:
                                    s = start_cell
                            else:
                                phase = FINISHED
                            continue
                        if counters[STOP * STRIDE] != 0:
                            phase = FINISHED  # greedy stop: episodes still in flight are abandoned
                            continue
                        bits = ti.cast(mask[s], i32)
                        ended = False
                        if bits == 0:
                            ended = True  # a cell with no way out: the episode cannot go on
                        else:
                            z += u64(0x9E3779B97F4A7C15)
                            r = mix64(z)
                            low = r & u64(0xFFFFFFFF)
                            a = 0
                            # epsilon-greedy: explore with probability epsilon (top 32 bits)
                            if (r >> u64(32)) < thr:
                                a = nth_action(bits, uniform_index(low, popcount4(bits)))
                            else:
                                a = greedy_action(value, s, bits, low, exact, tie_first)
                            s2 = s + step(a, width)
                            moves += 1
                            k += 1
                            pruned = False
                            if ti.static(deadend):
                                # s -> s2 goes straight back to where the agent came from, and s's
                                # only action is this very one: s is a dead end, cut s2 -> s. Testing
                                # "only action == a" (not "one action left") stays right when another
                                # agent prunes s concurrently; masks only ever lose bits.
                                if s2 == prev and bits == (1 << a) and s2 != goal_cell:
                                    back = 1 << (a ^ 1)
                                    old = ti.atomic_and(mask[s2], ti.cast(~back & 15, u8))
                                    if ti.cast(old, i32) & back:
                                        ti.atomic_add(counters[PRUNED * STRIDE], i64(1))
                                    pruned = True
                                    if ti.static(replay):
                                        # drop s2 -> s from the trail: it stays a walk of real moves
                                        if tlen > 0:
                                            tlen -= 1
                            if not pruned:
                                if ti.static(exact):
                                    target = 0
                                    if s2 != goal_cell:
                                        target = best_value(value, mask, s2, True)
                                        if target < BIG:
                                            target += 1
                                    if target < value[4 * s + a]:
                                        # racing agents: min keeps the best, never loses a value
                                        ti.atomic_min(value[4 * s + a], target)
                                    if ti.static(replay):
                                        if target < BIG:
                                            replay_trail(i, s, head, tlen, value, mask, trail)
                                            head = 0
                                            tlen = 0
                                            if ti.static(respawn):
                                                ended = True
                                        else:
                                            slot = head + tlen
                                            if slot >= K:
                                                slot -= K
                                            trail[i, slot] = (s << 2) | a
                                            if tlen < K:
                                                tlen += 1
                                            else:  # full: forget the oldest
                                                head += 1
                                                if head == K:
                                                    head = 0
                                else:
                                    r2 = 0.0
                                    future = 0.0
                                    if s2 == goal_cell:
                                        r2 = reward
                                    else:
                                        future = best_value(value, mask, s2, False)
                                    q = value[4 * s + a]
                                    q_new = q + alpha * (r2 + gamma * future - q)
                                    if q_new > q:
                                        # values only grow toward the fixed point: max is the update
                                        ti.atomic_max(value[4 * s + a], q_new)
                            prev = s
                            s = s2
                            if s2 == goal_cell:
                                ended = True
                                reached_count += 1
                            elif k >= max_moves:
                                ended = True
                                maxed_count += 1
                        if ended:
                            ended_count += 1
                            phase = NEEDS_EPISODE
                            if ti.static(greedy):
                                # greedy heuristic: stop once Q(start) has a value
                                known = False
                                if ti.static(exact):
                                    known = best_value(value, mask, start_cell, True) < BIG
                                else:
                                    known = best_value(value, mask, start_cell, False) > 0.0
                                if known:
                                    counters[STOP * STRIDE] = 1
                    agent_i32[i, PHASE] = phase
                    agent_i32[i, POS] = s
                    agent_i32[i, PREV] = prev
                    agent_i32[i, TRAIL_HEAD] = head
                    agent_i32[i, TRAIL_LEN] = tlen
                    agent_i64[i, EP_MOVES] = k
                    agent_i64[i, EPISODE] = e
                    agent_eps[i] = eps
                    rng[i] = z
                    ti.atomic_add(counters[MOVES * STRIDE], moves)
                    ti.atomic_add(counters[EPISODES_ENDED * STRIDE], ended_count)
                    ti.atomic_add(counters[REACHED_GOAL * STRIDE], reached_count)
                    ti.atomic_add(counters[AT_MAX_MOVES * STRIDE], maxed_count)
                    i += n_workers

    @ti.kernel
    def count_valued(value: nd(dtype=i32, ndim=1), mask: nd(dtype=u8, ndim=1), goal_cell: i32) -> i64:
        """Cells other than the goal with a learned available action (exact mode): in exact mode
        these are exactly the cells whose greedy path reaches the goal."""
        n = i64(0)
        for s in range(mask.shape[0]):
            if s != goal_cell and best_value(value, mask, s, True) < BIG:
                n += 1
        return n

    @ti.kernel
    def greedy_walk(value: nd(), mask: nd(dtype=u8, ndim=1), path: nd(dtype=i32, ndim=1),
                    start_cell: i32, goal_cell: i32, width: i32, exact: ti.template()) -> i32:
        """Follow the first best action from start_cell into `path` (start included) until the
        goal, a cell without a valued action, or len(path) cells; returns the cells written."""
        n = 0
        for _ in range(1):  # one serial walk
            s = start_cell
            path[0] = s
            n = 1
            while s != goal_cell and n < path.shape[0]:
                bits = ti.cast(mask[s], i32)
                if bits == 0:
                    break
                a = greedy_action(value, s, bits, u64(0), exact, True)
                valued = False
                if ti.static(exact):
                    valued = value[4 * s + a] < BIG
                else:
                    valued = value[4 * s + a] > 0.0
                if not valued:
                    break
                s += step(a, width)
                path[n] = s
                n += 1
        return n

    return {"run_chunk": run_chunk, "count_valued": count_valued, "greedy_walk": greedy_walk}


class Engine:
    """The Taichi side of one learning run: arrays, kernels, and chunked stepping.

    grid: (H, W) uint8, 1 = free; start, goal: cell indices r * W + c; starts: cells an episode may
    start from when `varied` (free cells but the goal). Flags are compile-time: each combination is
    compiled once per process (and cached on disk by Taichi).
    """

    def __init__(self, grid, start, goal, *, agents, threads, seed, episodes, max_moves, gamma,
                 alpha, reward, eps_min, eps_max, decay, deadend, greedy, varied, tie_first,
                 replay, respawn, trail_length):
        self._kernels = _taichi(threads)
        h, w = grid.shape
        self.width = w
        self.goal = goal
        self.exact = alpha == 1.0
        free = np.asarray(grid, dtype=bool).ravel()
        self.mask = initial_mask(grid)
        self.value = (np.full(4 * h * w, UNKNOWN, np.int32) if self.exact
                      else np.zeros(4 * h * w, np.float64))
        self.starts = np.flatnonzero(free & (np.arange(h * w) != goal)).astype(np.int32)
        self.agent_i32 = np.zeros((agents, 5), np.int32)
        self.agent_i32[:, POS] = start
        self.agent_i64 = np.zeros((agents, 2), np.int64)
        self.agent_eps = np.zeros(agents, np.float64)
        # agent i's stream starts at a splitmix64 hash of (seed, i): independent per agent
        self.rng = _agent_seeds(seed, agents)
        self.trail = np.zeros((agents, trail_length if replay else 1), np.int32)
        self.counters = np.zeros(N_COUNTERS * STRIDE, np.int64)
        self.n_workers = max(1, min(agents, threads))
        self._scalars = (episodes, max_moves, start, goal, w, gamma, alpha, reward, eps_min,
                         eps_max, decay)
        self._path = None
        self._flags = (self.exact, deadend, greedy, varied, tie_first, replay, respawn)

    def run_chunk(self, moves_per_agent: int) -> None:
        """Advance every agent by up to `moves_per_agent` moves (0 compiles and does nothing)."""
        self._kernels["run_chunk"](
            self.value, self.mask, self.starts, self.agent_i32, self.agent_i64, self.agent_eps,
            self.rng, self.trail, self.counters, self.n_workers, int(moves_per_agent),
            *self._scalars, *self._flags)

    def valued_cells(self) -> int:
        """Exact mode: how many cells but the goal have a learned available action."""
        return int(self._kernels["count_valued"](self.value, self.mask, self.goal))

    def greedy_path(self, start: int, max_moves: int) -> np.ndarray:
        """Cells of the greedy path from `start` (first best action, ties to the lowest index), at
        most `max_moves` moves; it ends at the goal when the policy leads there."""
        if self._path is None or self._path.size != max_moves + 1:
            self._path = np.zeros(max_moves + 1, np.int32)
        n = self._kernels["greedy_walk"](self.value, self.mask, self._path, start,
                                         self.goal, self.width, self.exact)
        return self._path[:n].copy()

    def counter(self, index: int) -> int:
        return int(self.counters[index * STRIDE])

    @property
    def finished(self) -> bool:
        """No agent has an episode left to run."""
        return bool(np.all(self.agent_i32[:, PHASE] == FINISHED))

    def agent_cells(self) -> np.ndarray:
        """Cell indices of the agents in an episode."""
        return self.agent_i32[self.agent_i32[:, PHASE] == IN_EPISODE, POS].copy()


def initial_mask(grid) -> np.ndarray:
    """Bit a of cell s set when action a leads into a free cell (off-grid is wall)."""
    free = np.asarray(grid, dtype=bool)
    padded = np.pad(free, 1)
    up, down = padded[:-2, 1:-1], padded[2:, 1:-1]
    left, right = padded[1:-1, :-2], padded[1:-1, 2:]
    bits = up * 1 | down * 2 | left * 4 | right * 8
    return np.where(free, bits, 0).astype(np.uint8).ravel()


def _agent_seeds(seed: int, agents: int) -> np.ndarray:
    """splitmix64 of (seed, agent index): a distinct, reproducible stream start per agent."""
    with np.errstate(over="ignore"):
        x = (np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15)
             + np.arange(agents, dtype=np.uint64) * np.uint64(0xD1B54A32D192ED03))
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return x ^ (x >> np.uint64(31))
