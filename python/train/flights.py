"""``python -m train.flights``: runs train.evaluation.flights.command.main (see there)."""
from .core.interrupt import run_main
from .evaluation.flights.command import main

if __name__ == "__main__":
    run_main(main, "train.flights")
