"""Whether Monte-Carlo worker processes can start from this program, and what to say when they cannot.

Workers are started with ``spawn``: each is a fresh interpreter that first
re-imports the program's main module, the way :mod:`multiprocessing` does,
so code at the top level of a script runs again in every worker. Three cases
(:func:`start_mode`):

* the main module is not re-imported (``python -c``, an interactive session
  or a notebook, ``python -m package``, the ``erosion`` command): workers
  start;
* it is a script file: workers start when the call that reached here is
  under ``if __name__ == "__main__":`` (or any ``if`` that tests
  ``__name__``). When it is not, every worker would re-run the script and
  call ``validate`` again, which cannot start processes of its own and dies;
  :func:`check_guard` refuses at once with the line to guard instead;
* it is a file that cannot be re-imported (``python -`` reads the script
  from stdin, ``__file__ == "<stdin>"``): the chunks are simulated in this
  process, with a notice.

Any other failure to start (a worker killed, or stuck in the main module's
top-level code) is caught while the workers start, by :mod:`erosion_cli.simulate.montecarlo`,
with :func:`worker_failure` as its message.
"""

from __future__ import annotations

import ast
import os
import sys
import warnings
from pathlib import Path
from types import FrameType, ModuleType

from ..errors import ErosionError, InputError

#: The guard every message names.
GUARD = 'if __name__ == "__main__":'

#: Ways of running the chunks (:func:`start_mode`).
SPAWN, IN_PROCESS = "spawn", "in-process"


class WorkerStartError(ErosionError):
    """Worker processes died or did not start (exit code 1): the message says why and what to change."""


def _main_module() -> ModuleType | None:
    return sys.modules.get("__main__")


def reimported_main() -> str | None:
    """The file a spawned worker re-runs before anything else, or None when it re-runs nothing.

    Mirrors :func:`multiprocessing.spawn.get_preparation_data`: a main module run
    by name (``python -m x``) is re-imported by name unless it is a package's
    ``__main__``; otherwise one with a ``__file__`` is re-run from that path.
    """
    main = _main_module()
    if main is None:
        return None
    name = getattr(getattr(main, "__spec__", None), "name", None)
    if name is not None and (name == "__main__" or name.endswith(".__main__")):
        return None
    return getattr(main, "__file__", None)


def start_mode() -> str:
    """:data:`SPAWN`, or :data:`IN_PROCESS` (with a :class:`RuntimeWarning`) when workers cannot re-import the main module."""
    path = reimported_main()
    if path is None or os.path.isfile(path):
        return SPAWN
    notice = (f"validate: the main module is {path!r}, which worker processes cannot re-import (a script read "
              "from stdin); simulating in this process instead (the same results, on one core). Save the script "
              f"to a file with its code under {GUARD} to use every core.")
    frame = _main_frame(_main_module())  # the notice points at the script's line, not at erosion's
    if frame is None:
        warnings.warn(notice, RuntimeWarning, stacklevel=2)
    else:
        warnings.warn_explicit(notice, RuntimeWarning, frame.f_code.co_filename, frame.f_lineno)
    return IN_PROCESS


def _main_frame(main: ModuleType) -> FrameType | None:
    """The frame running the main module's top-level code, if the current call came from there."""
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_code.co_name == "<module>" and frame.f_globals is vars(main):
            return frame
        frame = frame.f_back
    return None


def _tests_name(node: ast.expr) -> bool:
    return any(isinstance(n, ast.Name) and n.id == "__name__" for n in ast.walk(node))


def guarded(source: str, line: int) -> bool:
    """Whether top-level line ``line`` (1-based) of a module's source is inside an ``if`` that tests ``__name__``.

    A source that does not parse counts as guarded: nothing can be said about it.
    """
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError):
        return True
    return any(isinstance(node, ast.If) and _tests_name(node.test) and node.lineno <= line <= node.end_lineno
               for node in ast.walk(tree))


def check_guard(workers: int) -> None:
    """Refuse to start workers that would re-run the calling script's unguarded top-level code.

    Parameters
    ----------
    workers : int
        Worker processes about to be started (named in the message).

    Raises
    ------
    InputError
        ``script:line``, the line of the main script whose top-level code led
        here, when it is not under :data:`GUARD` and workers would re-run it.
    """
    path, main = reimported_main(), _main_module()
    if path is None or not os.path.isfile(path):
        return
    frame = _main_frame(main)
    if frame is None:
        return
    try:
        source = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return
    if guarded(source, frame.f_lineno):
        return
    raise InputError(path, f"this line runs validate with {workers} worker processes outside {GUARD}. Each worker "
                     "re-runs this script from the top before it simulates, so it would call validate again and "
                     f"die. Put the script's code under {GUARD}, or pass workers=1 (one core)",
                     line=frame.f_lineno)


def worker_failure(cause: str, starting: bool) -> WorkerStartError:
    """The error of workers that died or did not start (``starting``), naming ``cause`` and the script they re-run."""
    path = reimported_main() if starting else None
    where = (f"Each worker first re-runs {path}: code at its top level that is not under {GUARD} runs again in "
             f"every worker (and may fail or wait there; an error it raised is printed above). Put that code under "
             f"{GUARD}, or pass workers=1 (--workers 1) to simulate in this process."
             if path is not None else "Pass workers=1 (--workers 1) to simulate in this process.")
    return WorkerStartError(f"Monte-Carlo worker processes {cause}. {where}")
