"""The documentation: the API page lists every public name, each with a docstring of its own, and
the repository speaks of the project, never of who worked on it."""

import importlib
import inspect
import re
import shlex
import subprocess
import sys

import pytest
from helpers import ROOT

import tmaze

API_PAGE = ROOT / "docs" / "api.md"


def exported():
    """(public name, "module.attribute") for each name of `tmaze.__all__`."""
    for name, target in tmaze._EXPORTS.items():
        module, attr = target if isinstance(target, tuple) else (target, name)
        yield name, f"{module}.{attr}"


def test_the_api_page_documents_every_public_name_from_where_it_is_defined():
    page = API_PAGE.read_text(encoding="utf-8")
    directives = re.findall(r"^::: (\S+)$", page, flags=re.M)
    assert directives == [target for _, target in exported()]
    for name, _ in exported():
        assert f"### `tmaze.{name}`" in page
    assert set(tmaze.__all__) == {"__version__", *tmaze._EXPORTS}


@pytest.mark.parametrize("name, target", list(exported()))
def test_every_public_name_has_a_docstring_of_its_own(name, target):
    obj = getattr(tmaze, name)
    if isinstance(obj, dict):  # a module constant: its docstring is the string after it
        module = importlib.import_module(target.rpartition(".")[0])
        source = inspect.getsource(module)
        assert re.search(rf"^{name}\b.*?\n\"\"\"", source, flags=re.M | re.S), name
        return
    doc = obj.__dict__.get("__doc__") if inspect.isclass(obj) else obj.__doc__
    assert doc and doc.strip(), f"tmaze.{name} has no docstring"


def console_blocks():
    """(file, command, expected stdout) for each `$ tmaze ...` of a console block in the docs."""
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = path.read_text(encoding="utf-8")
        for block in re.findall(r"```console\n(.*?)```", text, flags=re.S):
            command, _, output = block.partition("\n")
            assert command.startswith("$ tmaze "), f"{path.name}: {command}"
            yield pytest.param(command[2:], output, id=f"{path.name}:{command[8:40]}")


@pytest.mark.parametrize("command, expected", list(console_blocks()))
def test_console_examples_print_what_the_docs_show(command, expected):
    out = subprocess.run(
        [sys.executable, "-m", "tmaze", *shlex.split(command)[1:]],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout == expected


def test_no_sentence_says_who_did_the_work():
    words = re.compile("engine" + "er|the " + "lead", flags=re.I)
    places = [ROOT / "README.md", ROOT / "docs", ROOT / "bench", ROOT / "tests", ROOT / "tmaze"]
    places.append(ROOT / "tui")
    found = []
    for place in places:
        files = [place] if place.is_file() else sorted(place.rglob("*"))
        for path in files:
            if path.suffix not in {".md", ".py", ".toml", ".txt"}:
                continue
            for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if words.search(line):
                    found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not found, "\n".join(found)


def test_the_readme_is_short_and_points_to_the_site():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 250
    assert lines.index("## Quick start") < 10  # the two commands come first
    assert any("make docs" in line for line in lines)
