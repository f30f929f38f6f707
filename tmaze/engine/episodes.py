"""The episode protocol both engines share: a run's parameters and an agent's state as local
structs, their load and store, and the claim, start, epsilon and end of an episode.

Each engine keeps only its scheduling (tmaze.engine.kernels: all threads on one run, agents
racing; tmaze.engine.packed_kernels: one thread per run, agents in turn). Imported by them after
runtime.init, never at package import.
"""

from collections import namedtuple

from tmaze.engine import runtime
from tmaze.engine.frontier_funcs import frontier_start, mark_valued
from tmaze.engine.funcs import (
    RANDOM_TIES,
    greedy_action,
    is_valued,
    learns,
    next_random,
    prune_dead_end,
    slot,
    step,
    target,
    trail_cell,
    trail_record,
    trail_replay,
    uniform_index,
    update,
)
from tmaze.engine.layout import (
    AGENT_OFF,
    ALPHA,
    BASE,
    CELLS,
    COVER_TARGET,
    DECAY,
    EP_MOVES,
    EPISODE,
    EPISODES,
    EPS_MAX,
    EPS_MIN,
    FINISHED,
    FLAGS,
    FRONTIER,
    GAMMA,
    GOAL,
    IN_EPISODE,
    MAX_MOVES,
    N_STARTS,
    PHASE,
    POS,
    PREV,
    REPLAY,
    RESPAWN,
    REWARD,
    RNG,
    SHORTEST,
    START,
    START_MODE,
    START_OFF,
    STOP_SOLVED,
    THR,
    TIE_FIRST,
    TRACK,
    TRAIL_HEAD,
    TRAIL_K,
    TRAIL_LEN,
    TRAIL_OFF,
    VARIED,
    WIDTH,
    WORKERS,
)

ti = runtime.taichi()
i32, i64, u64, f64 = ti.i32, ti.i64, ti.u64, ti.f64

Arrays = namedtuple(
    "Arrays", "value mask lists seen agent_i32 agent_i64 trail run_i32 run_i64 run_f64"
)
"""A kernel's arrays (tmaze.engine.layout), bundled at compile time (`ti.static`) so that funcs
take them as one template argument."""

Agent = ti.types.struct(
    w=i32,
    s=i32,
    prev=i32,
    phase=i32,
    head=i32,
    tlen=i32,
    tb=i32,
    k=i64,
    e=i64,
    thr=u64,
    z=u64,
    moves=i64,
    ended=i64,
    reached=i64,
    maxed=i64,
    pruned=i64,
    valued=i64,
)
"""One agent's state in registers while a thread moves it (w: its worker, whose frontier
segment it appends to, set by the asynchronous engine's schedule; cells as global indices; tb:
where its trail begins), and its counts since it was loaded."""

RunParams = ti.types.struct(
    row=i32,
    base=i32,
    cells=i32,
    start=i32,
    goal=i32,
    width=i32,
    workers=i32,
    offsets=ti.types.vector(4, i32),
    flags=i32,
    start_mode=i32,
    ties=u64,
    solve_at=i32,
    starts_at=i32,
    n_starts=i32,
    frontier_at=i32,
    agent_at=i32,
    trail_at=i32,
    trail_k=i32,
    shortest=i32,
    episodes=i64,
    max_moves=i64,
    cover_target=i64,
    gamma=f64,
    alpha=f64,
    reward=f64,
    eps_min=f64,
    eps_max=f64,
    decay=f64,
)
"""A run's parameters, cells as global indices (base: its first cell; solve_at: the start when
the run stops once solved, else -1: one test per move, no flag)."""


@ti.func
def load_run(b: ti.template(), r, m: ti.template()):
    """Row r's parameters (m: the kernel's Compiled)."""
    base = b.run_i32[r, BASE]
    flags = b.run_i32[r, FLAGS]
    start = base + b.run_i32[r, START]
    starts_at = b.run_i32[r, START_OFF]
    return RunParams(
        row=r,
        base=base,
        cells=b.run_i32[r, CELLS],
        start=start,
        goal=base + b.run_i32[r, GOAL],
        width=b.run_i32[r, WIDTH],
        workers=ti.max(1, b.run_i32[r, WORKERS]),
        offsets=ti.Vector([step(a, b.run_i32[r, WIDTH]) for a in ti.static(range(4))]),
        flags=flags,
        start_mode=b.run_i32[r, START_MODE],
        ties=ti.select(flags & TIE_FIRST, u64(0), u64(RANDOM_TIES)),
        solve_at=ti.select(flags & STOP_SOLVED, start, -1),
        starts_at=starts_at,
        n_starts=b.run_i32[r, N_STARTS],
        frontier_at=starts_at + b.run_i32[r, N_STARTS],
        agent_at=b.run_i32[r, AGENT_OFF],
        trail_at=b.run_i32[r, TRAIL_OFF],
        trail_k=b.run_i32[r, TRAIL_K],
        shortest=b.run_i32[r, SHORTEST],
        episodes=b.run_i64[r, EPISODES * m.stride],
        max_moves=b.run_i64[r, MAX_MOVES * m.stride],
        cover_target=b.run_i64[r, COVER_TARGET * m.stride],
        gamma=b.run_f64[r, GAMMA],
        alpha=b.run_f64[r, ALPHA],
        reward=b.run_f64[r, REWARD],
        eps_min=b.run_f64[r, EPS_MIN],
        eps_max=b.run_f64[r, EPS_MAX],
        decay=b.run_f64[r, DECAY],
    )


