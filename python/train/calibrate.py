"""``python -m train.calibrate``: runs train.evaluation.calibrate.main (see there)."""
import sys

from .evaluation.calibrate import main

if __name__ == "__main__":
    sys.exit(main())
