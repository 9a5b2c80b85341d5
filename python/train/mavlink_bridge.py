"""``python -m train.mavlink_bridge``: runs :func:`train.runtime.bridge.main` (its docstring says what it does)."""
import sys

from .runtime.bridge import main

if __name__ == "__main__":
    sys.exit(main())
