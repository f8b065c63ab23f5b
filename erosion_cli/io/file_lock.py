"""One writer at a time per output file: an exclusive lock on a sidecar file ``PATH.lock``.

Every write of a result file or a figure goes through
:func:`erosion_cli.io.results.atomic_path`, which holds this lock from its check
of the destination to the rename over it; a command that must look inside
the file first (``validate``: is there a ``/validation`` already?) takes the
lock around that check and the write together. A second writer waits (with a
notice naming the holder's process id) and then sees what the first one
wrote; it gives up after :data:`WAIT_S` seconds with :class:`OutputBusy`.

The lock is ``fcntl.flock`` on ``PATH.lock``, which holds the holder's pid.
The kernel releases it when the holder exits, however it exits, so a crashed
writer never leaves the file locked. The holder removes the sidecar before
releasing it; a waiter that then acquires the removed file tries again on the
new one. The lock is re-entrant within a thread. Where ``fcntl`` is missing
(Windows) there is no lock.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from pathlib import Path
from typing import Callable, Iterator

from ..errors import ErosionError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

#: Suffix of the sidecar lock file.
SUFFIX = ".lock"

#: Seconds a writer waits for another one before giving up (writes themselves take seconds).
WAIT_S = 300.0

#: Seconds between two attempts to take a held lock.
POLL_S = 0.05

_held = threading.local()


class OutputBusy(ErosionError):
    """Another process kept writing the output for :data:`WAIT_S` seconds (exit code 2)."""

    exit_code = 2


def lock_path(path: str | Path) -> Path:
    """The sidecar lock file of ``path``: ``PATH.lock`` next to it."""
    path = Path(path)
    return path.with_name(path.name + SUFFIX)


def holder(path: str | Path) -> str:
    """The process id written in ``path``'s lock file, or ``'?'``."""
    try:
        return lock_path(path).read_text().strip() or "?"
    except OSError:
        return "?"


def _try_lock(lock: Path) -> int | None:
    """A descriptor of ``lock`` holding its exclusive lock, or None when another process holds it."""
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    try:
        current = os.stat(lock)
    except FileNotFoundError:
        current = None
    if current is None or not os.path.samestat(os.fstat(fd), current):  # removed by the holder we waited for
        os.close(fd)
        return _try_lock(lock)
    return fd


@contextlib.contextmanager
def exclusive(path: str | Path, notify: Callable[[str], None] | None = None) -> Iterator[None]:
    """Hold the write lock of ``path`` inside the block.

    Parameters
    ----------
    path : str or Path
        The output file (or folder) to be written; its folder must exist.
    notify : callable, optional
        Called once with a line naming the other process, when the lock is held by one.

    Raises
    ------
    OutputBusy
        When another process holds the lock for :data:`WAIT_S` seconds.
    """
    lock = lock_path(path).absolute()
    held = getattr(_held, "locks", None)
    if held is None:
        held = _held.locks = set()
    if fcntl is None or lock in held:
        yield
        return
    fd = _try_lock(lock)
    if fd is None:
        if notify is not None:
            notify(f"{path}: process {holder(path)} is writing it; waiting for it to finish ({lock})")
        deadline = time.monotonic() + WAIT_S
        while fd is None:
            if time.monotonic() > deadline:
                raise OutputBusy(f"{path}: process {holder(path)} has been writing it for more than {WAIT_S:g} s "
                                 f"(lock {lock}); nothing was written, try again when it has finished")
            time.sleep(POLL_S)
            fd = _try_lock(lock)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        held.add(lock)
        yield
    finally:
        held.discard(lock)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lock)  # before the lock is released: see the module's notes
        os.close(fd)
