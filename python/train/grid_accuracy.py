"""``python -m train.grid_accuracy``: runs train.grid.accuracy.main (see there)."""
from .core.interrupt import run_main
from .grid.accuracy import main

if __name__ == "__main__":
    run_main(main, "train.grid_accuracy")
