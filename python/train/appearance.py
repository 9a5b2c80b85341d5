"""``python -m train.appearance``: runs :func:`train.sim.appearance.main` (its docstring says what it does)."""
from .core.interrupt import run_main
from .sim.appearance import main

if __name__ == "__main__":
    run_main(main, "train.appearance")
