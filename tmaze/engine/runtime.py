"""Taichi for the whole process: imported quietly, initialised once per thread count, one start
at a time whatever thread asks.

Kernel modules of this package get the taichi module from `taichi()` at their import (it does not
init, so they may define kernels at module level) and are imported lazily, by whoever makes an
engine, after `init(threads)`. Taichi resets every kernel on a re-init, so they recompile, or load
from Taichi's offline cache, on their next launch.
"""

import ast
import contextlib
import functools
import importlib.abc
import importlib.machinery
import io
import linecache
import os
import signal
import sys
import tempfile
import textwrap
import threading
import types

from tmaze.core.errors import EnvironmentFailure, TmazeError
from tmaze.core.limits import MAX_THREADS

_ti = None
_threads = None
_STARTING = threading.RLock()
"""Held while Taichi is imported, started or restarted: one runtime per process, which a second
ti.init from another thread at once would end under the first's kernels (and redirect_stdout,
process-wide, would leave sys.stdout swapped)."""

THREAD_STACK_BYTES = 8 * 2**20
"""A thread's stack when RLIMIT_STACK does not say (glibc takes that limit as the default)."""
TAICHI_ADDRESS_SPACE_BYTES = 2 * 2**30
"""Address space Taichi's start maps besides the thread stacks: a 1 GiB host memory pool, LLVM,
its runtime, with room."""


def taichi():
    """The taichi module, imported without its banner or its network version check."""
    global _ti
    with _STARTING:
        if _ti is None:
            os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
            os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
            # Taichi takes any sys.stdout but the process's own for a notebook's, says so on stderr
            # and wraps every kernel launch; tmaze's kernels never print, and the CLI's stdout is a
            # filter over the real one (tmaze.cli.safe_streams).
            os.environ.setdefault("TI_ENABLE_PYBUF", "0")
            usable_cache_folders(os.environ)
            finder = _QuickerSourceLookups()
            sys.meta_path.insert(0, finder)
            try:
                with _signals_held():
                    import taichi
            finally:
                sys.meta_path.remove(finder)
            _short_source_positions()
            _one_parse_at_a_time()
            _ti = taichi
    return _ti


@contextlib.contextmanager
def _signals_held():
    """SIGINT and SIGTERM that arrive in the block are delivered after it. Taichi's import runs
    code with bare `except:` and fallbacks: the exception a handler raises there (Ctrl-C's
    KeyboardInterrupt, the CLI's Terminated) was lost, or came out as an unrelated error. Only
    the main thread takes signals; elsewhere the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = []
    previous = {
        sig: signal.signal(sig, lambda signum, frame: held.append(signum))
        for sig in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        for sig in dict.fromkeys(held):
            signal.raise_signal(sig)


def _short_source_positions():
    """Taichi's frontend formats a caret diagram of the source for every AST node it compiles,
    wrapped by textwrap: a large share of each kernel's compile time, even from the offline
    cache. Only its error messages show them: keep the file, line,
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


_PARSING = threading.RLock()
"""Held while ast.parse runs (see _one_parse_at_a_time)."""
_ast_parse = ast.parse
"""The standard library's ast.parse, which the process's ast.parse calls under _PARSING."""


def _one_parse_at_a_time():
    """ast.parse runs one call at a time in the process. CPython 3.11 keeps the recursion depth
    of its conversion of a parsed tree to Python objects in state all threads share, so two
    threads parsing at once can fail with "SystemError: AST constructor recursion depth
    mismatch": Taichi's frontend parses every function of a kernel it compiles (in a live view's
    learner thread), Textual parses an action's arguments with ast.literal_eval (in the UI's),
    Python's tracebacks parse the lines they underline."""
    if getattr(ast.parse, "one_at_a_time", False):
        return

    @functools.wraps(_ast_parse)
    def parse(*args, **kwargs):
        with _PARSING:
            return _ast_parse(*args, **kwargs)

    parse.one_at_a_time = True
    ast.parse = parse  # ast.literal_eval and every module calling ast.parse look it up here