@ti.func
def explore_threshold(eps):
    """An explore move is a draw whose top 32 bits fall below epsilon * 2^32."""
    return ti.cast(eps * 4294967296.0, u64)


@ti.func
def episode_epsilon(run: ti.template(), e):
    """(epsilon, its explore threshold) of global episode e under the run's decay schedule."""
    eps = run.eps_min + (run.eps_max - run.eps_min) * ti.exp(-run.decay * ti.cast(e, f64))
    return eps, explore_threshold(eps)


@ti.func
def load_agent(i, b: ti.template(), run: ti.template()):
    """Agent i (a global row) of the run, cells as global indices, counts zero."""
    prev = b.agent_i32[i, PREV]
    return Agent(
        w=0,
        s=run.base + b.agent_i32[i, POS],
        prev=ti.select(prev >= 0, run.base + prev, -1),
        phase=b.agent_i32[i, PHASE],
        head=b.agent_i32[i, TRAIL_HEAD],
        tlen=b.agent_i32[i, TRAIL_LEN],
        tb=run.trail_at + (i - run.agent_at) * run.trail_k,
        k=b.agent_i64[i, EP_MOVES],
        e=b.agent_i64[i, EPISODE],
        thr=ti.cast(b.agent_i64[i, THR], u64),
        z=ti.cast(b.agent_i64[i, RNG], u64),
        moves=0,
        ended=0,
        reached=0,
        maxed=0,
        pruned=0,
        valued=0,
    )


@ti.func
def store_agent(i, ag: ti.template(), b: ti.template(), run: ti.template()):
    """Agent i's state back into its rows (its counts: add_counts)."""
    b.agent_i32[i, PHASE] = ag.phase
    b.agent_i32[i, POS] = ag.s - run.base
    b.agent_i32[i, PREV] = ti.select(ag.prev >= 0, ag.prev - run.base, -1)
    b.agent_i32[i, TRAIL_HEAD] = ag.head
    b.agent_i32[i, TRAIL_LEN] = ag.tlen
    b.agent_i64[i, EP_MOVES] = ag.k
    b.agent_i64[i, EPISODE] = ag.e
    b.agent_i64[i, RNG] = ti.cast(ag.z, i64)
    b.agent_i64[i, THR] = ti.cast(ag.thr, i64)


Counts = ti.types.struct(moves=i64, ended=i64, reached=i64, maxed=i64, pruned=i64, valued=i64)
"""A thread's sums of its agents' counts (an asynchronous worker's, added to the run's counters
once per launch: the other workers write the same cache lines)."""


@ti.func
def add_counts(t: ti.template(), ag: ti.template()):
    """Add the agent's counts since its load to t (Counts, or a packed run's Tally)."""
    t.moves += ag.moves
    t.ended += ag.ended
    t.reached += ag.reached
    t.maxed += ag.maxed
    t.pruned += ag.pruned
    t.valued += ag.valued


@ti.func
def claim_episode(next_episode: ti.template(), stopped, episodes):
    """The run's next global episode index (`episodes` once the budget is spent or the run
    stopped): one counter per run keeps the budget exact whatever the agents (an atomic add:
    threads of the asynchronous engine race for it)."""
    e = i64(episodes)
    if not stopped:
        e = ti.atomic_add(next_episode, i64(1))
    return e


@ti.func
def episode_start(ag: ti.template(), b: ti.template(), run: ti.template(), m: ti.template(), mode):
    """The cell an episode starts from: the run's start, (varied) uniform over its start cells,
    or (frontier) a cell next to the learned region."""
    s = run.start
    if mode == VARIED:
        pick = uniform_index(next_random(ag.z) >> u64(32), run.n_starts)
        s = run.base + b.lists[run.starts_at + pick]
    elif ti.static(m.track or m.extras):  # compiled in where frontier runs may be
        if mode == FRONTIER:
            s = frontier_start(ag.z, ag.w, b, run, m)
    return s


@ti.func
def begin_episode(
    ag: ti.template(), e, b: ti.template(), run: ti.template(), m: ti.template(), mode
):
    """Place the agent at the start of episode e (a claim_episode), or finish it past the budget."""
    ag.e = e
    ag.phase = FINISHED
    if e < run.episodes:
        ag.phase = IN_EPISODE
        ag.k = 0
        ag.prev = -1
        ag.head = 0
        ag.tlen = 0
        _, ag.thr = episode_epsilon(run, e)
        ag.s = episode_start(ag, b, run, m, mode)


