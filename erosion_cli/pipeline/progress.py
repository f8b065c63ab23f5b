"""Progress of long runs: a rich bar on a terminal, tqdm-style lines elsewhere (notebooks, logs), or a callback.

``validate`` (and ``compare``'s validations) advance a counter of simulated
paths. Where the output goes decides the form: a transient bar when stderr is
a terminal; otherwise one line per tenth of the run, in tqdm's layout
(``simulating paths:  40%|████      | 12000/30000 [00:05<00:07, 2.4e+03 paths/s]``),
which a notebook shows and a log keeps readable. A callable instead receives
``(done, total)`` after each chunk and prints nothing.
"""

from __future__ import annotations

import contextlib
import sys
import time
from typing import Callable, Iterator

#: What a caller may pass as ``progress``: off, on (a bar or lines, see the module), or a callback (done, total).
Progress = bool | Callable[[int, int], None] | None

#: Lines printed by the text form over a run (one per tenth, and the end).
STEPS = 10


def _clock(seconds: float) -> str:
    """``mm:ss`` (``h:mm:ss`` from an hour) as tqdm prints durations."""
    m, s = divmod(int(round(seconds)), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


def text_line(what: str, done: int, total: int, elapsed: float, unit: str = "paths") -> str:
    """One tqdm-style line: ``what: pct%|bar| done/total [elapsed<remaining, rate unit/s]``."""
    share = done / total if total else 1.0
    filled = int(share * 10)
    rate = done / elapsed if elapsed > 0 else float("nan")
    left = (total - done) / rate if done and rate > 0 else float("nan")
    remaining = _clock(left) if left == left else "?"
    return (f"{what}: {share * 100:3.0f}%|{'█' * filled}{' ' * (10 - filled)}| {done}/{total} "
            f"[{_clock(elapsed)}<{remaining}, {rate:.3g} {unit}/s]")


@contextlib.contextmanager
def reporter(total: int, progress: Progress, what: str = "simulating paths") -> Iterator[Callable[[int], None]]:
    """Yield ``advance(n)``, called as ``n`` more of ``total`` items are done; it reports as ``progress`` says.

    Parameters
    ----------
    total : int
        Items in the run (paths).
    progress : bool, callable or None
        False/None: silent. True: a rich bar on stderr when it is a terminal, else tqdm-style lines on
        stderr, one per tenth of the run. A callable: called with ``(done, total)`` after each advance.
    what : str
        The label of the bar or lines.
    """
    if callable(progress):
        done = [0]

        def advance_callback(n: int) -> None:
            done[0] += n
            progress(done[0], total)

        yield advance_callback
    elif progress and sys.stderr.isatty():
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        with Progress(TextColumn(what), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                      console=Console(stderr=True), transient=True) as bar:
            task = bar.add_task(what, total=total)
            yield lambda n: bar.advance(task, n)
    elif progress:
        start, state = time.perf_counter(), {"done": 0, "step": 0}

        def advance_text(n: int) -> None:
            state["done"] += n
            step = STEPS if state["done"] >= total else state["done"] * STEPS // max(total, 1)
            if step > state["step"]:
                state["step"] = step
                print(text_line(what, state["done"], total, time.perf_counter() - start), file=sys.stderr,
                      flush=True)

        yield advance_text
    else:
        yield lambda n: None
