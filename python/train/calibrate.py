"""``python -m train.calibrate``: runs :func:`train.evaluation.calibrate.main` (its docstring says what it does)."""
import sys

from .evaluation.calibrate import main

if __name__ == "__main__":
    sys.exit(main())
