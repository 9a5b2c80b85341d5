"""``python -m train.grid``: runs :func:`train.grid.build.main` (its docstring says what it does)."""
from ..core.interrupt import run_main
from .build import main

if __name__ == "__main__":
    run_main(main, "train.grid")