@ti.func
def start_valued(b: ti.template(), run: ti.template(), exact: ti.template()):
    """The greedy heuristic's stop after an episode: Q(start, .) has a value."""
    return is_valued(b.value, b.mask, run.start, exact, False)


@ti.func
def end_moves(ag: ti.template(), run: ti.template(), ended):
    """After the agent's moves: an episode at max moves (not at the goal) ends there, also when the
    last move ended it otherwise (it counts as at max moves too). Returns whether it ended."""
    done = ended
    if ag.k >= run.max_moves and ag.s != run.goal:
        done = True
        ag.maxed += 1
    if done:
        ag.ended += 1
    return done


# -- a move's update: the same for both engines ---------------------------------------------


@ti.func
def switch(static_on: ti.template(), run: ti.template(), bit, m: ti.template()):
    """A switch of the move loop: compiled in (static_on), or the run's FLAGS bit (m.per_run)."""
    on = False
    if ti.static(m.per_run):
        on = (run.flags & bit) != 0
    elif ti.static(static_on):
        on = True
    return on


@ti.func
def prune(ag: ti.template(), s2, bits, a, b: ti.template(), run: ti.template(), m: ti.template()):
    """Dead-end pruning of move ag.s -> s2 (bits: ag.s's action mask); returns whether it cut, and
    then the move's update is skipped. A replaying agent drops the cut move s2 -> s from its
    trail: the trail stays a walk of real moves."""
    cut, removed = prune_dead_end(b.mask, ag.s, s2, ag.prev, bits, a, run.goal)
    if removed:  # the bit removed: count it once
        ag.pruned += 1
    if ti.static(m.per_run or m.replay):
        if switch(m.replay, run, REPLAY, m):
            if cut and ag.tlen > 0:
                ag.tlen -= 1
    return cut


@ti.func
def mark_trail(ag: ti.template(), b: ti.template(), run: ti.template(), m: ti.template()):
    """After a replay: every cell of the replayed moves has a value now."""
    for j in range(ag.tlen):
        sj, _ = trail_cell(b.trail, run.trail_k, ag, j)
        mark_valued(sj, ag, b, run, m)


@ti.func
def learn(ag: ti.template(), a, s2, best2, b: ti.template(), run: ti.template(), m: ti.template()):
    """The update of move ag.s -> s2 (action a; best2: the best of s2's masked values); returns
    True when a replay ends the episode (respawn). Replay: a move into a valued cell replays the
    trail, any other is recorded. Tracking: every cell this gives a value is marked (the frontier
    grows past it, the valued cells are counted)."""
    ended = False
    sa = slot(ag.s, a)
    t = target(best2, s2, run, m.exact)
    update(b.value, sa, t, run, m.exact)
    if ti.static(m.per_run or m.track):
        if switch(m.track, run, TRACK, m):
            valued = False
            if ti.static(m.exact):
                valued = learns(t, True)
            else:
                valued = learns(b.value[sa], False)
            if valued:
                mark_valued(ag.s, ag, b, run, m)
    if ti.static(m.exact and (m.per_run or m.replay)):
        if switch(m.replay, run, REPLAY, m):
            if learns(t, True):
                trail_replay(b, run.trail_k, ag, ag.s, run, True)
                if ti.static(m.per_run or m.track):
                    if switch(m.track, run, TRACK, m):
                        mark_trail(ag, b, run, m)
                ag.head = 0
                ag.tlen = 0
                if switch(m.respawn, run, RESPAWN, m):
                    ended = True
            else:
                trail_record(b.trail, run.trail_k, ag.s, a, ag)
    return ended


@ti.func
def greedy_length(b: ti.template(), run: ti.template(), exact: ti.template()):
    """Moves of the greedy path from the start (first best action) to the goal, or -1 when it
    does not get there within the run's free cells."""
    return greedy_moves(b.value, b.mask, run.start, run.goal, run.width, run.n_starts + 1, exact)


@ti.func
def greedy_moves(
    value: ti.template(), mask: ti.template(), start, goal, width, limit, exact: ti.template()
):
    """Moves of the greedy path from `start` (first best action) to `goal`, or -1 when it does
    not get there within `limit` moves (a cycle never does)."""
    s = start
    n = 0
    while s != goal and n < limit:
        s = greedy_next(value, mask, s, width, exact)
        n += 1
        if s < 0:
            n = limit
    return ti.select(s == goal, n, -1)


@ti.func
def greedy_next(value: ti.template(), mask: ti.template(), s, width, exact: ti.template()):
    """The cell the first best action of s leads to, or -1 when no action of s has a value."""
    bits = ti.cast(mask[s], i32)
    nxt = -1
    if bits != 0:
        a = greedy_action(value, s, bits, u64(0), exact, True)
        if learns(value[slot(s, a)], exact):
            nxt = s + step(a, width)
    return nxt
