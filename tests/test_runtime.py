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


def test_kernels_compile_one_at_a_time_when_two_threads_compile_at_once(monkeypatch):
    """Two threads compiling kernels at once (a live view's readings beside its learner) take
    turns: CPython 3.11's ast.parse, which Taichi's frontend runs on every function it compiles,
    is not safe in two threads at once ("AST constructor recursion depth mismatch")."""
    import threading
    import time

    from taichi.lang import kernel_impl

    from tmaze.engine import runtime

    ti = runtime.ensure()

    @ti.kernel
    def materialize() -> ti.i32:  # Taichi's runtime starts on the thread that started Taichi
        return 1

    materialize()
    parse = kernel_impl._get_tree_and_ctx
    inside, most = [0], [0]

    def slow_parse(*args, **kwargs):
        inside[0] += 1
        most[0] = max(most[0], inside[0])
        time.sleep(0.05)  # long enough for the other thread to start its compile
        inside[0] -= 1
        return parse(*args, **kwargs)

    monkeypatch.setattr(kernel_impl, "_get_tree_and_ctx", slow_parse)

    @ti.func
    def doubled(x):
        return 2 * x

    @ti.kernel
    def first(x: ti.i32) -> ti.i32:
        return doubled(x) + 1

    @ti.kernel
    def second(x: ti.i32) -> ti.i32:
        return doubled(doubled(x))

    results = {}
    threads = [
        threading.Thread(target=lambda k=k: results.setdefault(k.__name__, k(5)))
        for k in (first, second)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == {"first": 11, "second": 20}
    assert most[0] == 1
