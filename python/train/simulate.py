"""``python -m train.simulate``: runs train.sim.simulate.main (see there)."""
from .core.interrupt import run_main
from .sim.simulate import main

if __name__ == "__main__":
    run_main(main, "train.simulate")
