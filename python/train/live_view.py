"""``python -m train.live_view`` (``aerloc_view``): runs train.view.server.main (see there)."""
from .core.interrupt import run_main
from .view.server import main

if __name__ == "__main__":
    run_main(main, "aerloc_view")
