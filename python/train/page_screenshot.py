"""``python -m train.page_screenshot``: runs train.view.screenshot.main (see there)."""
from .core.interrupt import run_main
from .view.screenshot import main

if __name__ == "__main__":
    run_main(main, "train.page_screenshot")
