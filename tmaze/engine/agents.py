"""An asynchronous agent's state and episodes: its struct, held in registers for a chunk, its
load and store, the run's scalars, and the claim and start of an episode.

Imported by tmaze.engine.kernels (after runtime.init), never at package import.
"""

from tmaze.engine import runtime
from tmaze.engine.frontier_funcs import frontier_start
from tmaze.engine.funcs import next_random, uniform_index
from tmaze.engine.layout import (
    AT_MAX_MOVES,
    EP_MOVES,
    EPISODE,
    EPISODES_ENDED,
    FINISHED,
    FRONTIER,
    IN_EPISODE,
    MOVES,
    NEXT_EPISODE,
    PHASE,
    POS,
    PREV,
    REACHED_GOAL,
    STOP,
    STRIDE,
    TRAIL_HEAD,
    TRAIL_LEN,
    VARIED,
)

ti = runtime.taichi()
i32, i64, u64, f64 = ti.i32, ti.i64, ti.u64, ti.f64

Agent = ti.types.struct(
    s=i32,
    prev=i32,
    phase=i32,
    head=i32,
    tlen=i32,
    k=i64,
    e=i64,
    eps=f64,
    thr=u64,
    z=u64,
    moves=i64,
    ended=i64,
    reached=i64,
    maxed=i64,
)
"""One agent's state, in registers for a chunk (agents of other threads share cache lines of the
agent arrays: per-move writes there would thrash), and its counts for the chunk."""

Run = ti.types.struct(
    episodes=i64,
    max_moves=i64,
    start=i32,
    goal=i32,
    width=i32,
    offsets=ti.types.vector(4, i32),
    gamma=f64,
    alpha=f64,
    reward=f64,
    eps_min=f64,
    eps_max=f64,
    decay=f64,
)
"""The run's scalar parameters."""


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
def load_agent(
    i,
    agent_i32: ti.template(),
    agent_i64: ti.template(),
    agent_eps: ti.template(),
    rng: ti.template(),
):
    eps = agent_eps[i]
    return Agent(
        s=agent_i32[i, POS],
        prev=agent_i32[i, PREV],
        phase=agent_i32[i, PHASE],
        head=agent_i32[i, TRAIL_HEAD],
        tlen=agent_i32[i, TRAIL_LEN],
        k=agent_i64[i, EP_MOVES],
        e=agent_i64[i, EPISODE],
        eps=eps,
        thr=explore_threshold(eps),
        z=rng[i],
        moves=0,
        ended=0,
        reached=0,
        maxed=0,
    )


@ti.func
def store_agent(
    i,
    ag: ti.template(),
    agent_i32: ti.template(),
    agent_i64: ti.template(),
    agent_eps: ti.template(),
    rng: ti.template(),
    counters: ti.template(),
):
    agent_i32[i, PHASE] = ag.phase
    agent_i32[i, POS] = ag.s
    agent_i32[i, PREV] = ag.prev
    agent_i32[i, TRAIL_HEAD] = ag.head
    agent_i32[i, TRAIL_LEN] = ag.tlen
    agent_i64[i, EP_MOVES] = ag.k
    agent_i64[i, EPISODE] = ag.e
    agent_eps[i] = ag.eps
    rng[i] = ag.z
    ti.atomic_add(counters[MOVES * STRIDE], ag.moves)
    ti.atomic_add(counters[EPISODES_ENDED * STRIDE], ag.ended)
    ti.atomic_add(counters[REACHED_GOAL * STRIDE], ag.reached)
    ti.atomic_add(counters[AT_MAX_MOVES * STRIDE], ag.maxed)


@ti.func
def claim_episode(counters: ti.template(), episodes):
    """The next global episode index (`episodes` once the budget is spent or a stop was asked):
    one atomic counter for all agents keeps the budget exact whatever their number."""
    e = i64(episodes)
    if counters[STOP * STRIDE] == 0:
        e = ti.atomic_add(counters[NEXT_EPISODE * STRIDE], i64(1))
    return e


@ti.func
def episode_start(
    ag: ti.template(),
    starts: ti.template(),
    run: ti.template(),
    start_mode: ti.template(),
    fr: ti.template(),
):
    """The cell an episode starts from: the maze's start, (varied) uniform over `starts`, or
    (frontier) a cell next to the learned region."""
    s = run.start
    if ti.static(start_mode == VARIED):
        r0 = next_random(ag.z)
        s = starts[uniform_index(r0 >> u64(32), starts.shape[0])]
    elif ti.static(start_mode == FRONTIER):
        s = frontier_start(ag.z, fr, starts)
    return s


@ti.func
def begin_episode(
    ag: ti.template(),
    starts: ti.template(),
    counters: ti.template(),
    run: ti.template(),
    start_mode: ti.template(),
    fr: ti.template(),
):
    """Claim the next episode and place the agent at its start, or finish the agent."""
    ag.e = claim_episode(counters, run.episodes)
    if ag.e < run.episodes:
        ag.phase = IN_EPISODE
        ag.k = 0
        ag.prev = -1
        ag.head = 0
        ag.tlen = 0
        ag.eps, ag.thr = episode_epsilon(run, ag.e)
        ag.s = episode_start(ag, starts, run, start_mode, fr)
    else:
        ag.phase = FINISHED
