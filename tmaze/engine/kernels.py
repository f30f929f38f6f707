"""The asynchronous engine's kernels: agents racing over one shared value array and mask.

Imported lazily by tmaze.engine.async_engine (after runtime.init), never at package import.
"""

from tmaze.engine import runtime
from tmaze.engine.agents import Run, begin_episode, load_agent, store_agent
from tmaze.engine.frontier_funcs import FrontierArrays, mark_trail, mark_valued
from tmaze.engine.funcs import (
    BIG,
    best_of,
    cell,
    choose_action,
    epsilon_greedy,
    exact_target,
    float_update,
    float_update_from,
    greedy_action,
    is_valued,
    lower_value,
    next_random,
    prune_dead_end,
    step,
    target_from,
    tie_bits,
    trail_record,
    trail_replay,
    values4,
)
from tmaze.engine.layout import (
    BLOCK,
    FINISHED,
    FLOAT_WALL,
    FRONTIER,
    NEEDS_EPISODE,
    PRUNED,
    STOP,
    STRIDE,
    WALL,
)

ti = runtime.taichi()
i32, i64, u8, u64, f64 = ti.i32, ti.i64, ti.u8, ti.u64, ti.f64
nd = ti.types.ndarray

STOP_CHECK = 256
"""Moves between two reads of the stop flag (greedy heuristic only; a power of two)."""


@ti.func
def learn_move(
    i,
    ag: ti.template(),
    s2,
    best2,
    a,
    value: ti.template(),
    mask: ti.template(),
    trail: ti.template(),
    run: ti.template(),
    exact: ti.template(),
    walls: ti.template(),
    replay: ti.template(),
    respawn: ti.template(),
    start_mode: ti.template(),
    fr: ti.template(),
):
    """The update of move s -> s2 (action a; best2: the best of s2's values, without pruning);
    returns True when it ends the episode (respawn). Frontier starts: every cell this gives a
    value is marked (the frontier grows past it)."""
    ended = False
    frontier = ti.static(start_mode == FRONTIER)
    if ti.static(exact):
        target = 0
        if ti.static(walls):
            target = target_from(best2, s2, run.goal)
        else:
            target = exact_target(value, mask, s2, run.goal, False)
        lower_value(value, 4 * ag.s + a, target)
        if ti.static(frontier):
            if target < BIG:
                mark_valued(ag.s, mask, fr, run.width)
        if ti.static(replay):
            if target < BIG:
                head, tlen = ag.head, ag.tlen
                trail_replay(i, ag.s, value, mask, trail, ag, walls)
                if ti.static(frontier):
                    mark_trail(i, head, tlen, trail, mask, fr, run.width)
                if ti.static(respawn):
                    ended = True
            else:
                trail_record(trail, i, ag.s, a, ag)
    else:
        if ti.static(walls):
            float_update_from(
                value, 4 * ag.s + a, best2, s2, run.goal, run.gamma, run.alpha, run.reward
            )
        else:
            float_update(
                value, mask, 4 * ag.s + a, s2, run.goal, run.gamma, run.alpha, run.reward, False
            )
        if ti.static(frontier):
            if value[4 * ag.s + a] > 0.0:
                mark_valued(ag.s, mask, fr, run.width)
    return ended


@ti.func
def choose(
    ag: ti.template(),
    v,
    best,
    value: ti.template(),
    mask: ti.template(),
    exact: ti.template(),
    walls: ti.template(),
    tie_first: ti.template(),
):
    """The agent's epsilon-greedy action at its cell (-1: the cell has no way out) and, with
    pruning, the cell's action mask. Without pruning (`walls`) the cell's values v and their
    best come from the move before, and the mask is not built for a greedy move: the best value
    tells whether the cell has an action."""
    a = -1
    bits = 0
    ties = u64(ti.static(tie_bits(tie_first)))  # a constant: the unused tie draw folds away
    if ti.static(walls):
        if best != ti.static(WALL if exact else FLOAT_WALL):
            bits_if_exploring = ti.cast(mask[ag.s], i32)  # LLVM sinks the read into that branch
            a = epsilon_greedy(v, best, bits_if_exploring, next_random(ag.z), ag.thr, ties)
    else:
        vm, bits = cell(value, mask, ag.s, exact, False)
        if bits != 0:
            a = choose_action(vm, bits, next_random(ag.z), ag.thr, exact, ties)
    return a, bits


