"""``python -m train.gridfile``: runs train.grid.format.main (see there)."""
from .grid.format import main

if __name__ == "__main__":
    raise SystemExit(main())
