"""``python -m train.mavlink_bridge``: runs train.runtime.bridge.main (see there)."""
import sys

from .runtime.bridge import main

if __name__ == "__main__":
    sys.exit(main())
