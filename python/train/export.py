"""``python -m train.export``: runs train.embedding.export.main (see there)."""
from .core.interrupt import run_main
from .embedding.export import main

if __name__ == "__main__":
    run_main(main, "train.export")
