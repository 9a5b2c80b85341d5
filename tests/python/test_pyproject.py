"""python/pyproject.toml is complete (issue 17, "a complete install"): an installed package has
every distribution its modules import, every data file they read, and working entry points."""
import ast
import fnmatch
import importlib.metadata
import re
import sys
import tomllib
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
PACKAGE = REPO_ROOT / "python" / "train"
PROJECT = tomllib.loads((REPO_ROOT / "python" / "pyproject.toml").read_text())
# Not distributions: the package itself, and the LCM message modules that the build generates
# (installed by cmake --install, see README "Running on a companion computer").
LOCAL = {"train", "aerloc"}


def normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def imported_top_level_modules() -> dict[str, str]:
    """Top-level module → one file importing it, over every module of the package, function-level
    imports included (those are the optional heavy ones, still run-time dependencies)."""
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                modules.setdefault(name.split(".")[0], str(path.relative_to(REPO_ROOT)))
    return modules


def test_every_imported_distribution_is_declared():
    declared = {normalise(re.split(r"[<>=!~\[; ]", requirement, maxsplit=1)[0])
                for requirement in PROJECT["project"]["dependencies"]}
    providers = importlib.metadata.packages_distributions()
    missing = []
    for module, where in sorted(imported_top_level_modules().items()):
        if module in sys.stdlib_module_names or module in LOCAL:
            continue
        distributions = {normalise(name) for name in providers.get(module, [])}
        assert distributions, f"{where} imports {module}, which no installed distribution provides"
        if not distributions & declared:
            missing.append(f"{module} ({where}; from {', '.join(sorted(distributions))})")
    assert not missing, "imported but not in pyproject's dependencies: " + "; ".join(missing)


def test_every_data_file_of_the_package_is_package_data():
    # Keys are packages ("train", "train.view"); patterns are relative to their package.
    patterns = [pattern if package == "train" else "/".join(package.split(".")[1:] + [pattern])
                for package, package_patterns in PROJECT["tool"]["setuptools"]["package-data"].items()
                for pattern in package_patterns]
    data = [path.relative_to(PACKAGE).as_posix() for path in PACKAGE.rglob("*")
            if path.is_file() and path.suffix not in (".py", ".pyc") and "__pycache__" not in path.parts]
    assert data, "the package has data files (configs, the live view's page)"
    unshipped = [name for name in data if not any(fnmatch.fnmatchcase(name, pattern) for pattern in patterns)]
    assert not unshipped, f"files an installed package would lack: {unshipped}"


def test_entry_points_name_functions_that_exist():
    for script, target in PROJECT["project"]["scripts"].items():
        module, function = target.split(":")
        source = PACKAGE.parent / (module.replace(".", "/") + ".py")
        assert source.is_file(), f"{script}: {module} is not a module of the package"
        defined = {node.name for node in ast.parse(source.read_text()).body if isinstance(node, ast.FunctionDef)}
        assert function in defined, f"{script}: {module} defines no {function}()"
