"""The house rules that keep the code readable, checked on the source itself: modules of at most 500
lines, functions of at most 90 lines of their own, no import circles (lazy imports included), and
one name per concept in the library (no two modules of one name, no public class defined twice),
and no Taichi kernel or func of more than 12 parameters (arrays travel bundled, compile-time
switches as one static struct)."""

import ast
from collections import defaultdict

import pytest
from helpers import ROOT

PACKAGES = ("tmaze", "tui")
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 90
MAX_TAICHI_PARAMETERS = 12
DEFINITIONS = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)


def sources():
    return sorted(p for package in PACKAGES for p in (ROOT / package).rglob("*.py"))


def module_name(path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def own_lines(node: ast.AST) -> int:
    """Lines of a function, less those of the functions and classes defined inside it."""
    lines = set(range(node.lineno, node.end_lineno + 1))
    for child in ast.walk(node):
        if child is not node and isinstance(child, DEFINITIONS):
            lines -= set(range(child.lineno, child.end_lineno + 1))
    return len(lines)


@pytest.mark.parametrize("path", sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_module_is_short(path):
    assert len(path.read_text().splitlines()) <= MAX_MODULE_LINES


def test_no_function_is_long():
    long = []
    for path in sources():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, DEFINITIONS[:2]):
                n = own_lines(node)
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n} lines)")
    assert long == []


def is_taichi(node) -> bool:
    """A function decorated @ti.kernel or @ti.func."""
    return any(
        isinstance(d, ast.Attribute) and d.attr in ("kernel", "func") for d in node.decorator_list
    )


def test_no_taichi_kernel_or_func_takes_more_than_12_parameters():
    wide, seen = [], 0
    for path in sources():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and is_taichi(node):
                seen += 1
                n = len(node.args.args)
                if n > MAX_TAICHI_PARAMETERS:
                    wide.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n})")
    assert seen > 50  # the check sees the kernels
    assert wide == []


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports anywhere in its body (lazy imports too). A package's
    __init__ importing its own members (re-exporting them) is not an edge."""
    paths = {module_name(p): p for p in sources()}
    graph = {}
    for name, path in paths.items():
        is_package = path.name == "__init__.py"
        package = name if is_package else name.rpartition(".")[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                    base = f"{base}.{node.module}" if node.module else base
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    targets.add(sub if sub in paths else base)
        targets &= paths.keys()
        targets.discard(name)
        if is_package:
            targets = {t for t in targets if not t.startswith(name + ".")}
        graph[name] = targets
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state = {}  # 1 on the stack, 2 done

    def visit(node, stack):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state:
                found = visit(nxt, stack)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node, [])
            if found:
                return found
    return None


def test_no_import_circles():
    assert find_cycle(import_graph()) is None


def test_the_cycle_finder_finds_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def library_sources():
    return sorted((ROOT / "tmaze").rglob("*.py"))


def test_no_two_library_modules_share_a_name():
    # A module is a file (its stem) or a package (its folder): a module cli/batch.py beside
    # `tmaze.batch` is as confusing as two files of one name.
    where = defaultdict(list)
    for path in library_sources():
        if path.name == "__init__.py":
            if path.parent != ROOT / "tmaze":
                where[path.parent.name].append(module_name(path))
        elif path.name != "__main__.py":
            where[path.stem].append(module_name(path))
    assert {name: mods for name, mods in where.items() if len(mods) > 1} == {}


def public_classes(path) -> list[str]:
    """Classes a module defines under a public name, at any depth (nested ones included)."""
    tree = ast.parse(path.read_text())
    return [n.name for n in ast.walk(tree) if isinstance(n, ast.ClassDef) and n.name[0] != "_"]


def test_no_public_class_name_is_defined_twice_in_the_library():
    where = defaultdict(list)
    for path in library_sources():
        for name in public_classes(path):
            where[name].append(module_name(path))
    assert {name: mods for name, mods in where.items() if len(mods) > 1} == {}


def test_the_name_checks_see_the_library():
    # the checks above pass vacuously if the walk finds nothing: it must see known names
    assert "Learner" in public_classes(ROOT / "tmaze" / "learning" / "learner.py")
    assert len(library_sources()) > 40


LAYERS = {
    "core": 0,
    "engine": 1,
    "records": 2,
    "learning": 3,
    "gym": 3,
    "experiments": 4,
    "batch": 5,
    "cli": 6,
    "tui": 6,
}
"""The library's layers, bottom up (the README's layer map): a module may import its own layer
and those below, never one above."""
UPWARD_ALLOWED = {
    # big mazes are carved and searched by compiled kernels, imported only for them
    ("tmaze.core.generate", "tmaze.engine.carve"),
    ("tmaze.core.metrics", "tmaze.engine.bfs"),
    # the report's tables are titled and marked by the experiments' definitions
    ("tmaze.records.report", "tmaze.experiments.paper"),
}


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] == "tui" or parts[-1] == "__main__":
        return parts[0] if parts[0] == "tui" else "cli"  # `python -m tmaze` is the CLI
    return parts[1] if len(parts) > 1 else None  # `tmaze` itself: the lazy API, __version__


def test_imports_point_down_the_layers():
    upward = []
    for module, targets in import_graph().items():
        for target in targets:
            a, b = layer_of(module), layer_of(target)
            if a is None or b is None or (module, target) in UPWARD_ALLOWED:
                continue
            if LAYERS[b] > LAYERS[a]:
                upward.append(f"{module} -> {target}")
    assert sorted(upward) == []


def test_every_library_package_has_a_layer():
    packages = {p.parent.name for p in library_sources() if p.parent != ROOT / "tmaze"}
    modules = {
        p.stem for p in (ROOT / "tmaze").glob("*.py") if p.stem not in ("__init__", "__main__")
    }
    assert packages | modules <= set(LAYERS)
    assert layer_of("tmaze.records.report") == "records" and layer_of("tui.app") == "tui"


def imported_modules(tree: ast.AST) -> set[str]:
    """The top-level names of every module a file imports, lazy imports included."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_no_test_module_imports_another_or_conftest():
    """Shared helpers are in tests/helpers.py and fixtures in conftest.py: a test module that
    imports another runs that module's tests' imports and hides where a helper lives."""
    tests = ROOT / "tests"
    own = {p.stem for p in tests.glob("*.py")}
    offenders = {
        f"{path.name} imports {name}"
        for path in sorted(tests.glob("*.py"))
        for name in imported_modules(ast.parse(path.read_text(), str(path)))
        if name in own and name != "helpers"
    }
    assert not offenders
    assert imported_modules(ast.parse("import test_a\nfrom conftest import X")) == {
        "test_a",
        "conftest",
    }
