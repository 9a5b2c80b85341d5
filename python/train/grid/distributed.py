"""The chunked grid build as tasks on a Dask distributed cluster (issue 18; docs/grid_distributed.md).

    python -m train.grid --area demo --models models --out demo/grid.bin --workers 2
    python -m train.grid --map city.tif --models models --out city.bin --cluster tcp://scheduler:8786

Each chunk of lattice rows is one task; the client keeps the resumable chunk store and writes the
file, so the workers need only the map raster and the map model (train.grid.GridSource) and the
output is byte for byte the single-process build's. This module knows nothing of grids: it runs
a function over a set of argument tuples on a local cluster or on one by address.
"""
from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterator
from typing import Any

from distributed import Client, LocalCluster, as_completed

# The scheduler's answer to a connection; a scheduler that is not there fails within it.
CONNECT_TIMEOUT_S = 30


@contextlib.contextmanager
def cluster_client(address: str | None = None, workers: int | None = None) -> Iterator[Client]:
    """A client of the scheduler at ``address``, or of a local cluster of ``workers`` worker
    processes of one thread each (started here, stopped on leaving)."""
    if (address is None) == (workers is None):
        raise ValueError("give a scheduler address or a number of local workers, not both")
    if address is not None:
        try:
            client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as error:
            raise OSError(f"cannot reach the Dask scheduler at {address}: {error}") from None
        with client:
            if not client.scheduler_info(n_workers=-1)["workers"]:
                raise OSError(f"the Dask scheduler at {address} has no workers (start them with dask worker {address})")
            yield client
        return
    if workers < 1:
        raise ValueError(f"--workers {workers}: need at least 1")
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def threads_per_local_worker(workers: int) -> int:
    """The cores of this machine shared out among ``workers`` local worker processes."""
    return max(1, (os.cpu_count() or 1) // workers)


def completed(client: Client, function: Callable[..., Any], tasks: dict[Any, tuple]) -> Iterator[tuple[Any, Any]]:
    """(key, function(*tasks[key])) for every key, in the order the cluster finishes them. A task
    that raises raises here; leaving early cancels the tasks not yet done."""
    futures = {client.submit(function, *arguments, pure=False): key for key, arguments in tasks.items()}
    try:
        for future, result in as_completed(futures, with_results=True):
            yield futures[future], result
    finally:
        client.cancel(list(futures))