@ti.func
def move(
    i,
    ag: ti.template(),
    value: ti.template(),
    mask: ti.template(),
    trail: ti.template(),
    counters: ti.template(),
    run: ti.template(),
    exact: ti.template(),
    deadend: ti.template(),
    tie_first: ti.template(),
    replay: ti.template(),
    respawn: ti.template(),
    start_mode: ti.template(),
    fr: ti.template(),
    v,
    best,
):
    """One epsilon-greedy move with its update from the cell's values v and their best (without
    pruning); returns (True when it ends the episode, the values of the cell it moved to, their
    best). The move limit is run_episode's."""
    walls = ti.static(not deadend)
    a, bits = choose(ag, v, best, value, mask, exact, walls, tie_first)
    ended = False
    v2, best2 = v, best
    if a < 0:
        ended = True  # a cell with no way out: the episode cannot go on
    else:
        s2 = ag.s + run.offsets[a]  # a read from the stack is quicker than step()
        ag.k += 1
        if ti.static(walls):
            # read once for the update and the next move: the update writes at s only (a value
            # another thread writes at s2 meanwhile is seen a move later, as if written later)
            v2 = values4(value, s2)
            best2 = best_of(v2, exact)
        cut = False
        if ti.static(deadend):
            removed = 0
            cut, removed = prune_dead_end(mask, ag.s, s2, ag.prev, bits, a, run.goal)
            if removed:
                ti.atomic_add(counters[PRUNED * STRIDE], i64(1))
            if ti.static(replay):
                # drop s2 -> s from the trail: it stays a walk of real moves
                if cut and ag.tlen > 0:
                    ag.tlen -= 1
        if not cut:
            ended = learn_move(
                i,
                ag,
                s2,
                best2,
                a,
                value,
                mask,
                trail,
                run,
                exact,
                walls,
                replay,
                respawn,
                start_mode,
                fr,
            )
            if ti.static(walls and replay):
                v2 = values4(value, s2)  # a replayed trail may have passed s2
                best2 = best_of(v2, exact)
        ag.prev = ag.s
        ag.s = s2
        if s2 == run.goal:
            ended = True
            ag.reached += 1
    return ended, v2, best2


@ti.func
def end_episode(
    ag: ti.template(),
    value: ti.template(),
    mask: ti.template(),
    counters: ti.template(),
    run: ti.template(),
    exact: ti.template(),
    deadend: ti.template(),
    greedy: ti.template(),
):
    ag.ended += 1
    ag.phase = NEEDS_EPISODE
    if ti.static(greedy):
        # greedy heuristic: stop once Q(start) has a value
        if is_valued(value, mask, run.start, exact, ti.static(not deadend)):
            counters[STOP * STRIDE] = 1


@ti.func
def run_episode(
    i,
    ag: ti.template(),
    budget,
    value: ti.template(),
    mask: ti.template(),
    trail: ti.template(),
    counters: ti.template(),
    run: ti.template(),
    exact: ti.template(),
    deadend: ti.template(),
    greedy: ti.template(),
    tie_first: ti.template(),
    replay: ti.template(),
    respawn: ti.template(),
    start_mode: ti.template(),
    fr: ti.template(),
):
    """Move until the episode ends or the chunk's budget is spent. Only the greedy heuristic
    sets the stop flag, so only it reads the flag, every STOP_CHECK moves: episodes still in
    flight are abandoned (one agent sees its own stop when it claims its next episode).
    The loop counts one number, the episode's moves, up to where the first of the two limits
    (max_moves, the chunk's budget) falls."""
    k0 = ag.k
    limit = k0 + ti.min(run.max_moves - k0, budget - ag.moves)
    ended = False
    v = values4(value, ag.s)  # then each move hands the next one its cell's values
    best = best_of(v, exact)
    while ag.k < limit:
        if ti.static(greedy):
            if (ag.k & (STOP_CHECK - 1)) == 0 and counters[STOP * STRIDE] != 0:
                ag.phase = FINISHED
                break
        ended, v2, best2 = move(
            i,
            ag,
            value,
            mask,
            trail,
            counters,
            run,
            exact,
            deadend,
            tie_first,
            replay,
            respawn,
            start_mode,
            fr,
            v,
            best,
        )
        v, best = v2, best2
        if ended:
            break
    ag.moves += ag.k - k0
    if ag.k >= run.max_moves and ag.s != run.goal:
        ended = True  # also when the last move respawned: it counts as at max moves too
        ag.maxed += 1
    if ended:
        end_episode(ag, value, mask, counters, run, exact, deadend, greedy)


