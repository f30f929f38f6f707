"""The packed engine's kernel: many independent runs per launch, each advanced by one thread.

Imported lazily by tmaze.engine.packed (after runtime.init), never at package import. Inside the
kernel a cell is a global index (the run's first cell + r * W + c), so the asynchronous engine's
@ti.funcs (tmaze.engine.funcs) read a run's slices of the flat value and mask buffers unchanged.
One thread per run: their atomics never contend, and a run's parameters and counters live in
registers while its thread advances it (stored back when it lets the run go).

Every run's values hold a wall value for non-actions, and pruning writes it into the action it
removes, so a cell's four values alone give its actions (one cache line per step, as the
asynchronous engine without pruning); the mask array is kept for the results and for exploring.
An agent moves through an episode in a loop of its own (episode_moves, after the asynchronous
engine's run_episode): the kernel holds one such loop with pruning and one without.
"""

from tmaze.engine import runtime
from tmaze.engine.agents import episode_epsilon, load_agent
from tmaze.engine.funcs import (
    RANDOM_TIES,
    best_of,
    epsilon_greedy,
    float_update_from,
    is_valued,
    lower_value,
    next_random,
    prune_dead_end,
    step,
    target_from,
    uniform_index,
    values4,
)
from tmaze.engine.layout import (
    AT_MAX_MOVES,
    BLOCK,
    EP_MOVES,
    EPISODE,
    EPISODES_ENDED,
    FINISHED,
    FLOAT_WALL,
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
    WALL,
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

Run = ti.types.struct(
    mb=i32,
    start=i32,
    goal=i32,
    offsets=ti.types.vector(4, i32),
    flags=i32,
    ties=u64,
    solve_at=i32,
    starts_at=i32,
    n_starts=i32,
    episodes=i64,
    max_moves=i64,
    gamma=f64,
    alpha=f64,
    reward=f64,
    eps_min=f64,
    eps_max=f64,
    decay=f64,
)
"""A run's parameters, cells as global indices (mb: its first cell); solve_at: the start when the
run stops once solved, else -1 (one test per move, no flag)."""

Tally = ti.types.struct(
    next_episode=i64,
    stop=i64,
    moves=i64,
    ended=i64,
    reached=i64,
    maxed=i64,
    pruned=i64,
)
"""A run's counters while its thread holds it (only that thread reads or writes them)."""


@ti.func
def load_run(r, run_i32: ti.template(), run_i64: ti.template(), run_f64: ti.template()):
    mb = run_i32[r, CELL_OFF]
    return Run(
        mb=mb,
        start=mb + run_i32[r, START],
        goal=mb + run_i32[r, GOAL],
        offsets=ti.Vector([step(a, run_i32[r, WIDTH]) for a in ti.static(range(4))]),
        flags=run_i32[r, FLAGS],
        ties=ti.select(run_i32[r, FLAGS] & TIE_FIRST, u64(0), u64(RANDOM_TIES)),
        solve_at=ti.select(run_i32[r, FLAGS] & STOP_SOLVED, mb + run_i32[r, START], -1),
        starts_at=run_i32[r, START_OFF],
        n_starts=run_i32[r, N_STARTS],
        episodes=run_i64[r, EPISODES],
        max_moves=run_i64[r, MAX_MOVES],
        gamma=run_f64[r, GAMMA],
        alpha=run_f64[r, ALPHA],
        reward=run_f64[r, REWARD],
        eps_min=run_f64[r, EPS_MIN],
        eps_max=run_f64[r, EPS_MAX],
        decay=run_f64[r, DECAY],
    )


@ti.func
def load_tally(r, counters: ti.template()):
    return Tally(
        next_episode=counters[r, NEXT_EPISODE],
        stop=counters[r, STOP],
        moves=counters[r, MOVES],
        ended=counters[r, EPISODES_ENDED],
        reached=counters[r, REACHED_GOAL],
        maxed=counters[r, AT_MAX_MOVES],
        pruned=counters[r, PRUNED],
    )


@ti.func
def store_tally(r, t: ti.template(), counters: ti.template()):
    counters[r, NEXT_EPISODE] = t.next_episode
    counters[r, STOP] = t.stop
    counters[r, MOVES] = t.moves
    counters[r, EPISODES_ENDED] = t.ended
    counters[r, REACHED_GOAL] = t.reached
    counters[r, AT_MAX_MOVES] = t.maxed
    counters[r, PRUNED] = t.pruned


@ti.func
def start_episode(run: ti.template(), starts: ti.template(), z: ti.template()):
    """The first cell of an episode: the start, or with a varied start a uniform draw over the
    run's start cells (from the agent's stream z)."""
    s = run.start
    if run.flags & VARIED:
        pick = uniform_index(next_random(z) >> u64(32), run.n_starts)
        s = run.mb + starts[run.starts_at + pick]
    return s


@ti.func
def episode_moves(
    run: ti.template(),
    t: ti.template(),
    ag: ti.template(),
    quota,
    value: ti.template(),
    mask: ti.template(),
    exact: ti.template(),
    deadend: ti.template(),
):
    """Move agent ag until its episode ends, it made `quota` moves or the run is solved (`until
    solved`); returns True when the episode ended. The loop counts one number, the episode's
    moves, up to the first of the two limits (max_moves, the quota). A cell's four values give
    its actions (walls hold the wall value), and each move hands the next one the values of the
    cell it moved to: only this thread writes the run's arrays, and a move writes at its own
    cell (pruning also at the next, whose values are read again then)."""
    wall = ti.static(WALL if exact else FLOAT_WALL)
    k0 = ag.k
    limit = k0 + ti.min(run.max_moves - k0, quota)
    v = values4(value, ag.s)
    best = best_of(v, exact)
    ended, solved = False, False
    while ag.k < limit:
        if best == wall:
            ended = True  # a cell with no way out: the episode cannot go on
            break
        s = ag.s
        bits = ti.cast(mask[s], i32)  # without pruning only an explore move needs it
        a = epsilon_greedy(v, best, bits, next_random(ag.z), ag.thr, run.ties)
        s2 = s + run.offsets[a]
        ag.k += 1
        v2 = values4(value, s2)
        cut = False
        if ti.static(deadend):
            removed = 0
            cut, removed = prune_dead_end(mask, s, s2, ag.prev, bits, a, run.goal)
            if cut:  # the removed action's value becomes a wall: the values keep giving the mask
                value[4 * s2 + (a ^ 1)] = wall
                v2 = values4(value, s2)  # read again (rare): a write at a variable index of
                # the vector would keep it in memory for every move
            if removed:  # the bit removed: count it once
                t.pruned += 1
        if not cut:
            if ti.static(exact):
                lower_value(value, 4 * s + a, target_from(best_of(v2, True), s2, run.goal))
            else:
                float_update_from(
                    value,
                    4 * s + a,
                    best_of(v2, False),
                    s2,
                    run.goal,
                    run.gamma,
                    run.alpha,
                    run.reward,
                )
            # Q(start, .) changes only on a move from the start: `until solved` is seen at once
            if s == run.solve_at:
                if is_valued(value, mask, run.start, exact, True):
                    t.stop = STOPPED_SOLVED
                    solved = True
        ag.prev, ag.s = s, s2
        v, best = v2, best_of(v2, exact)
        if s2 == run.goal:
            ended = True
            t.reached += 1
            break
        if solved:
            break
    if not ended and ag.k >= run.max_moves:
        ended = True
        t.maxed += 1
    return ended


@ti.func
def agent_turn(
    i,
    run: ti.template(),
    t: ti.template(),
    value: ti.template(),
    mask: ti.template(),
    starts: ti.template(),
    agent_i32: ti.template(),
    agent_i64: ti.template(),
    agent_eps: ti.template(),
    rng: ti.template(),
    exact: ti.template(),
):
    """Agent i of the run takes up to QUANTUM moves; returns 1 while it has episodes left. Its
    state is in registers for the turn (cells as global indices), stored back after it."""
    ag = load_agent(i, agent_i32, agent_i64, agent_eps, rng)
    ag.s += run.mb
    ag.prev = ti.select(ag.prev >= 0, run.mb + ag.prev, -1)
    quota = i64(QUANTUM)
    while quota > 0 and ag.phase != FINISHED:
        if ag.phase == NEEDS_EPISODE:
            # the run's next episode: its counter keeps the budget exact whatever the agents
            ag.e = run.episodes
            if t.stop == 0:
                ag.e = t.next_episode
                t.next_episode = ag.e + 1
            ag.phase = FINISHED
            if ag.e < run.episodes:
                ag.phase, ag.k, ag.prev = IN_EPISODE, i64(0), -1
                ag.s = start_episode(run, starts, ag.z)
                ag.eps, ag.thr = episode_epsilon(run, ag.e)
        elif t.stop != 0:
            ag.phase = FINISHED  # the run stopped: episodes in flight are abandoned
        else:
            k0 = ag.k
            ended = False
            # pruning shapes the move loop: one loop with it, one without, chosen per episode
            if run.flags & DEADEND:
                ended = episode_moves(run, t, ag, quota, value, mask, exact, True)
            else:
                ended = episode_moves(run, t, ag, quota, value, mask, exact, False)
            quota -= ag.k - k0
            t.moves += ag.k - k0
            if ended:
                t.ended += 1
                ag.phase = NEEDS_EPISODE
                if run.flags & GREEDY:  # the greedy heuristic: stop once Q(start) has a value
                    if is_valued(value, mask, run.start, exact, True):
                        t.stop = STOPPED_GREEDY
    agent_i32[i, PHASE], agent_i32[i, POS] = ag.phase, ag.s - run.mb
    agent_i32[i, PREV] = ti.select(ag.prev >= 0, ag.prev - run.mb, -1)
    agent_i64[i, EP_MOVES], agent_i64[i, EPISODE] = ag.k, ag.e
    agent_eps[i], rng[i] = ag.eps, ag.z
    return ti.cast(ag.phase != FINISHED, i32)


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
                if counters[r, DONE] == 0 and rounds > 0:
                    run = load_run(r, run_i32, run_i64, run_f64)
                    t = load_tally(r, counters)
                    first, n = run_i32[r, AGENT_OFF], run_i32[r, N_AGENTS]
                    turn, done = 0, 0
                    while turn < rounds and done == 0:
                        running = 0
                        for j in range(n):
                            running += agent_turn(
                                first + j,
                                run,
                                t,
                                value,
                                mask,
                                starts,
                                agent_i32,
                                agent_i64,
                                agent_eps,
                                rng,
                                exact,
                            )
                        if running == 0:
                            done = 1
                        turn += 1
                    store_tally(r, t, counters)
                    counters[r, DONE] = done
                r = ti.atomic_add(claim[0], 1)
