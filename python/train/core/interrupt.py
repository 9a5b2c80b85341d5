"""How every long tool ends on SIGINT (Ctrl-C) or SIGTERM: one line, no traceback, exit 128 + N.

    if __name__ == "__main__":
        run_main(main, "train.grid")

Both signals raise :class:`Interrupted` (a KeyboardInterrupt) in the tool's process, so the
stack unwinds as it does for Ctrl-C: :func:`train.core.atomic.atomic_path` removes its temporary file
and renames nothing, and a tool's own ``except KeyboardInterrupt`` (train.grid's resume hint)
still runs. The tool's multiprocessing workers (a process pool, data-loader workers) are stopped
at once, so that nothing waits for their jobs; a worker that gets the signal itself (Ctrl-C
reaches the whole process group) exits silently: only the tool reports, once, and a second
Ctrl-C during the clean-up is ignored.
Python's own imports before ``main`` starts are outside this: a Ctrl-C in the first second
still gives the interpreter's traceback.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from typing import Callable, NoReturn


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM, as an exception that unwinds the stack."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def signal_name(signum: int) -> str:
    return signal.Signals(signum).name


def run_main(main: Callable[[], int | None], prog: str) -> NoReturn:
    """Runs ``main()`` and exits with its status (None: 0), or after one line on stderr with
    128 + N when signal N (SIGINT or SIGTERM) interrupts it."""
    tool_pid = os.getpid()
    received: list[int] = []

    def on_signal(signum, frame):
        if os.getpid() != tool_pid:
            os._exit(128 + signum)  # a forked worker: quietly, the tool reports
        received.append(signum)
        if len(received) == 1:  # a second Ctrl-C must not interrupt the clean-up of the first
            # Workers stopped now, so that unwinding (a pool waiting for its jobs) ends at once.
            for child in multiprocessing.active_children():
                child.terminate()
            raise Interrupted(signum)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    try:
        code = main()
    except BaseException as error:
        # Once a signal has come, whatever unwinding raises (a broken process pool, a data
        # loader missing its workers) is that signal's doing, not a bug to show as a traceback.
        if not received and not isinstance(error, KeyboardInterrupt):
            raise
        signum = received[0] if received else signal.SIGINT
        print(f"{prog}: interrupted by {signal_name(signum)}; no incomplete file was given its final name",
              file=sys.stderr)
        code = 128 + signum
    sys.exit(code or 0)
