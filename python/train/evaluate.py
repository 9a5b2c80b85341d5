"""``python -m train.evaluate``: runs train.evaluation.evaluate.main (see there)."""
from .core.interrupt import run_main
from .evaluation.evaluate import main

if __name__ == "__main__":
    run_main(main, "train.evaluate")
