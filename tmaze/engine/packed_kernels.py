"""The packed engine's scheduling: many independent runs per launch, each advanced by one thread,
its agents in turn. The episode protocol and the moves' updates are the shared funcs
(tmaze.engine.episodes, tmaze.engine.funcs).

Imported lazily by tmaze.engine.packed (after runtime.init), never at package import. Inside the
kernel a cell is a global index (the run's first cell + r * W + c), so the shared funcs read a
run's slices of the flat buffers unchanged. One thread per run: their atomics never contend, and a
run's parameters and counters live in registers while its thread advances it (stored back when it
lets the run go).

Every run's values hold a wall value for non-actions, and pruning writes it into the action it
removes, so a cell's four values alone give its actions (one cache line per step); the mask array
is kept for the results and for exploring. The kernel holds three move loops: with pruning,
without, and one that reads every switch from the run's flags (replay, frontier, until covered).
Rules that look at the whole run (until optimal, until covered, an empty frontier) are checked
after every round of its agents' turns: a point of the run's own schedule, whatever the launches.
"""

from tmaze.engine import episodes, runtime
from tmaze.engine.frontier_funcs import compact_frontier
from tmaze.engine.funcs import best_of, epsilon_greedy, next_random, slot, values4
from tmaze.engine.layout import (
    AT_MAX_MOVES,
    BLOCK,
    DEADEND,
    DONE,
    EPISODES_ENDED,
    FINISHED,
    FLOAT_WALL,
    FRONTIER,
    GREEDY,
    MOVES,
    N_AGENTS,
    NEEDS_EPISODE,
    NEXT_EPISODE,
    PRUNED,
    QUANTUM,
    REACHED_GOAL,
    REPLAY,
    STOP,
    STOP_COVERED,
    STOP_OPTIMAL,
    STOPPED_COVERED,
    STOPPED_FRONTIER,
    STOPPED_GREEDY,
    STOPPED_OPTIMAL,
    STOPPED_SOLVED,
    TRACK,
    VALUED_CELLS,
    WALL,
)

ti = runtime.taichi()
i32, i64 = ti.i32, ti.i64

Tally = ti.types.struct(
    next_episode=i64,
    stop=i64,
    moves=i64,
    ended=i64,
    reached=i64,
    maxed=i64,
    pruned=i64,
    valued=i64,
)
"""A run's counters while its thread holds it, in registers (only that thread reads or writes
them; written back when it lets the run go: runs of other threads share cache lines)."""


@ti.func
def load_tally(r, run_i64: ti.template()):
    return Tally(
        next_episode=run_i64[r, NEXT_EPISODE],
        stop=run_i64[r, STOP],
        moves=run_i64[r, MOVES],
        ended=run_i64[r, EPISODES_ENDED],
        reached=run_i64[r, REACHED_GOAL],
        maxed=run_i64[r, AT_MAX_MOVES],
        pruned=run_i64[r, PRUNED],
        valued=run_i64[r, VALUED_CELLS],
    )


@ti.func
def store_tally(r, t: ti.template(), run_i64: ti.template()):
    run_i64[r, NEXT_EPISODE] = t.next_episode
    run_i64[r, STOP] = t.stop
    run_i64[r, MOVES] = t.moves
    run_i64[r, EPISODES_ENDED] = t.ended
    run_i64[r, REACHED_GOAL] = t.reached
    run_i64[r, AT_MAX_MOVES] = t.maxed
    run_i64[r, PRUNED] = t.pruned
    run_i64[r, VALUED_CELLS] = t.valued


@ti.func
def episode_moves(ag: ti.template(), quota, b: ti.template(), run: ti.template(), m: ti.template()):
    """Move agent ag until its episode ends, it made `quota` moves or the run is solved (`until
    solved`); returns (the episode ended, the run is solved). The loop counts one number, the
    episode's moves, up to the first of the two limits (max_moves, the quota). A cell's four
    values give its actions (walls hold the wall value), and each move hands the next one the
    values of the cell it moved to: only this thread writes the run's arrays, and a move writes
    at its own cell (pruning also at the next, a replay along the trail: read again then)."""
    wall = ti.static(WALL if m.exact else FLOAT_WALL)
    k0 = ag.k
    limit = k0 + ti.min(run.max_moves - k0, quota)
    v = values4(b.value, ag.s)
    best = best_of(v, m.exact)
    ended, solved = False, False
    while ag.k < limit:
        if best == wall:
            ended = True  # a cell with no way out: the episode cannot go on
            break
        s = ag.s
        bits = ti.cast(b.mask[s], i32)  # without pruning only an explore move needs it
        a = epsilon_greedy(v, best, bits, next_random(ag.z), ag.thr, run.ties)
        s2 = s + run.offsets[a]
        ag.k += 1
        v2 = values4(b.value, s2)
        cut = False
        if ti.static(m.per_run or m.deadend):
            if episodes.switch(m.deadend, run, DEADEND, m):
                cut = episodes.prune(ag, s2, bits, a, b, run, m)
                if cut:  # the removed action's value becomes a wall: the values keep giving the
                    b.value[slot(s2, a ^ 1)] = wall  # mask
                    v2 = values4(b.value, s2)  # read again (rare): a write at a variable index
                    # of the vector would keep it in memory for every move
        if not cut:
            ended = episodes.learn(ag, a, s2, best_of(v2, m.exact), b, run, m)
            if ti.static(m.per_run):
                if run.flags & REPLAY:
                    v2 = values4(b.value, s2)  # a replayed trail may have passed s2
            # Q(start, .) changes only on a move from the start: `until solved` is seen at once
            if s == run.solve_at:
                solved = episodes.start_valued(b, run, m.exact)
        ag.prev, ag.s = s, s2
        v, best = v2, best_of(v2, m.exact)
        if s2 == run.goal:
            ended = True
            ag.reached += 1
        if ended or solved:
            break
    return ended, solved


