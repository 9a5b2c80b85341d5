"""``python -m train.export``: runs :func:`train.embedding.export.main` (its docstring says what it does)."""
from .core.interrupt import run_main
from .embedding.export import main

if __name__ == "__main__":
    run_main(main, "train.export")
