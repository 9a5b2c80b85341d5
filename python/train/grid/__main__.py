"""``python -m train.grid``: runs train.grid.build.main (see there)."""
from ..core.interrupt import run_main
from .build import main

if __name__ == "__main__":
    run_main(main, "train.grid")
