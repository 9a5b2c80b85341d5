"""``python -m train.evaluate``: runs :func:`train.evaluation.evaluate.main` (its docstring says what it does)."""
from .core.interrupt import run_main
from .evaluation.evaluate import main

if __name__ == "__main__":
    run_main(main, "train.evaluate")
