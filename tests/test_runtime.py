"""Taichi as tmaze starts it: the frontend's short source positions keep compile errors useful, and
its source lookups read once still tell class kernels from plain ones."""

import json
import os
import subprocess
import sys

import pytest

KERNEL = """
from tmaze.engine import runtime
ti = runtime.init(1)
from taichi.lang.ast import ast_transformer_utils
assert ast_transformer_utils.ASTTransformerContext.get_pos_info.__module__ == runtime.__name__
@ti.kernel
def bad(x: ti.i32) -> ti.i32:
    y = x + undefined_name
    return y
bad(1)
"""


def test_a_compile_error_still_names_the_file_line_and_source(tmp_path):
    script = tmp_path / "bad_kernel.py"
    script.write_text(KERNEL)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
    assert proc.returncode == 1
    assert f'File "{script}", line 8, in bad:\ny = x + undefined_name\n' in proc.stderr
    assert 'Name "undefined_name" is not defined' in proc.stderr


CLASS_KERNELS = """
from tmaze.engine import runtime
ti = runtime.init(1)
from taichi.lang import kernel_impl
assert kernel_impl._inside_class.__module__ == runtime.__name__

@ti.func
def twice(x):
    return 2 * x

@ti.data_oriented
class Counter:
    def __init__(self, base):
        self.base = base

    @ti.kernel
    def plus(self, x: ti.i32) -> ti.i32:
        return twice(x) + self.base

@ti.kernel
def plain(x: ti.i32) -> ti.i32:
    return twice(twice(x))

print(Counter(10).plus(3), Counter(20).plus(3), plain(3))
"""


def test_class_kernels_and_a_function_called_twice_compile_with_the_cached_lookups(tmp_path):
    script = tmp_path / "class_kernels.py"
    script.write_text(CLASS_KERNELS)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["16", "26", "12"]


def test_unusable_home_and_cache_folders_are_replaced_usable_ones_kept(tmp_path):
    from tmaze.engine.runtime import usable_cache_folders

    afile = tmp_path / "afile"
    afile.write_text("x")
    for environ in ({}, {"HOME": str(afile)}, {"HOME": str(tmp_path / "missing")}):
        usable_cache_folders(environ)
        assert os.path.isdir(environ["HOME"]) and os.access(environ["HOME"], os.W_OK)
    environ = {"HOME": str(tmp_path), "XDG_CACHE_HOME": str(afile)}
    usable_cache_folders(environ)
    assert environ == {"HOME": str(tmp_path)}  # the cache falls back to HOME/.cache
    assert (tmp_path / ".cache").is_dir()
    environ = {"HOME": str(tmp_path), "XDG_CACHE_HOME": str(tmp_path / "c")}
    usable_cache_folders(environ)
    assert environ == {"HOME": str(tmp_path), "XDG_CACHE_HOME": str(tmp_path / "c")}


def test_thread_counts_past_the_cap_are_refused():
    from tmaze.core.errors import TmazeError
    from tmaze.core.limits import MAX_THREADS
    from tmaze.engine.runtime import check_threads

    for bad in (0, MAX_THREADS + 1):
        with pytest.raises(TmazeError, match=f"1..{MAX_THREADS}"):
            check_threads(bad)


@pytest.mark.slow
def test_a_command_that_ends_without_teardown_still_writes_taichis_offline_cache(tmp_path):
    """`tmaze train` ends through runtime.exit_now (no interpreter teardown): its output is
    complete and the kernels it compiled are in the cache, where the next run finds them all."""
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path))
    maze = os.path.join(os.path.dirname(__file__), "data", "maze7x7.txt")
    cache = tmp_path / "taichi" / "ticache"
    counts = []
    for _ in range(2):
        proc = subprocess.run(
            [sys.executable, "-m", "tmaze.cli", "train", maze, "--json", "-q", "--seed", "3"],
            capture_output=True,
            text=True,
            env=env,
        )
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["solved"] is True
        counts.append(len(list(cache.glob("*.tic"))))
    assert counts[0] > 0
    assert counts[1] == counts[0]  # nothing compiled afresh: every kernel came from the cache