class _QuickerSourceLookups(importlib.abc.MetaPathFinder):
    """Installed while Taichi is imported: patches taichi.lang.kernel_impl as soon as it has run,
    before the rest of Taichi decorates its own functions with it.

    Taichi's frontend reads a function's source through `inspect` (a tokenizer pass over the
    function) each time it compiles a call of it, though the text cannot change within a
    process (and reflows every line of it with `textwrap`), and each decorator tells whether it
    sits in a class through `inspect.getframeinfo`, which looks for the frame's module among all
    loaded ones. The patch reads and reflows each function's source once, and the decorator's
    line from `linecache` (the line getframeinfo finds)."""

    NAME = "taichi.lang.kernel_impl"

    def find_spec(self, name, path, target=None):
        if name != self.NAME:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        run = getattr(spec.loader, "exec_module", None) if spec is not None else None
        if run is None:
            return spec

        def exec_module(module):
            run(module)
            _patch_source_lookups(module)

        spec.loader.exec_module = exec_module
        return spec


def _patch_source_lookups(kernel_impl) -> None:
    patterns = getattr(kernel_impl, "_KERNEL_CLASS_STACKFRAME_STMT_RES", None)
    needed = ("getsourcelines", "getsourcefile", "_inside_class")
    if patterns is None or not all(hasattr(kernel_impl, name) for name in needed):
        return  # another Taichi: leave it as it is

    def _inside_class(level_of_class_stackframe):
        try:
            frame = sys._getframe(level_of_class_stackframe)
        except ValueError:
            return False
        line = linecache.getline(frame.f_code.co_filename, frame.f_lineno).strip()
        return any(pattern.match(line) for pattern in patterns)

    kernel_impl.getsourcelines = functools.cache(kernel_impl.getsourcelines)
    kernel_impl.getsourcefile = functools.cache(kernel_impl.getsourcefile)
    kernel_impl._inside_class = _inside_class
    if getattr(kernel_impl, "textwrap", None) is textwrap:  # reflows each source line it reads
        kernel_impl.textwrap = types.SimpleNamespace(
            fill=functools.cache(textwrap.fill), dedent=functools.cache(textwrap.dedent)
        )


def usable_cache_folders(environ) -> None:
    """Point HOME and XDG_CACHE_HOME of `environ` at folders Taichi can use, where they are not.

    Taichi's C++ core aborts the process when HOME is unset (`home != nullptr`) and crashes when
    its offline cache folder (XDG_CACHE_HOME, else HOME/.cache) is a file. A missing or unusable
    one is replaced (for this process and its children) by a private folder under the system's
    temporary folder; usable values are left alone."""
    home = environ.get("HOME")
    if not home or not _usable_folder(home, create=False):
        environ["HOME"] = _private_folder("home")
    xdg = environ.get("XDG_CACHE_HOME")
    if xdg and _usable_folder(xdg):
        return
    default = os.path.join(environ["HOME"], ".cache")
    if _usable_folder(default):
        environ.pop("XDG_CACHE_HOME", None)
    else:
        environ["XDG_CACHE_HOME"] = _private_folder("cache")


def _usable_folder(path: str, create: bool = True) -> bool:
    """`path` is (or, with `create`, can be made) a folder this process may write."""
    if create and not os.path.lexists(path):
        with contextlib.suppress(OSError):
            os.makedirs(path, exist_ok=True)
    return os.path.isdir(path) and os.access(path, os.W_OK | os.X_OK)


def _private_folder(what: str) -> str:
    """`tmaze-UID-WHAT` in the temporary folder, made 0700 (or, when that name is taken by
    something not ours, a fresh one)."""
    path = os.path.join(tempfile.gettempdir(), f"tmaze-{os.getuid()}-{what}")
    with contextlib.suppress(FileExistsError):
        os.mkdir(path, 0o700)
    st = os.lstat(path)
    if not (os.path.isdir(path) and not os.path.islink(path) and st.st_uid == os.getuid()):
        path = tempfile.mkdtemp(prefix=f"tmaze-{what}-")
    return path


