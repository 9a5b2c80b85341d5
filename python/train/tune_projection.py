"""``python -m train.tune_projection``: runs train.embedding.projection_tuning.main (see there)."""
from .core.interrupt import run_main
from .embedding.projection_tuning import main

if __name__ == "__main__":
    run_main(main, "train.tune_projection")
