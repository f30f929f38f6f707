"""Fault in a big array's memory pages in a background thread, without writing them.

A new run's values are zero pages (tmaze.engine.layout.UNLEARNED): nothing fills them, and the
first write to a page makes the kernel map it, which in a virtual machine costs about a second a
GB. Left to the agents, that cost lands inside the learning, on every thread at once. Here a
thread asks Linux to map the pages (madvise MADV_POPULATE_WRITE, Linux 5.14+: the pages keep
what they hold, so the agents may write them meanwhile) while Taichi starts and the kernels load,
with a core to spare. The call goes through ctypes, which lets other threads run.
Elsewhere, or where the kernel refuses, nothing happens: the agents' writes map the pages.
"""

import ctypes
import sys
import threading

import numpy as np

MADV_POPULATE_WRITE = 23
"""Linux's madvise advice (uapi asm-generic/mman-common.h)."""
MIN_BYTES = 64 << 20
"""Smaller arrays are left to the agents: their pages are few, and a thread would cost more."""
STEP_BYTES = 8 << 20
"""Bytes a madvise call maps: each call holds the process's memory-map lock (shared), which any
allocation of fresh memory in another thread then waits for (a few milliseconds, not tens)."""
PAGE = 4096


def populate(array: np.ndarray) -> threading.Thread | None:
    """Start mapping `array`'s pages (C-contiguous) in a daemon thread, which keeps a reference
    to it until done; returns the thread, or None when nothing is done (a small array, not
    Linux)."""
    if array.nbytes < MIN_BYTES or not sys.platform.startswith("linux"):
        return None
    try:
        madvise = ctypes.CDLL(None, use_errno=True).madvise
    except (OSError, AttributeError):
        return None
    madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    madvise.restype = ctypes.c_int
    lo = -(-array.ctypes.data // PAGE) * PAGE  # whole pages inside the array
    hi = (array.ctypes.data + array.nbytes) // PAGE * PAGE

    def work(keep=array):
        for at in range(lo, hi, STEP_BYTES):
            if madvise(at, min(STEP_BYTES, hi - at), MADV_POPULATE_WRITE) != 0:
                return  # an older kernel (EINVAL) or no memory left: the writes will map them

    thread = threading.Thread(target=work, name="tmaze-populate", daemon=True)
    thread.start()
    return thread
