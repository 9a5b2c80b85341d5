"""``python -m train.area``: runs :func:`train.sim.area.main` (its docstring says what it does)."""
from .core.interrupt import run_main
from .sim.area import main

if __name__ == "__main__":
    run_main(main, "train.area")
