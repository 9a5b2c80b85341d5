"""``python -m train.bench_throughput``: runs train.training.bench_throughput.main (see there)."""
from .core.interrupt import run_main
from .training.bench_throughput import main

if __name__ == "__main__":
    run_main(main, "train.bench_throughput")
