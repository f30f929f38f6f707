"""The asynchronous engine's scheduling: agents racing over one shared value array and mask, all
threads on one run. The episode protocol and the moves' updates are the shared funcs
(tmaze.engine.episodes, tmaze.engine.funcs); its readings are tmaze.engine.readings'.

Imported lazily by tmaze.engine.async_engine (after runtime.init), never at package import.
"""

from tmaze.engine import runtime
from tmaze.engine.episodes import (
    Counts,
    add_counts,
    begin_episode,
    end_moves,
    learn,
    load_agent,
    load_run,
    prune,
    start_valued,
    store_agent,
)
from tmaze.engine.frontier_funcs import compact_frontier, worker_column
from tmaze.engine.funcs import (
    best_of,
    cell,
    choose_action,
    epsilon_greedy,
    next_random,
    tie_bits,
    values4,
)
from tmaze.engine.layout import (
    AT_MAX_MOVES,
    BLOCK,
    CLAIM_BLOCK,
    CLAIM_END,
    CLAIM_NEXT,
    EPISODES_ENDED,
    FINISHED,
    FLOAT_WALL,
    MOVES,
    N_AGENTS,
    NEEDS_EPISODE,
    NEXT_EPISODE,
    PRUNED,
    QUANTUM,
    REACHED_GOAL,
    STOP,
    STOPPED_GREEDY,
    VALUED_CELLS,
    WALL,
    WORKERS,
)

ti = runtime.taichi()
i32, i64, u8, u64, f64 = ti.i32, ti.i64, ti.u8, ti.u64, ti.f64
nd = ti.types.ndarray


@ti.func
def choose(ag: ti.template(), v, best, b: ti.template(), m: ti.template()):
    """The agent's epsilon-greedy action at its cell (-1: the cell has no way out) and, with
    pruning, the cell's action mask. Without pruning the cell's values v and their best come from
    the move before, and the mask is not built for a greedy move: the best value tells whether
    the cell has an action."""
    a = -1
    bits = 0
    ties = u64(ti.static(tie_bits(m.tie_first)))  # a constant: the unused tie draw folds away
    if ti.static(not m.deadend):
        if best != ti.static(WALL if m.exact else FLOAT_WALL):
            bits_if_exploring = ti.cast(b.mask[ag.s], i32)  # LLVM sinks the read into that branch
            a = epsilon_greedy(v, best, bits_if_exploring, next_random(ag.z), ag.thr, ties)
    else:
        vm, bits = cell(b.value, b.mask, ag.s, m.exact, False)
        if bits != 0:
            a = choose_action(vm, bits, next_random(ag.z), ag.thr, m.exact, ties)
    return a, bits


@ti.func
def move(ag: ti.template(), b: ti.template(), run: ti.template(), m: ti.template(), v, best):
    """One epsilon-greedy move with its update from the cell's values v and their best (without
    pruning); returns (True when it ends the episode, the values of the cell it moved to, their
    best). The move limit is run_episode's."""
    walls = ti.static(not m.deadend)
    a, bits = choose(ag, v, best, b, m)
    ended = False
    v2, best2 = v, best
    if a < 0:
        ended = True  # a cell with no way out: the episode cannot go on
    else:
        s2 = ag.s + run.offsets[a]  # a read from the stack is quicker than step()
        ag.k += 1
        target_best = best
        if ti.static(walls):
            # read once for the update and the next move: the update writes at s only (a value
            # another thread writes at s2 meanwhile is seen a move later, as if written later)
            v2 = values4(b.value, s2)
            best2 = best_of(v2, m.exact)
            target_best = best2
        cut = False
        if ti.static(m.deadend):
            cut = prune(ag, s2, bits, a, b, run, m)
        if not cut:
            if ti.static(not walls):
                vm, _ = cell(b.value, b.mask, s2, m.exact, False)
                target_best = best_of(vm, m.exact)
            ended = learn(ag, a, s2, target_best, b, run, m)
            if ti.static(walls and m.replay):
                v2 = values4(b.value, s2)  # a replayed trail may have passed s2
                best2 = best_of(v2, m.exact)
        ag.prev = ag.s
        ag.s = s2
        if s2 == run.goal:
            ended = True
            ag.reached += 1
    return ended, v2, best2


