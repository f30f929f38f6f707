"""Taichi for the whole process: imported quietly, initialised once per thread count.

Kernel modules of this package get the taichi module from `taichi()` at their import (it does not
init, so they may define kernels at module level) and are imported lazily, by whoever makes an
engine, after `init(threads)`. Taichi resets every kernel on a re-init, so they recompile, or load
from Taichi's offline cache, on their next launch.
"""

import contextlib
import io
import os

_ti = None
_threads = None


def taichi():
    """The taichi module, imported without its banner or its network version check."""
    global _ti
    if _ti is None:
        os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
        os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
        import taichi

        _ti = taichi
    return _ti


def init(threads: int):
    """Init Taichi on the CPU with `threads` threads, unless it already runs with that many (the
    thread count is fixed per init); returns the taichi module."""
    global _threads
    ti = taichi()
    if _threads != threads:
        if _threads is not None:
            ti.reset()
        # ti.init prints "[Taichi] Starting on arch" with a bare print: keep stdout clean for --json
        with contextlib.redirect_stdout(io.StringIO()):
            ti.init(
                arch=ti.cpu,
                cpu_max_num_threads=threads,
                default_ip=ti.i32,
                default_fp=ti.f64,
                log_level=ti.ERROR,
            )
        _threads = threads
    return ti


def threads() -> int | None:
    """Threads of the current init (None before the first)."""
    return _threads
