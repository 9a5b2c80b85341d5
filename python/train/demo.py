"""``python -m train.demo``: runs :func:`train.evaluation.demo.main` (its docstring says what it does)."""
from .core.interrupt import run_main
from .evaluation.demo import main

if __name__ == "__main__":
    run_main(main, "train.demo")
