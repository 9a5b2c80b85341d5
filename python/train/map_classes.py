"""``python -m train.map_classes``: runs :func:`train.terrain.classes.main` (its docstring says what it does)."""
from .core.interrupt import run_main
from .terrain.classes import main

if __name__ == "__main__":
    run_main(main, "train.map_classes")
