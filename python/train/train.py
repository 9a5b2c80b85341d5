"""``python -m train.train``: runs train.training.trainer.main (see there)."""
from .core.interrupt import run_main
from .training.trainer import main

if __name__ == "__main__":
    run_main(main, "train.train")
