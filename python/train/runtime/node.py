"""aerloc_node as a child process: the demo, the load test and the integration tests start it alike."""
from __future__ import annotations

import subprocess
import threading


def start_node(command: list[str], timeout_s: float = 60.0) -> tuple[subprocess.Popen, list[str]]:
    """Start ``command`` (an aerloc_node command line) and wait for its "ready" line.

    Returns the process and the list its stderr lines (newline kept) keep arriving in: a reader
    thread drains the pipe, so a chatty node never blocks on a full pipe. Raises RuntimeError,
    with the node's last words, when it exits or stays silent for ``timeout_s``."""
    node = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    log: list[str] = []
    ready = threading.Event()

    def read() -> None:
        for line in node.stderr:
            log.append(line)
            if "ready" in line:
                ready.set()
        ready.set()  # end of output: wake the waiter, which then sees the exit

    threading.Thread(target=read, daemon=True).start()
    if not ready.wait(timeout_s) or node.poll() is not None:
        node.kill()
        raise RuntimeError("aerloc_node did not start: " + " | ".join(line.rstrip() for line in log[-3:]))
    return node, log
