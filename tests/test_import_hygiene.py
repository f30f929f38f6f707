"""The core never imports its UI; only the tmaze/engine/ package imports taichi, and only when an
engine is made (so the CLI starts fast)."""

import re
import subprocess
import sys

from conftest import ROOT

CHECK = """
import sys
{code}
heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('taichi', 'textual', 'tui'))
print(','.join(heavy))
"""


def imported_heavy(code: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", CHECK.format(code=code)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_core_modules_pull_in_neither_taichi_nor_textual():
    core = "tmaze.core.maze, tmaze.core.metrics, tmaze.core.generate, tmaze.core.io"
    assert imported_heavy(f"import {core}, tmaze.cli") == ""


def test_importing_the_engine_package_does_not_import_taichi():
    assert imported_heavy("import tmaze.engine, tmaze.learning.learner") == ""


def test_help_and_version_do_not_import_taichi():
    code = """
import contextlib, io
from tmaze.cli import build_parser, main
parser = build_parser()  # every command's parser, as `tmaze --help` builds them
names = next(a for a in parser._actions if a.dest == 'command').choices
for argv in [['--help'], ['--version']] + [[name, '--help'] for name in names]:
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            main(argv)
        except SystemExit:
            pass
"""
    assert imported_heavy(code) == ""


def test_info_and_generate_below_the_kernel_threshold_do_not_import_taichi():
    # Below tmaze.core.generate.KERNEL_MIN_ROOMS rooms the carve is pure Python: small generates
    # start instantly. 21 x 21 has 100 rooms.
    code = """
import io, contextlib
from tmaze.cli import main
from tmaze.core.generate import KERNEL_MIN_ROOMS
assert KERNEL_MIN_ROOMS > 100
with contextlib.redirect_stdout(io.StringIO()):
    assert main(['info', 'mazes/maze21.txt']) == 0
    assert main(['generate', '21']) == 0
"""
    assert imported_heavy(code) == ""


def test_generate_from_the_kernel_threshold_carves_with_taichi():
    code = """
import io, contextlib
import tmaze.core.generate
from tmaze.cli import main
tmaze.core.generate.KERNEL_MIN_ROOMS = 100
with contextlib.redirect_stdout(io.StringIO()) as out:
    assert main(['generate', '21']) == 0
assert out.getvalue().count('\\n') == 21  # the maze and nothing else (no Taichi banner)
"""
    assert "taichi" in imported_heavy(code).split(",")


IMPORT = re.compile(r"^\s*(?:import|from)\s+([\w.]+)", re.MULTILINE)
TOP_LEVEL_IMPORT = re.compile(r"^(?:import|from)\s+([\w.]+)", re.MULTILINE)


def imports_of(path, pattern=IMPORT) -> set[str]:
    return {m.split(".")[0] for m in pattern.findall(path.read_text())}


def test_nothing_under_tmaze_imports_textual_or_tui():
    # The library never imports its UI. The one exception is tmaze/cli/, a front end like tui/
    # itself: `tmaze tui` may import tui inside its cmd_ function, never at module level.
    offenders = []
    for p in sorted((ROOT / "tmaze").rglob("*.py")):
        pattern = TOP_LEVEL_IMPORT if p.parent.name == "cli" else IMPORT
        if imports_of(p, pattern) & {"textual", "tui"}:
            offenders.append(p.name)
    assert offenders == []


def test_only_the_engine_package_imports_taichi():
    engine = ROOT / "tmaze" / "engine"
    importers = [p for p in sorted((ROOT / "tmaze").rglob("*.py")) if "taichi" in imports_of(p)]
    assert importers  # the check itself still sees the engine's import
    assert [p.name for p in importers if engine not in p.parents] == []


def test_importing_any_tmaze_module_initialises_no_taichi():
    # kernel modules import taichi (they define kernels) but only a learning run or a carve may
    # start it: an import that did would fix the thread count before the run chose it
    code = """
import importlib, pkgutil
import tmaze
from tmaze.engine import runtime
names = [m.name for m in pkgutil.walk_packages(tmaze.__path__, 'tmaze.')]
names = [n for n in names if not n.endswith('__main__')]  # that one runs the CLI
for name in names:
    importlib.import_module(name)
assert 'tmaze.engine.carve' in names and 'tmaze.engine.packed_kernels' in names, names
assert runtime.threads() is None, 'taichi was initialised at import'
"""
    imported_heavy(code)
