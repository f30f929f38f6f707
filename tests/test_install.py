"""A regular (non-editable) install works: the wheel carries every package, and the installed
`tmaze` runs `bench --reference` and `tui --help` from a folder outside the checkout.

The wheel is built by pip (its own isolated build) and installed with --no-deps into a fresh venv;
the dependencies (taichi, numpy, textual, ...) come from this test's environment through a .pth
line appended to the fresh venv's sys.path. A .pth line adds a folder and nothing more: the
editable install of this checkout living there (its own .pth and finder) is not activated, so
`import tmaze` can only find the wheel's copy, which the test asserts.
"""

import os
import subprocess
import sys
import sysconfig
import zipfile

import pytest
from helpers import ROOT

pytestmark = pytest.mark.slow


def _run(args, cwd, timeout=600, env=None):
    out = subprocess.run(
        [str(a) for a in args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env
    )
    assert out.returncode == 0, f"{args}: {out.stderr[-3000:]}"
    return out.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv, elsewhere, env): a fresh venv with the wheel installed, a folder outside the checkout,
    and the environment to run in (no PYTHONPATH)."""
    tmp = tmp_path_factory.mktemp("install")
    _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", tmp / "wheels", ROOT],
        cwd=tmp,
    )
    (wheel,) = (tmp / "wheels").glob("tmaze-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for module in (
        "tmaze/__init__.py",
        "tmaze/cli/__init__.py",
        "tmaze/engine/__init__.py",
        "tmaze/batch/__init__.py",
        "tmaze/experiments/numpy_reference.py",
        "tmaze/records/report.py",
        "tmaze/gym.py",
        "tui/__init__.py",
    ):
        assert module in names, f"the wheel lacks {module}"
    assert not any(n.startswith(("tests/", "bench/")) for n in names)

    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", venv], cwd=tmp)
    python = venv / "bin" / "python"
    purelib = _run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=tmp
    ).strip()
    deps = sysconfig.get_paths()["purelib"]
    with open(os.path.join(purelib, "_tmaze_test_deps.pth"), "w") as f:
        f.write(deps + "\n")
    _run([python, "-m", "pip", "install", "-q", "--no-deps", "--no-index", wheel], cwd=tmp)
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return venv, elsewhere, env


def test_import_finds_the_installed_wheel(installed):
    venv, elsewhere, env = installed
    where = _run(
        [
            venv / "bin" / "python",
            "-c",
            "import tmaze.experiments.numpy_reference; print(tmaze.__file__)",
        ],
        cwd=elsewhere,
        env=env,
    ).strip()
    assert where.startswith(str(venv)) and not where.startswith(str(ROOT) + os.sep + "tmaze")


def test_installed_bench_reference_runs_from_another_folder(installed):
    venv, elsewhere, env = installed
    out = _run(
        [
            venv / "bin" / "tmaze",
            "bench",
            "--reference",
            "--experiment",
            "heuristics",
            "--sizes",
            "7",
            "--repeats",
            "1",
            "--episodes",
            "30",
            "--max-moves",
            "1000",
            "--reference-cap",
            "20000",
            "--agents",
            "1",
            "-q",
            "--no-plot",
        ],
        cwd=elsewhere,
        env=env,
    )
    assert "numpy reference" in out and "4 of 4 runs" in out


def test_installed_tui_help_runs_from_another_folder(installed):
    venv, elsewhere, env = installed
    out = _run([venv / "bin" / "tmaze", "tui", "--help"], cwd=elsewhere, env=env)
    assert out.startswith("usage: tmaze tui")
