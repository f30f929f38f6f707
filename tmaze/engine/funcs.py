"""The per-move building blocks shared by both engines' kernels, as @ti.func (inlined by Taichi).

Representation (cell index s = r * W + c; action codes of tmaze.core.maze.Action, opposite = a ^ 1):
  mask[s]           u8, bit a set while action a exists (it leads into a free cell and was not
                    pruned)
  value[slot(s, a)] exact mode (learning rate 1): i32 D = moves to the goal after taking a,
                    stored as D - UNKNOWN (layout.UNLEARNED, 0, if not learned: a new run's
                    values are zeros); Q = reward * gamma^D exactly, so a larger Q is a smaller D
                    and the Bellman update max is an atomic min. Float mode (alpha < 1): f64 Q
                    itself (eq. 1), 0 if not learned.
  Values of removed actions are never read (every max looks at the mask first). Without pruning
  the mask never changes: non-actions then hold layout.WALL (FLOAT_WALL), so a cell's four values
  alone give its mask and one cache line serves a step (`cell`, `walls`). `slot` is the one place
  that maps (cell, action) to a value's index.
An agent's state is a local struct (tmaze.engine.episodes.Agent); funcs that change it take it as
ti.template() (by reference).

Changing the update: the Bellman target of a move is `target` (one per value mode) and its write
is `update`; both engines and trail replay call only these two. Keep the float arithmetic as it
is written (the packed engine's records are compared bit for bit), then run tests/test_engine.py
(converged values equal 100 gamma^d against BFS distances), tests/test_packed.py (a one-agent
packed run is the one-thread asynchronous run; results the same for any threads and packing) and
tests/test_frontier.py (replay and frontier starts).
"""

from tmaze.core.maze import Action
from tmaze.engine import runtime
from tmaze.engine.layout import FLOAT_WALL, GOAL_D, UNLEARNED, WALL

ti = runtime.taichi()
i32, u8, u64, f64 = ti.i32, ti.u8, ti.u64, ti.f64
GOLDEN = 0x9E3779B97F4A7C15
"""splitmix64's increment: agent streams are z, z + GOLDEN, z + 2 GOLDEN, ... hashed."""


# -- random numbers --------------------------------------------------------------------------------


@ti.func
def mix64(z):
    """splitmix64 output function."""
    z = (z ^ (z >> u64(30))) * u64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> u64(27))) * u64(0x94D049BB133111EB)
    return z ^ (z >> u64(31))


@ti.func
def next_random(z: ti.template()):
    """Advance the stream state z (by reference) and return its next 64 random bits."""
    z += u64(GOLDEN)
    return mix64(z)


@ti.func
def uniform_index(bits32, n):
    """Uniform in [0, n) from 32 random bits (multiply-shift)."""
    return ti.cast((bits32 * ti.cast(n, u64)) >> u64(32), i32)


# -- actions ---------------------------------------------------------------------------------------


def _set_bit_tables():
    """For each 4-bit mask m, its set bits in ascending order, two bits each (the k-th at bit 2k),
    in byte m % 8 of one of two u64 constants: masks 0-7 in the first, 8-15 in the second."""
    tables = [0, 0]
    for m in range(16):
        code = sum(a << (2 * k) for k, a in enumerate(a for a in range(4) if m >> a & 1))
        tables[m >> 3] |= code << (8 * (m & 7))
    return tables


SET_BITS_0_7, SET_BITS_8_15 = _set_bit_tables()


@ti.func
def nth_set_bit(bits, k):
    """The k-th (0-based) set bit of a 4-bit mask (k < its popcount): a shift of a constant, no
    memory read, no loop and no branch."""
    table = ti.select(bits < 8, u64(SET_BITS_0_7), u64(SET_BITS_8_15))
    return ti.cast((table >> ti.cast(8 * (bits & 7) + 2 * k, u64)) & u64(3), i32)


@ti.func
def random_set_bit(bits, bits32):
    """A uniformly random set bit of a 4-bit mask (bits != 0) from 32 random bits: the k-th with
    k = uniform_index(bits32, popcount), so the first when only one is set."""
    return nth_set_bit(bits, uniform_index(bits32, ti.math.popcnt(bits)))


@ti.func
def step(a, width):
    """Cell index offset of action a: -width, width, -1, 1 (Action's offsets) without a branch."""
    ti.static_assert(ti.static([b.cell_step(7) for b in Action] == [-7, 7, -1, 1]))
    d = 2 * (a & 1) - 1
    return ti.select(a < 2, d * width, d)


# -- values ----------------------------------------------------------------------------------------


