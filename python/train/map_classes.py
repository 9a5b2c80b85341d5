"""``python -m train.map_classes``: runs train.terrain.classes.main (see there)."""
from .core.interrupt import run_main
from .terrain.classes import main

if __name__ == "__main__":
    run_main(main, "train.map_classes")
