"""``python -m train.appearance``: runs train.sim.appearance.main (see there)."""
from .core.interrupt import run_main
from .sim.appearance import main

if __name__ == "__main__":
    run_main(main, "train.appearance")
