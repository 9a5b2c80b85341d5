"""``python -m train.terrain_map``: runs train.terrain.terrain_map.main (see there)."""
from .core.interrupt import run_main
from .terrain.terrain_map import main

if __name__ == "__main__":
    run_main(main, "train.terrain_map")
