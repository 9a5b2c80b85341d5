"""``python -m train.train``: runs :func:`train.training.trainer.main` (its docstring says what it does)."""
from .core.interrupt import run_main
from .training.trainer import main

if __name__ == "__main__":
    run_main(main, "train.train")
