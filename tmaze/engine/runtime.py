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

        _short_source_positions()
        _ti = taichi
    return _ti


def _short_source_positions():
    """Taichi's frontend formats a caret diagram of the source for every AST node it compiles,
    wrapped by textwrap: a third of the packed kernel's compile time, even from the offline cache
    (measured 0.33 -> 0.21 s a kernel). Only its error messages show them: keep the file, line,
    function and source line there, without the carets."""
    from taichi.lang.ast import ast_transformer_utils

    context = getattr(ast_transformer_utils, "ASTTransformerContext", None)
    if context is None or not hasattr(context, "get_pos_info"):
        return  # another Taichi: leave it as it is

    def get_pos_info(self, node):
        line = node.lineno + self.lineno_offset
        source = self.src[node.lineno - 1].strip()
        return f'File "{self.file}", line {line}, in {self.func.func.__name__}:\n{source}\n'

    context.get_pos_info = get_pos_info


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


def ensure(threads: int = 1):
    """Taichi running: init with `threads` unless something in the process did already (a serial
    kernel, a walk or a BFS, needs one thread; a run that started more keeps them)."""
    return init(threads) if _threads is None else taichi()


def threads() -> int | None:
    """Threads of the current init (None before the first)."""
    return _threads
