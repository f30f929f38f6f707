"""Taichi as tmaze starts it: the frontend's short source positions keep compile errors useful."""

import subprocess
import sys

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
