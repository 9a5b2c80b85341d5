"""``python -m train.gridfile``: runs :func:`train.grid.format.main` (its docstring says what it does)."""
from .grid.format import main

if __name__ == "__main__":
    raise SystemExit(main())
