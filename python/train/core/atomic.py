"""Atomic file writes: an interrupted tool never leaves a partial file under the final name.

Every tool that writes a file (checkpoints, ONNX, grids, logs, figures, summaries) writes it
through :func:`atomic_path`: the content goes to a hidden temporary file beside the target (same
file system, so the rename is atomic), which is renamed over the target only when writing
succeeded; on any error, Ctrl-C and SIGTERM included (train.core.interrupt), the temporary file is
removed and the previous target, if any, is left as it was.

A target that exists and is not a regular file (a symbolic link, FIFO, device or directory) is
refused before anything is written: the rename would replace it by a regular file.
:func:`check_output` also refuses a target that is one of the tool's inputs.
"""
from __future__ import annotations

import contextlib
import os
import stat
from pathlib import Path
from typing import Iterable, Iterator


def check_output(path: str | os.PathLike, inputs: Iterable[str | os.PathLike] = ()) -> None:
    """Raises FileExistsError (one line) when writing ``path`` would destroy something: it exists
    and is not a regular file, or it is the same file (device and inode, whatever the spelling or
    a hard link) as one of ``inputs``."""
    target = Path(path)
    try:
        mode = target.lstat().st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        kind = ("a symbolic link" if stat.S_ISLNK(mode) else "a directory" if stat.S_ISDIR(mode)
                else "a FIFO" if stat.S_ISFIFO(mode) else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
                else "not a regular file")
        raise FileExistsError(f"{target}: exists and is {kind}: refusing to replace it")
    for source in inputs:
        if Path(source).exists() and os.path.samefile(source, target):
            raise FileExistsError(f"{target}: is the same file as the input {source}: refusing to overwrite an input")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yields a temporary path to write; renames it to ``path`` when the block succeeds.

    The temporary name keeps the target's suffix (``.x.tmp123.npz`` for ``x.npz``) because some
    writers (numpy, PIL, matplotlib) choose the format or append a suffix from it, and holds the
    process id, so that two processes writing the same file (two workers filling one cache)
    never write into each other's temporary file: the last complete one wins.
    """
    target = Path(path)
    check_output(target)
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
