"""A kernel that reads the learned state for a live view (the TUI's frames): one parallel pass
over the cells.

The same in numpy, over (cells, 4) float arrays with masks, is too slow for the frames of a big
maze and would hold the UI thread (bench/tui_frames.py measures the stalls).
Imported lazily by tmaze.engine.async_engine (after runtime.init).
"""

from tmaze.engine import runtime
from tmaze.engine.funcs import best_value, step

ti = runtime.taichi()
i32, u8 = ti.i32, ti.u8
nd = ti.types.ndarray


@ti.kernel
def cell_view(
    value: nd(),
    mask: nd(dtype=u8, ndim=1),
    initial_mask: nd(dtype=u8, ndim=1),
    best: nd(),
    pruned: nd(dtype=u8, ndim=1),
    width: i32,
    exact: ti.template(),
):
    """Per cell, best: the best value over its available actions (the least D, UNKNOWN if none,
    in exact mode; else the largest Q, 0 if none); pruned (zeroed by the caller): 1 where
    dead-end pruning removed an action into the cell."""
    for s in range(mask.shape[0]):
        best[s] = best_value(value, mask, s, exact, False)
        removed = ti.cast(initial_mask[s] & ~mask[s], i32)
        if removed != 0:  # only dead-end pruning removes actions
            for a in ti.static(range(4)):
                if (removed >> a) & 1:
                    pruned[s + step(a, width)] = 1  # racing writes of the same 1
