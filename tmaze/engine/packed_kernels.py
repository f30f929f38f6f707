"""The packed engine's kernel: many independent runs per launch, each advanced by one thread.

Imported lazily by tmaze.engine.packed (after runtime.init), never at package import. Inside the
kernel a cell is a global index (the run's first cell + r * W + c), so the asynchronous engine's
@ti.funcs (tmaze.engine.funcs) read a run's slices of the flat value and mask buffers unchanged.
One thread per run: their atomics never contend.
"""

from tmaze.engine import runtime
from tmaze.engine.funcs import (
    choose_action,
    exact_target,
    float_update,
    is_valued,
    lower_value,
    masked4,
    next_random,
    prune_dead_end,
    step,
    uniform_index,
)
from tmaze.engine.layout import (
    AT_MAX_MOVES,
    BLOCK,
    EP_MOVES,
    EPISODE,
    EPISODES_ENDED,
    FINISHED,
    IN_EPISODE,
    MOVES,
    NEEDS_EPISODE,
    NEXT_EPISODE,
    PHASE,
    POS,
    PREV,
    PRUNED,
    REACHED_GOAL,
    STOP,
)
from tmaze.engine.packed_layout import (
    AGENT_OFF,
    ALPHA,
    CELL_OFF,
    DEADEND,
    DECAY,
    DONE,
    EPISODES,
    EPS_MAX,
    EPS_MIN,
    FLAGS,
    GAMMA,
    GOAL,
    GREEDY,
    MAX_MOVES,
    N_AGENTS,
    N_STARTS,
    QUANTUM,
    REWARD,
    START,
    START_OFF,
    STOP_SOLVED,
    STOPPED_GREEDY,
    STOPPED_SOLVED,
    TIE_FIRST,
    VARIED,
    WIDTH,
)

ti = runtime.taichi()
i32, i64, u8, u64, f64 = ti.i32, ti.i64, ti.u8, ti.u64, ti.f64
nd = ti.types.ndarray


@ti.func
def start_episode(
    r, e, run_i32: ti.template(), run_f64: ti.template(), starts: ti.template(), z: ti.template()
):
    """(first cell, epsilon) of global episode e: the start, or with a varied start a uniform
    draw over the run's start cells (from the agent's stream z)."""
    mb = run_i32[r, CELL_OFF]
    s = mb + run_i32[r, START]
    if run_i32[r, FLAGS] & VARIED:
        pick = uniform_index(next_random(z) >> u64(32), run_i32[r, N_STARTS])
        s = mb + starts[run_i32[r, START_OFF] + pick]
    eps_min, eps_max = run_f64[r, EPS_MIN], run_f64[r, EPS_MAX]
    return s, eps_min + (eps_max - eps_min) * ti.exp(-run_f64[r, DECAY] * ti.cast(e, f64))


@ti.func
def move(
    r,
    s,
    prev,
    bits,
    a,
    value: ti.template(),
    mask: ti.template(),
    run_i32: ti.template(),
    run_f64: ti.template(),
    counters: ti.template(),
    exact: ti.template(),
):
    """The move s -a-> s2: dead-end pruning or the Bellman update; returns s2."""
    flags = run_i32[r, FLAGS]
    mb = run_i32[r, CELL_OFF]
    goal = mb + run_i32[r, GOAL]
    s2 = s + step(a, run_i32[r, WIDTH])
    cut = False
    if flags & DEADEND:
        removed = 0
        cut, removed = prune_dead_end(mask, s, s2, prev, bits, a, goal)
        if removed:  # the bit removed: count it once
            counters[r, PRUNED] += 1
    if not cut:
        if ti.static(exact):
            lower_value(value, 4 * s + a, exact_target(value, mask, s2, goal, False))
        else:
            float_update(
                value,
                mask,
                4 * s + a,
                s2,
                goal,
                run_f64[r, GAMMA],
                run_f64[r, ALPHA],
                run_f64[r, REWARD],
                False,
            )
        # Q(start, .) changes only on a move from the start: `until solved` is seen at once
        if flags & STOP_SOLVED:
            start = mb + run_i32[r, START]
            if s == start:
                if is_valued(value, mask, start, exact, False):
                    counters[r, STOP] = STOPPED_SOLVED
    return s2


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
    """Agent i of run r takes up to QUANTUM moves; returns 1 while it has episodes left. Its
    state is in registers for the turn (cells as global indices), stored back after it."""
    mb = run_i32[r, CELL_OFF]
    goal, flags = mb + run_i32[r, GOAL], run_i32[r, FLAGS]
    episodes, max_moves = run_i64[r, EPISODES], run_i64[r, MAX_MOVES]
    phase, s, prev = agent_i32[i, PHASE], mb + agent_i32[i, POS], agent_i32[i, PREV]
    prev = ti.select(prev >= 0, mb + prev, -1)
    k, e, eps, z = agent_i64[i, EP_MOVES], agent_i64[i, EPISODE], agent_eps[i], rng[i]
    thr = ti.cast(eps * 4294967296.0, u64)
    moves = i64(0)
    while moves < QUANTUM and phase != FINISHED:
        if phase == NEEDS_EPISODE:
            # the run's next episode: its counter keeps the budget exact whatever the agents
            e = i64(episodes)
            if counters[r, STOP] == 0:
                e = counters[r, NEXT_EPISODE]
                counters[r, NEXT_EPISODE] = e + 1
            phase = FINISHED
            if e < episodes:
                phase, k, prev = IN_EPISODE, i64(0), -1
                s, eps = start_episode(r, e, run_i32, run_f64, starts, z)
                thr = ti.cast(eps * 4294967296.0, u64)
            continue
        if counters[r, STOP] != 0:
            phase = FINISHED  # the run stopped: episodes in flight are abandoned
            continue
        bits = ti.cast(mask[s], i32)
        ended = bits == 0  # a cell with no way out: the episode cannot go on
        if not ended:
            draw = next_random(z)
            a = 0
            if flags & TIE_FIRST:
                a = choose_action(masked4(value, s, bits, exact), bits, draw, thr, exact, True)
            else:
                a = choose_action(masked4(value, s, bits, exact), bits, draw, thr, exact, False)
            s2 = move(r, s, prev, bits, a, value, mask, run_i32, run_f64, counters, exact)
            moves += 1
            k += 1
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
                if is_valued(value, mask, mb + run_i32[r, START], exact, False):
                    counters[r, STOP] = STOPPED_GREEDY
    agent_i32[i, PHASE], agent_i32[i, POS] = phase, s - mb
    agent_i32[i, PREV] = ti.select(prev >= 0, prev - mb, -1)
    agent_i64[i, EP_MOVES], agent_i64[i, EPISODE], agent_eps[i], rng[i] = k, e, eps, z
    counters[r, MOVES] += moves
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
    """Advance every run not done by up to `rounds` turns of each of its agents, in order."""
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
