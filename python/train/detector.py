"""``python -m train.detector``: runs :func:`train.detection.task.main` (its docstring says what it does)."""
from .core.interrupt import run_main
from .detection.statistics import main

if __name__ == "__main__":
    run_main(main, "train.detector")