@ti.func
def run_episode(ag: ti.template(), budget, b: ti.template(), run: ti.template(), m: ti.template()):
    """Move until the episode ends or the turn's budget is spent. The loop counts one number,
    the episode's moves, up to where the first of the two limits (max_moves, the budget)
    falls. Only the greedy heuristic sets the stop flag, once an episode ends."""
    k0 = ag.k
    limit = k0 + ti.min(run.max_moves - k0, budget - ag.moves)
    ended = False
    v = values4(b.value, ag.s)  # then each move hands the next one its cell's values
    best = best_of(v, m.exact)
    while ag.k < limit:
        ended, v2, best2 = move(ag, b, run, m, v, best)
        v, best = v2, best2
        if ended:
            break
    ag.moves += ag.k - k0
    if end_moves(ag, run, ended):
        ag.phase = NEEDS_EPISODE
        if ti.static(m.greedy):  # the greedy heuristic: stop once Q(start) has a value
            if start_valued(b, run, m.exact):
                b.run_i64[0, STOP * m.stride] = STOPPED_GREEDY


@ti.func
def claim_from_block(b: ti.template(), worker, stopped, run: ti.template(), m: ti.template()):
    """The worker's next episode index (claim_episode's budget rule): from its block, claiming
    the next CLAIM_BLOCK indices from the run's counter when the block is spent."""
    next_at = worker_column(worker, CLAIM_NEXT, m)
    end_at = worker_column(worker, CLAIM_END, m)
    e = i64(run.episodes)
    if not stopped:
        nxt = b.run_i64[0, next_at]
        if nxt >= b.run_i64[0, end_at]:
            nxt = ti.atomic_add(b.run_i64[0, NEXT_EPISODE * m.stride], i64(CLAIM_BLOCK))
            b.run_i64[0, end_at] = nxt + CLAIM_BLOCK
        b.run_i64[0, next_at] = nxt + 1
        e = ti.min(nxt, run.episodes)
    return e


@ti.func
def schedule(b: ti.template(), control: ti.template(), m: ti.template()):
    """Advance every agent of the run (row 0) by up to control[0] moves (the outermost loop of
    tmaze.engine.advance's kernel). Worker w holds agents w, w + workers, ... and moves them as a
    packed run's agents move: in rounds, each agent a turn of QUANTUM moves, so a walk lost among
    unvalued cells meets the values the other agents' replays bring (with frontier starts half
    the moves of one agent after the other). With frontier starts the worker compacts its own
    segment after every round."""
    n_workers = b.run_i32[0, WORKERS]
    S = ti.static(m.stride)
    for w in range(n_workers * BLOCK):
        if w % BLOCK == 0:
            # the run's parameters as locals of the worker (registers), not reread through the
            # arrays after every store
            run = load_run(b, 0, m)
            worker = w // BLOCK
            n_agents = b.run_i32[0, N_AGENTS]
            # the worker's counts, added to the run's once per launch (the other workers write
            # the same cache lines)
            t = Counts(moves=0, ended=0, reached=0, maxed=0, pruned=0, valued=0)
            left = control[0]
            # a worker of one agent moves it for the whole launch, its turns one after the other
            # (but where a turn's end does something: frontier starts compact the worker's
            # segment, and under the greedy heuristic each turn starts with the stop flag read)
            turn = left
            if n_agents > n_workers or ti.static(m.track or m.greedy):
                turn = i64(QUANTUM)
            running = True
            while left > 0 and running:
                quota = ti.min(left, turn)
                running = False
                i = worker
                while i < n_agents:
                    ag = load_agent(i, b, run)
                    ag.w = worker
                    while ag.moves < quota and ag.phase != FINISHED:
                        stopped = False
                        if ti.static(m.greedy):  # only the greedy heuristic stops a run here
                            stopped = b.run_i64[0, STOP * S] != 0
                        if ag.phase == NEEDS_EPISODE:
                            e = claim_from_block(b, worker, stopped, run, m)
                            begin_episode(ag, e, b, run, m, ti.static(m.start_mode))
                        elif stopped:
                            ag.phase = FINISHED  # episodes in flight are abandoned
                        else:
                            run_episode(ag, quota, b, run, m)
                    store_agent(i, ag, b, run)
                    add_counts(t, ag)
                    if ag.phase != FINISHED:
                        running = True
                    i += n_workers
                if ti.static(m.track):
                    compact_frontier(worker, b, run, m)
                left -= quota
            ti.atomic_add(b.run_i64[0, MOVES * S], t.moves)
            ti.atomic_add(b.run_i64[0, EPISODES_ENDED * S], t.ended)
            ti.atomic_add(b.run_i64[0, REACHED_GOAL * S], t.reached)
            ti.atomic_add(b.run_i64[0, AT_MAX_MOVES * S], t.maxed)
            ti.atomic_add(b.run_i64[0, PRUNED * S], t.pruned)
            ti.atomic_add(b.run_i64[0, VALUED_CELLS * S], t.valued)
