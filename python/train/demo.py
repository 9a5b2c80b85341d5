"""``python -m train.demo``: runs train.evaluation.demo.main (see there)."""
from .core.interrupt import run_main
from .evaluation.demo import main

if __name__ == "__main__":
    run_main(main, "train.demo")
