"""The one kernel both engines launch: their arrays (tmaze.engine.layout) in, the scheduler that
the static Compiled names: all threads on one run (tmaze.engine.kernels, counters STRIDE apart)
or one thread per run, many runs (tmaze.engine.packed_kernels).

Imported lazily by the engines (after runtime.init), never at package import.
"""

from tmaze.engine import kernels, packed_kernels, runtime
from tmaze.engine.episodes import Arrays
from tmaze.engine.layout import STRIDE

ti = runtime.taichi()
i32, i64, u8, f64 = ti.i32, ti.i64, ti.u8, ti.f64
nd = ti.types.ndarray


@ti.kernel
def advance(
    value: nd(),
    mask: nd(dtype=u8, ndim=1),
    lists: nd(dtype=i32, ndim=1),
    seen: nd(dtype=u8, ndim=1),
    agent_i32: nd(dtype=i32, ndim=2),
    agent_i64: nd(dtype=i64, ndim=2),
    trail: nd(dtype=i32, ndim=1),
    run_i32: nd(dtype=i32, ndim=2),
    run_i64: nd(dtype=i64, ndim=2),
    run_f64: nd(dtype=f64, ndim=2),
    control: nd(dtype=i64, ndim=1),
    m: ti.template(),
):
    """One launch of the engine that `m` compiles: the asynchronous one's chunk (control: [the
    moves per agent]) or the packed one's rounds (control: [0, worker threads, rounds])."""
    b = ti.static(
        Arrays(value, mask, lists, seen, agent_i32, agent_i64, trail, run_i32, run_i64, run_f64)
    )
    if ti.static(m.stride == STRIDE):
        kernels.schedule(b, control, m)
    else:
        packed_kernels.schedule(b, control, m)
