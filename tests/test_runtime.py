"""Taichi as tmaze starts it: the frontend's short source positions keep compile errors useful, and
its source lookups read once still tell class kernels from plain ones."""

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