@ti.func
def slot(s, a):
    """The index of action a's value at cell s: a cell's four values are adjacent."""
    return 4 * s + a


@ti.func
def values4(value: ti.template(), s):
    """The four action values at s (one 16- or 32-byte read)."""
    return ti.Vector([value[slot(s, a)] for a in ti.static(range(4))])


@ti.func
def wall_bits(v, exact: ti.template()):
    """The action mask of a cell from its four values where non-actions hold the wall value."""
    wall = WALL if ti.static(exact) else FLOAT_WALL
    return (
        ti.cast(v[0] != wall, i32)
        | (ti.cast(v[1] != wall, i32) << 1)
        | (ti.cast(v[2] != wall, i32) << 2)
        | (ti.cast(v[3] != wall, i32) << 3)
    )


@ti.func
def masked4(value: ti.template(), s, bits, exact: ti.template()):
    """The four action values at s, a sentinel worse than any value where an action is not
    available (they share a cache line: reading and selecting beats branching per action)."""
    worst = UNLEARNED + 1 if ti.static(exact) else -1.0
    return ti.Vector(
        [ti.select((bits >> a) & 1, value[slot(s, a)], worst) for a in ti.static(range(4))]
    )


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
def cell(value: ti.template(), mask: ti.template(), s, exact: ti.template(), walls: ti.template()):
    """(masked values, action mask) of cell s. With `walls` the values alone hold the mask (no
    pruning: one cache line serves the step), else the mask array is read first."""
    v = values4(value, s)
    bits = 0
    if ti.static(walls):
        bits = wall_bits(v, exact)
    else:
        bits = ti.cast(mask[s], i32)
        v = masked4(value, s, bits, exact)
    return v, bits


@ti.func
def best_value(
    value: ti.template(), mask: ti.template(), s, exact: ti.template(), walls: ti.template()
):
    """max Q over the actions available at s: min D (UNLEARNED if none) or max Q (0 if none)."""
    v, _ = cell(value, mask, s, exact, walls)
    best = best_of(v, exact)
    if ti.static(exact):
        best = ti.min(best, UNLEARNED)
    else:
        best = ti.max(best, 0.0)
    return best


@ti.func
def is_valued(
    value: ti.template(), mask: ti.template(), s, exact: ti.template(), walls: ti.template()
):
    """Some available action at s has a learned value (Q > 0)."""
    known = False
    if ti.static(exact):
        known = best_value(value, mask, s, True, walls) < UNLEARNED
    else:
        known = best_value(value, mask, s, False, walls) > 0.0
    return known


# -- choosing and updating -------------------------------------------------------------------------


@ti.func
def pick_best(v, best, bits32, tie_first: ti.template()):
    """An action whose value is `best`, the best of the masked values v of a cell with at least
    one action: ties at random (or the first, as the paper's code). Unavailable actions hold a
    value worse than any, so they are never among the ties. The random pick among n ties is the
    first when n = 1, so it needs no branch."""
    ties = (
        ti.cast(v[0] == best, i32)
        | (ti.cast(v[1] == best, i32) << 1)
        | (ti.cast(v[2] == best, i32) << 2)
        | (ti.cast(v[3] == best, i32) << 3)
    )
    choice = 0
    if ti.static(tie_first):
        choice = nth_set_bit(ties, 0)
    else:
        choice = random_set_bit(ties, bits32)
    return choice


@ti.func
def greedy_action(
    value: ti.template(), s, bits, bits32, exact: ti.template(), tie_first: ti.template()
):
    """argmax Q over the available actions at s (bits != 0; see pick_best)."""
    v = masked4(value, s, bits, exact)
    return pick_best(v, best_of(v, exact), bits32, tie_first)


RANDOM_TIES = 0xFFFFFFFF
"""tie_bits for a uniformly random pick among the best actions; 0 picks the first (the paper's
code). As a constant (the asynchronous engine compiles it in) the unused draw folds away."""


def tie_bits(tie_first: bool) -> int:
    return 0 if tie_first else RANDOM_TIES


@ti.func
def epsilon_greedy(v, best, bits, r, thr, ties):
    """Epsilon-greedy over the masked values v (best: their best; bits: the action mask, read only
    to explore) from one 64-bit draw r: explore when its top 32 bits are below thr (epsilon *
    2^32); the low 32 bits pick the random action, or (those of them in `ties`, see tie_bits)
    break a tie: the pick among n ties with no bits is the first."""
    low = r & u64(0xFFFFFFFF)
    a = 0
    if (r >> u64(32)) < thr:
        a = random_set_bit(bits, low)
    else:
        a = pick_best(v, best, low & ti.cast(ties, u64), False)
    return a


