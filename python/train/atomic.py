"""Atomic file writes: an interrupted tool never leaves a partial file under the final name.

Every tool that writes a file (checkpoints, ONNX, grids, logs, figures, summaries) writes it
through :func:`atomic_path`: the content goes to a hidden temporary file beside the target (same
file system, so the rename is atomic), which is renamed over the target only when writing
succeeded; on any error the temporary file is removed and the previous target, if any, is
left as it was.
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yields a temporary path to write; renames it to ``path`` when the block succeeds.

    The temporary name keeps the target's suffix (``.x.tmp123.npz`` for ``x.npz``) because some
    writers (numpy, PIL, matplotlib) choose the format or append a suffix from it, and holds the
    process id, so that two processes writing the same file (two workers filling one cache)
    never write into each other's temporary file: the last complete one wins.
    """
    target = Path(path)
    tmp = target.with_name(f".{target.stem}.tmp{os.getpid()}{target.suffix}")
    try:
        yield tmp
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
