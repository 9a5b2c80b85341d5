"""``python -m train.flights``: runs :func:`train.evaluation.flights.command.main` (its docstring says what it does)."""
from .core.interrupt import run_main
from .evaluation.flights.command import main

if __name__ == "__main__":
    run_main(main, "train.flights")
