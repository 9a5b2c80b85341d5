"""``python -m train.detector``: runs train.detection.statistics.main (see there)."""
from .core.interrupt import run_main
from .detection.statistics import main

if __name__ == "__main__":
    run_main(main, "train.detector")