def check_threads(threads: int) -> None:
    """Refuse (TmazeError) a thread count past MAX_THREADS, or whose stacks do not fit in the
    address-space limit (`ulimit -v`): Taichi's thread pool then waits forever for threads that
    could not start."""
    if not 1 <= threads <= MAX_THREADS:
        raise TmazeError(f"--threads must be in 1..{MAX_THREADS}, not {threads}")
    import resource

    limit = resource.getrlimit(resource.RLIMIT_AS)[0]
    if limit == resource.RLIM_INFINITY:
        return
    stack = resource.getrlimit(resource.RLIMIT_STACK)[0]
    if stack == resource.RLIM_INFINITY or stack <= 0:
        stack = THREAD_STACK_BYTES
    left = limit - _address_space_used() - TAICHI_ADDRESS_SPACE_BYTES
    fit = max(0, left // stack)
    if threads > fit:
        raise TmazeError(
            f"--threads {threads}: their stacks need {threads * stack / 2**20:.0f} MiB of address "
            f"space, more than the limit (ulimit -v) leaves; use --threads {max(1, fit)} or fewer"
        )


def _address_space_used() -> int:
    """Bytes of address space this process maps now (VmSize), 0 when unknown."""
    try:
        with open("/proc/self/status", "rb") as f:
            for line in f:
                if line.startswith(b"VmSize:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


@contextlib.contextmanager
def _start_failure():
    """Taichi's start failing for want of memory (RuntimeError "Virtual memory allocation ...
    failed") is the machine's failure: one line, exit 1."""
    try:
        yield
    except RuntimeError as e:
        raise EnvironmentFailure(f"Taichi could not start: {str(e).splitlines()[-1]}") from None


@contextlib.contextmanager
def _named_cwd():
    """A working directory with a name for the block: ti.init saves it by name and goes back to
    it, which fails (FileNotFoundError) when it has been deleted. Then the block runs in / and
    the deleted one is the process's again after it, as before."""
    try:
        os.getcwd()
    except FileNotFoundError:
        here = os.open(".", os.O_RDONLY)
        try:
            os.chdir(os.sep)
            yield
        finally:
            os.fchdir(here)
            os.close(here)
        return
    yield


def init(threads: int):
    """Init Taichi on the CPU with `threads` threads, unless it already runs with that many (the
    thread count is fixed per init); returns the taichi module. A thread count that cannot start
    is refused first (check_threads)."""
    global _threads
    with _STARTING:
        ti = taichi()
        if _threads != threads:
            check_threads(threads)
            if _threads is not None:
                ti.reset()
            # ti.init prints "[Taichi] Starting on arch" with a bare print: stdout clean for --json
            with contextlib.redirect_stdout(io.StringIO()), _start_failure(), _named_cwd():
                ti.init(
                    arch=ti.cpu,
                    cpu_max_num_threads=threads,
                    default_ip=ti.i32,
                    default_fp=ti.f64,
                    log_level=ti.ERROR,
                )
            _threads = threads
    return ti


def started() -> bool:
    """Taichi runs in this process (init has been called)."""
    return _threads is not None


def ensure(threads: int = 1):
    """Taichi running: init with `threads` unless something in the process did already (a serial
    kernel, a walk or a BFS, needs one thread; a run that started more keeps them)."""
    with _STARTING:  # another thread's init may be under way: its thread count stands
        return init(threads) if _threads is None else taichi()


def exit_now(status: int) -> None:
    """End a command's process that started Taichi without the interpreter's teardown, which
    then mostly runs Taichi's and LLVM's destructors; returns at once when Taichi did not start or
    Python threads still run. What a normal exit does first is done: the output flushed (a
    failing flush returns, for the caller's normal exit to report), the atexit handlers run, and
    Taichi's program ended, which writes newly compiled kernels to its offline cache."""
    import atexit
    import threading

    if _ti is None or threading.active_count() > 1:
        return
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        return
    atexit._run_exitfuncs()
    _ti.reset()
    os._exit(status)


def threads() -> int | None:
    """Threads of the current init (None before the first)."""
    return _threads
