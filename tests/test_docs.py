"""The documentation: the API page lists every public name, each with a docstring of its own, and
the repository speaks of the project, never of who worked on it."""

import importlib
import inspect
import re

import pytest
from conftest import ROOT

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