@ti.kernel
def run_chunk(
    value: nd(),
    mask: nd(dtype=u8, ndim=1),
    starts: nd(dtype=i32, ndim=1),
    agent_i32: nd(dtype=i32, ndim=2),
    agent_i64: nd(dtype=i64, ndim=2),
    agent_eps: nd(dtype=f64, ndim=1),
    rng: nd(dtype=u64, ndim=1),
    trail: nd(dtype=i32, ndim=2),
    counters: nd(dtype=i64, ndim=1),
    frontier_cells: nd(dtype=i32, ndim=1),
    frontier_state: nd(dtype=u8, ndim=1),
    frontier_counts: nd(dtype=i64, ndim=1),
    n_workers: i32,
    budget: i64,
    episodes: i64,
    max_moves: i64,
    start_cell: i32,
    goal_cell: i32,
    width: i32,
    gamma: f64,
    alpha: f64,
    reward: f64,
    eps_min: f64,
    eps_max: f64,
    decay: f64,
    exact: ti.template(),
    deadend: ti.template(),
    greedy: ti.template(),
    start_mode: ti.template(),
    tie_first: ti.template(),
    replay: ti.template(),
    respawn: ti.template(),
):
    """Advance every agent by up to `budget` moves; worker w runs agents w, w + n_workers, ..."""
    fr = ti.static(FrontierArrays(frontier_cells, frontier_state, frontier_counts))
    for w in range(n_workers * BLOCK):
        if w % BLOCK == 0:
            # the scalars as locals of the worker (registers), not reread through the kernel's
            # argument buffer after every store
            run = Run(
                episodes=episodes,
                max_moves=max_moves,
                start=start_cell,
                goal=goal_cell,
                width=width,
                offsets=ti.Vector([step(a, width) for a in ti.static(range(4))]),
                gamma=gamma,
                alpha=alpha,
                reward=reward,
                eps_min=eps_min,
                eps_max=eps_max,
                decay=decay,
            )
            moves_budget = budget
            i = w // BLOCK
            while i < agent_i32.shape[0]:
                ag = load_agent(i, agent_i32, agent_i64, agent_eps, rng)
                while ag.moves < moves_budget and ag.phase != FINISHED:
                    if ag.phase == NEEDS_EPISODE:
                        begin_episode(ag, starts, counters, run, start_mode, fr)
                    else:
                        run_episode(
                            i,
                            ag,
                            moves_budget,
                            value,
                            mask,
                            trail,
                            counters,
                            run,
                            exact,
                            deadend,
                            greedy,
                            tie_first,
                            replay,
                            respawn,
                            start_mode,
                            fr,
                        )
                store_agent(i, ag, agent_i32, agent_i64, agent_eps, rng, counters)
                i += n_workers


@ti.kernel
def count_valued(value: nd(dtype=i32, ndim=1), mask: nd(dtype=u8, ndim=1), goal_cell: i32) -> i64:
    """Cells other than the goal with a learned available action (exact mode): in exact mode
    these are exactly the cells whose greedy path reaches the goal."""
    n = i64(0)
    for s in range(mask.shape[0]):
        if s != goal_cell and is_valued(value, mask, s, True, False):
            n += 1
    return n


@ti.kernel
def greedy_walk(
    value: nd(),
    mask: nd(dtype=u8, ndim=1),
    path: nd(dtype=i32, ndim=1),
    start_cell: i32,
    goal_cell: i32,
    width: i32,
    exact: ti.template(),
) -> i32:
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
