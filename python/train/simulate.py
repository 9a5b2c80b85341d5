"""``python -m train.simulate``: runs :func:`train.sim.simulate.main` (its docstring says what it does)."""
from .core.interrupt import run_main
from .sim.simulate import main

if __name__ == "__main__":
    run_main(main, "train.simulate")