@ti.func
def choose_action(v, bits, r, thr, exact: ti.template(), ties):
    """epsilon_greedy over the masked values v of a cell with the action mask bits."""
    return epsilon_greedy(v, best_of(v, exact), bits, r, thr, ties)


@ti.func
def target(best2, s2, run: ti.template(), exact: ti.template()):
    """The Bellman target of a move into s2 whose (masked) values' best is best2. Exact: as D, 0
    into the goal, else 1 + min D(s2), or UNLEARNED (the sentinels of unknown and unavailable
    values are at least UNLEARNED, so one min with UNLEARNED after the + 1 maps them all to it).
    Float: r + gamma max Q(s2), max over the available actions (0 when none has a value)."""
    t = GOAL_D if ti.static(exact) else 0.0
    if ti.static(exact):
        if s2 != run.goal:
            t = ti.min(best2 + 1, UNLEARNED)
    else:
        if s2 == run.goal:
            t = run.reward
        else:
            t = run.gamma * ti.max(best2, 0.0)
    return t


@ti.func
def update(value: ti.template(), sa, t, run: ti.template(), exact: ti.template()):
    """Write target t into value sa. Exact: D = min(D, t). Float, eq. 1: Q += alpha (t - Q).
    Values only improve (D falls, Q grows toward its fixed point), so racing agents write with an
    atomic min (max) and never lose a value."""
    if ti.static(exact):
        if t < value[sa]:
            ti.atomic_min(value[sa], t)
    else:
        q = value[sa]
        q_new = q + run.alpha * (t - q)
        if q_new > q:
            ti.atomic_max(value[sa], q_new)


@ti.func
def learns(t, exact: ti.template()):
    """A target that gives a value."""
    ok = False
    if ti.static(exact):
        ok = t < UNLEARNED
    else:
        ok = t > 0.0
    return ok


@ti.func
def prune_dead_end(mask: ti.template(), s, s2, prev, bits, a, goal):
    """s -> s2 goes straight back to where the agent came from, and s's only action is this very
    one: s is a dead end, cut s2 -> s. Testing "only action == a" (not "one action left") stays
    right when another agent prunes s concurrently; masks only ever lose bits. Returns (cut: the
    rule applied, so the move's update is skipped; removed: 1 if this agent removed the action)."""
    cut = False
    removed = 0
    # s2 == prev and bits == 1 << a as one test (zero only if both terms are: the second is
    # below 16): going back is a coin flip when exploring, so a branch on s2 == prev alone is
    # often mispredicted, and LLVM splits `and`, even of xors, into branches
    if (s2 - prev) * 16 + (bits ^ (1 << a)) == 0 and s2 != goal:
        back = 1 << (a ^ 1)
        old = ti.atomic_and(mask[s2], ti.cast(~back & 15, u8))
        removed = ti.cast(old, i32) & back
        cut = True
    return cut, removed


# -- trail: record and replay ----------------------------------------------------------------------


@ti.func
def trail_record(trail: ti.template(), k, s, a, ag: ti.template()):
    """Append move (s, a) to the agent's trail ring (k moves from trail[ag.tb]); when full, the
    oldest move is forgotten."""
    at = ag.head + ag.tlen
    if at >= k:
        at -= k
    trail[ag.tb + at] = (s << 2) | a
    if ag.tlen < k:
        ag.tlen += 1
    else:
        ag.head += 1
        if ag.head == k:
            ag.head = 0


@ti.func
def trail_cell(trail: ti.template(), k, ag: ti.template(), j):
    """(cell, action) of the agent's j-th recorded move (0: the oldest kept)."""
    at = ag.head + j
    if at >= k:
        at -= k
    code = trail[ag.tb + at]
    return code >> 2, code & 3


@ti.func
def trail_replay(
    b: ti.template(), k, ag: ti.template(), s, run: ti.template(), exact: ti.template()
):
    """Walk the agent's recorded moves backwards from s, a Bellman update on each from the values
    of the move's next cell. Exact for learning rate 1: each recorded move really happened. The
    caller empties the trail (frontier starts first mark its cells as valued)."""
    nxt = s
    j = ag.tlen - 1
    while j >= 0:
        sj, a = trail_cell(b.trail, k, ag, j)
        best = best_value(b.value, b.mask, nxt, exact, False)
        update(b.value, slot(sj, a), target(best, nxt, run, exact), run, exact)
        # no early stop where nothing improves: a random walk doubles back all the time, and
        # the moves before such a loop still gain from the value the trail brought
        nxt = sj
        j -= 1
