"""``python -m train.area``: runs train.sim.area.main (see there)."""
from .core.interrupt import run_main
from .sim.area import main

if __name__ == "__main__":
    run_main(main, "train.area")