@ti.func
def plain_moves(ag: ti.template(), quota, b: ti.template(), run: ti.template(), m: ti.template()):
    """episode_moves with the switches compiled in: one loop with pruning, one without."""
    ended, solved = False, False
    if run.flags & DEADEND:
        ended, solved = episode_moves(ag, quota, b, run, ti.static(m._replace(deadend=True)))
    else:
        ended, solved = episode_moves(ag, quota, b, run, m)
    return ended, solved


@ti.func
def agent_turn(i, t: ti.template(), b: ti.template(), run: ti.template(), m: ti.template()):
    """Agent i of the run takes up to QUANTUM moves; returns 1 while it has episodes left. Its
    state is in registers for the turn, stored back after it."""
    ag = episodes.load_agent(i, b, run)
    quota = i64(QUANTUM)
    while quota > 0 and ag.phase != FINISHED:
        if ag.phase == NEEDS_EPISODE:
            e = episodes.claim_episode(t.next_episode, t.stop != 0, run.episodes)
            episodes.begin_episode(ag, e, b, run, m, run.start_mode)
        elif t.stop != 0:
            ag.phase = FINISHED  # the run stopped: episodes in flight are abandoned
        else:
            k0 = ag.k
            # the switches shape the move loop, chosen per episode: one loop reads them all from
            # the run's flags (compiled in only for engines that hold such runs: Compiled.extras)
            ended, solved = False, False
            if ti.static(m.extras):
                if run.flags & (REPLAY | TRACK):
                    per_run = ti.static(m._replace(per_run=True))
                    ended, solved = episode_moves(ag, quota, b, run, per_run)
                else:
                    ended, solved = plain_moves(ag, quota, b, run, m)
            else:
                ended, solved = plain_moves(ag, quota, b, run, m)
            quota -= ag.k - k0
            ag.moves += ag.k - k0
            if solved:
                t.stop = STOPPED_SOLVED
            if episodes.end_moves(ag, run, ended):
                ag.phase = NEEDS_EPISODE
                if run.flags & GREEDY:  # the greedy heuristic: stop once Q(start) has a value
                    if episodes.start_valued(b, run, m.exact):
                        t.stop = STOPPED_GREEDY
    episodes.store_agent(i, ag, b, run)
    episodes.add_counts(t, ag)
    return ti.cast(ag.phase != FINISHED, i32)


@ti.func
def round_end(t: ti.template(), b: ti.template(), run: ti.template(), m: ti.template()):
    """The rules checked after every round of a running run: until covered (every cell that can
    reach the goal has a value), an empty frontier (what is left cannot reach the goal), until
    optimal (the greedy path is a shortest one)."""
    if run.flags & TRACK:
        live = compact_frontier(0, b, run, m)
        valued = t.valued
        if run.flags & STOP_COVERED and valued >= run.cover_target:
            t.stop = STOPPED_COVERED
        elif run.start_mode == FRONTIER and live == 0 and valued < run.n_starts:
            t.stop = STOPPED_FRONTIER
    if t.stop == 0 and run.flags & STOP_OPTIMAL:
        if episodes.greedy_length(b, run, m.exact) == run.shortest:
            t.stop = STOPPED_OPTIMAL


@ti.func
def schedule(b: ti.template(), control: ti.template(), m: ti.template()):
    """Advance every run not done by up to control[2] turns of each of its agents, in order, on
    control[1] worker threads (control[0]: the claim counter, 0; the outermost loop of
    tmaze.engine.advance's kernel)."""
    n_runs = b.run_i32.shape[0]
    for w in range(ti.cast(control[1], i32) * BLOCK):
        if w % BLOCK == 0:
            rounds = control[2]
            # a worker claims whole runs, one at a time: which thread takes one never matters
            r = ti.cast(ti.atomic_add(control[0], 1), i32)
            while r < n_runs:
                if b.run_i64[r, DONE] == 0 and rounds > 0:
                    run = episodes.load_run(b, r, m)
                    t = load_tally(r, b.run_i64)
                    turn, done = 0, 0
                    while turn < rounds and done == 0:
                        running = 0
                        for j in range(b.run_i32[r, N_AGENTS]):
                            running += agent_turn(run.agent_at + j, t, b, run, m)
                        if running == 0:
                            done = 1
                        elif ti.static(m.extras):
                            if t.stop == 0:
                                round_end(t, b, run, m)
                        turn += 1
                    store_tally(r, t, b.run_i64)
                    b.run_i64[r, DONE] = done
                r = ti.cast(ti.atomic_add(control[0], 1), i32)