def test_two_threads_parse_python_one_at_a_time_once_taichi_is_imported(monkeypatch):
    """A kernel compiling in one thread (Taichi's frontend parses its functions) and Textual
    parsing an action's arguments in another (ast.literal_eval) take turns: CPython 3.11's
    ast.parse is not safe in two threads at once ("AST constructor recursion depth mismatch")."""
    import ast
    import threading
    import time

    from tmaze.engine import runtime

    ti = runtime.ensure()
    assert ast.parse.one_at_a_time
    parse = runtime._ast_parse
    inside, most = [0], [0]

    def slow_parse(*args, **kwargs):
        inside[0] += 1
        most[0] = max(most[0], inside[0])
        time.sleep(0.05)  # long enough for the other thread to start its parse
        inside[0] -= 1
        return parse(*args, **kwargs)

    monkeypatch.setattr(runtime, "_ast_parse", slow_parse)

    @ti.kernel
    def materialize() -> ti.i32:  # Taichi's runtime starts on the thread that started Taichi
        return 1

    materialize()

    @ti.func
    def doubled(x):
        return 2 * x

    @ti.kernel
    def compiled(x: ti.i32) -> ti.i32:
        return doubled(doubled(x)) + 1

    results = {}
    threads = [
        threading.Thread(target=lambda: results.setdefault("kernel", compiled(5))),
        threading.Thread(target=lambda: results.setdefault("args", ast.literal_eval("(1, 'a')"))),
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == {"kernel": 21, "args": (1, "a")}
    assert most[0] == 1


RACE = """
import ast, sys, threading
sys.setswitchinterval(1e-6)
sys.path.insert(0, sys.argv[1])
from tmaze.engine import runtime
runtime.ensure()
import race_kernels

class Finalized:  # garbage whose finalizer runs Python code in the middle of a parse's allocations
    def __del__(self):
        sum(range(50))

def cycle():
    a, b = Finalized(), Finalized()
    a.b, b.a = b, a

stop, errors = False, []

def evaluate():
    while not stop:
        cycle()
        try:
            ast.literal_eval("(1, 'a', [2, 3], {'k': (4, 5)})")
        except SystemError as e:
            errors.append(e)

thread = threading.Thread(target=evaluate)
thread.start()
for i in range(KERNELS):
    try:
        getattr(race_kernels, f"k{i}")(1)
    except Exception as e:
        errors.append(e)
stop = True
thread.join()
print(len(errors), repr(errors[:1]))
"""
KERNELS = 80


def test_kernels_compile_while_another_thread_parses_without_the_ast_race(tmp_path):
    """What the lock is for, end to end: kernels compiling while another thread evaluates
    literals, with finalizers running in the middle of the parses and a switch interval of a
    microsecond. Without the lock this met "AST constructor recursion depth mismatch" in every
    run tried (1-6 of these 80 compiles)."""
    kernels = "from tmaze.engine import runtime\nti = runtime.taichi()\n"
    for i in range(KERNELS):
        kernels += (
            f"\n@ti.func\ndef f{i}(x):\n    y = x\n    for j in ti.static(range(3)):\n"
            f"        y = y * {i} + j\n    return y\n\n"
            f"@ti.kernel\ndef k{i}(x: ti.i32) -> ti.i32:\n    return f{i}(f{i}(x)) + f{i}(x)\n"
        )
    (tmp_path / "race_kernels.py").write_text(kernels)
    script = RACE.replace("KERNELS", str(KERNELS))
    proc = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split()[0] == "0", proc.stdout


def test_taichi_starts_in_a_deleted_working_directory_and_leaves_it_as_it_was(tmp_path):
    """ti.init saves the working directory by name and goes back to it: a deleted one made it
    fail with a traceback. It starts, and the process is still in its deleted directory."""
    script = """
import os, sys
os.chdir(sys.argv[1])
os.rmdir(sys.argv[1])
from tmaze.engine import runtime
runtime.init(1)
try:
    os.getcwd()
except FileNotFoundError:
    print("still in the deleted directory")
"""
    gone = tmp_path / "gone"
    gone.mkdir()
    proc = subprocess.run([sys.executable, "-c", script, str(gone)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "still in the deleted directory"


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_signal_during_taichis_import_is_delivered_after_it(sig):
    """Taichi's import runs bare `except:` and fallbacks: a Ctrl-C or the CLI's SIGTERM handler
    raising in the middle of it was lost or came out as an unrelated error. The signal arrives
    here in the middle of the import, and its handler's exception comes out once Taichi is in."""
    script = f"""
import importlib.abc, os, signal, sys

class Stopped(Exception):
    pass

def stop(signum, frame):
    raise Stopped

signal.signal(signal.SIGTERM, stop)  # as the CLI's, which raises Terminated

class SignalMidImport(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == "taichi.lang.impl":
            os.kill(os.getpid(), signal.{sig})
        return None

sys.meta_path.insert(0, SignalMidImport())
from tmaze.engine import runtime
try:
    runtime.taichi()
except (KeyboardInterrupt, Stopped) as e:
    print(type(e).__name__, "taichi.lang.impl" in sys.modules)
print(runtime.taichi().__name__, signal.getsignal(signal.SIGTERM) is stop)
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    caught = "KeyboardInterrupt" if sig == "SIGINT" else "Stopped"
    assert proc.stdout.split("\n")[:2] == [f"{caught} True", "taichi True"], proc.stdout


STARTS_FROM_THREADS = """
import sys, threading
from tmaze.engine import runtime
start, started = threading.Barrier(4), []

def begin(i):
    start.wait()
    (runtime.init if i % 2 else runtime.ensure)(2)
    started.append(runtime.threads())

threads = [threading.Thread(target=begin, args=(i,)) for i in range(4)]
for t in threads:
    t.start()
for t in threads:
    t.join()
print(started, sys.stdout is sys.__stdout__)
"""


def test_taichi_started_from_several_threads_at_once_starts_once():
    """One ti.init (a second at once failed with "Only one instance at a time"), and sys.stdout,
    which each init redirects for its start, is the process's again."""
    proc = subprocess.run(
        [sys.executable, "-c", STARTS_FROM_THREADS], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0 and "Only one instance" not in proc.stderr, proc.stderr
    assert proc.stdout == "[2, 2, 2, 2] True\n"
