"""The shape of python/train (issue 16): no module over 400 lines, no import cycle among train's
modules, imports at the top of a module except the optional heavy ones, and every command a thin
entry (train/__init__.py's docstring)."""
from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

from train.core.config import REPO_ROOT

PACKAGE = REPO_ROOT / "python" / "train"
MAX_LINES = 400
# Imported where they are used: matplotlib (figures only), rasterio (GDAL: a --map input only)
# and the LCM message code that a build generates (train.runtime.messages).
LAZY_IMPORTS = ("matplotlib", "rasterio", "train.runtime.messages", "aerloc")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def imported_modules(name: str, path: Path, known: set[str]) -> tuple[set[str], set[str]]:
    """train modules that ``name`` imports: (at module level, inside functions). ``from X import
    y`` counts X.y where that is a module (a package's submodule), else X."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    top, nested = set(), set()
    tree = ast.parse(path.read_text())
    top_nodes = set()
    for node in tree.body:
        for child in ast.walk(node) if isinstance(node, (ast.If, ast.Try)) else [node]:
            top_nodes.add(id(child))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                       for alias in node.names]
        else:
            continue
        for target in targets:
            (top if id(node) in top_nodes else nested).add(target)
    return {t for t in top if t in known}, nested


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (module → the modules it imports), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for successor in sorted(graph.get(node, ())):
            if state.get(successor) == 1:
                return path[path.index(successor):] + [successor]
            if successor not in state and (cycle := visit(successor)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_cycle_finder_finds_a_cycle_and_accepts_a_tree():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_every_module_has_at_most_400_lines():
    lengths = {name: len(path.read_text().splitlines()) for name, path in modules().items()}
    assert len(lengths) > 30  # the package was found
    assert {name: n for name, n in lengths.items() if n > MAX_LINES} == {}


def test_no_import_cycle_among_train_modules():
    known = set(modules())
    graph = {}
    for name, path in modules().items():
        imports, _ = imported_modules(name, path, known)
        # Importing a submodule runs its package's __init__ first.
        graph[name] = imports | {parent for target in imports
                                 for parent in (target.rsplit(".", k)[0] for k in range(1, target.count(".")))
                                 if parent in known and not name.startswith(parent + ".") and parent != name}
    assert sum(len(v) for v in graph.values()) > 50  # the imports were read
    assert find_cycle(graph) is None


def test_imports_are_at_the_top_except_the_optional_heavy_ones():
    known = set(modules())
    nested = {name: sorted(target for target in imported_modules(name, path, known)[1]
                           if not target.startswith(LAZY_IMPORTS))
              for name, path in modules().items()}
    assert {name: targets for name, targets in nested.items() if targets} == {}


@pytest.mark.parametrize("command", ["appearance", "area", "bench_throughput", "calibrate", "demo", "detector",
                                     "evaluate", "export", "flights", "grid", "grid_accuracy", "gridfile",
                                     "live_view", "map_classes", "mavlink_bridge", "page_screenshot", "simulate", "terrain_map",
                                     "train", "tune_projection"])
def test_every_documented_command_is_a_thin_entry(command):
    """``python -m train.<command>``: train/<command>.py, or train/<command>/__main__.py where the
    command names a subpackage, imports the command's main and runs it, nothing else."""
    path = PACKAGE / command / "__main__.py" if (PACKAGE / command).is_dir() else PACKAGE / f"{command}.py"
    tree = ast.parse(path.read_text())
    body = [node for node in tree.body if not isinstance(node, ast.Expr)]  # the docstring
    assert all(isinstance(node, (ast.Import, ast.ImportFrom, ast.If)) for node in body), path
    mains = [node for node in body if isinstance(node, ast.ImportFrom) and any(a.name == "main" for a in node.names)]
    assert len(mains) == 1, path
    guard = [node for node in body if isinstance(node, ast.If)]
    assert len(guard) == 1 and ast.unparse(guard[0].test) == "__name__ == '__main__'", path


def test_the_distribution_ships_every_subpackage_and_the_configs():
    project = tomllib.loads((REPO_ROOT / "python" / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = {module_name(path) for path in PACKAGE.rglob("__init__.py")}
    assert set(project["packages"]) == packages
    shipped = {path.relative_to(PACKAGE).as_posix() for pattern in project["package-data"]["train"]
               for path in PACKAGE.glob(pattern)}
    assert shipped == {path.relative_to(PACKAGE).as_posix() for path in (PACKAGE / "configs").rglob("*.yaml")}
