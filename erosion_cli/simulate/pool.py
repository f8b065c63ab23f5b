"""The worker processes of Monte Carlo: chunks in this process or in a pool, start-up, Ctrl-C, BLAS threads.

The numerics of a chunk are in :mod:`erosion_cli.simulate.chunks`; this module only decides where
chunks run and merges their results in chunk order, so the counts and sums do not depend on the
number of workers.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import pickle
import queue
import signal
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Iterator

import numpy as np

from .chunks import ChunkPlan, ChunkResult, merge, simulate_chunk
from .montecarlo import Simulation
from .workers import IN_PROCESS, WorkerStartError, check_guard, start_mode, worker_failure

#: Seconds allowed for every worker process to start (interpreter, imports, the simulation loaded) before
#: the run is stopped: far above the 1-3 s it takes, even on a loaded machine.
STARTUP_TIMEOUT_S = 60.0

_WORKER: dict = {}


def _init_worker(sim_file: str, ready: "multiprocessing.queues.Queue") -> None:
    # Ctrl-C is handled by the parent, which cancels the pending chunks.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with open(sim_file, "rb") as f:  # written by this run's parent (_shared_file), read once
        _WORKER["sim"] = pickle.load(f)
    ready.put(os.getpid())  # the start-up handshake the parent waits for


def _run_in_worker(paths: int, seed: np.random.SeedSequence, columns: np.ndarray) -> ChunkResult:
    return simulate_chunk(_WORKER["sim"], paths, seed, columns)


@contextlib.contextmanager
def _shared_file(sim: Simulation) -> Iterator[str]:
    """The pickled simulation in a private temporary file (removed at the end), for the workers to load.

    Handing it to a spawned worker as an argument would send it through the
    pipe the worker reads only after re-importing the main module; the parent
    blocks writing anything larger than the pipe's buffer, so a worker that
    dies before reading it (an unguarded script) would leave the parent
    waiting forever.
    """
    fd, name = tempfile.mkstemp(prefix="erosion-simulation-", suffix=".pickle")
    try:
        with os.fdopen(fd, "wb") as f:
            pickle.dump(sim, f, protocol=pickle.HIGHEST_PROTOCOL)
        yield name
    finally:
        os.unlink(name)


def usable_workers(workers: int) -> int:
    """``workers``, or 1 where spawned workers cannot re-import the main module (a notice says so).

    Raises
    ------
    InputError
        When the calling script's top-level code is not under the ``__main__``
        guard, so that every worker would re-run it (:func:`erosion_cli.simulate.workers.check_guard`).
    """
    if workers <= 1 or start_mode() == IN_PROCESS:
        return 1
    check_guard(workers)
    return workers


def _await_start(ready: "multiprocessing.queues.Queue", workers: int, futures: dict) -> None:
    """Wait until ``workers`` processes have loaded the simulation; stop at a failed chunk or the time limit.

    Raises
    ------
    BrokenProcessPool
        When a worker died (the pool fails every chunk).
    WorkerStartError
        When they have not all started within :data:`STARTUP_TIMEOUT_S` seconds.
    """
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    started = 0
    while started < workers:
        try:
            ready.get(timeout=0.1)
            started += 1
            continue
        except queue.Empty:
            pass
        for future in futures:
            if future.done() and not future.cancelled() and future.exception() is not None:
                future.result()
        if time.monotonic() > deadline:
            raise worker_failure(f"did not start within {STARTUP_TIMEOUT_S:g} s ({started} of {workers} "
                                 "ready)", starting=True)


@contextlib.contextmanager
def single_threaded_children() -> Iterator[None]:
    """Let processes started inside the block use one BLAS/OpenMP thread each.

    Worker processes already run in parallel; threaded BLAS inside each would
    oversubscribe the cores. The variables are read by the libraries when a
    child process loads them, so they are set only while workers start.
    """
    keys = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    saved = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: "1" for k in keys})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def sigint_deferred() -> Iterator[None]:
    """Hold back SIGINT (Ctrl-C) inside the block; one that arrived is delivered when it ends.

    The workers are started while the chunks are submitted. A KeyboardInterrupt
    raised in the middle of starting one leaves a child that waits for the rest
    of its start-up data, and the pool's shutdown then waits for that child
    forever. With SIGINT held back, every child starts completely and the
    interrupt is raised just after, where the pool cancels the pending chunks.
    Without ``signal.pthread_sigmask`` (Windows) the block is unchanged.
    """
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def run_chunks(
    sim: Simulation,
    chunks: ChunkPlan,
    workers: int,
    progress: Callable[[int], None] | None = None,
) -> ChunkResult:
    """Simulate all chunks, in this process (``workers == 1``) or in worker processes.

    Workers are started with the ``spawn`` method (no fork of a process that
    may hold threads) and load the simulation once. Where they cannot start
    (:func:`usable_workers`) the chunks run in this process. Each worker
    reports when it has started; one that dies, or does not start within
    :data:`STARTUP_TIMEOUT_S`, stops the run with a
    :class:`~erosion_cli.simulate.workers.WorkerStartError` that says why. Results are
    merged in chunk order, each chunk from its own seed, so the counts and sums
    do not depend on ``workers``.

    Parameters
    ----------
    sim : Simulation
    chunks : ChunkPlan
    workers : int
        Processes, ≥ 1.
    progress : callable, optional
        Called with the number of paths of every finished chunk.

    Raises
    ------
    InputError
        From a script whose top-level code would be re-run by every worker (no ``__main__`` guard).
    WorkerStartError
        When worker processes die or do not start.
    """
    tasks = list(zip(chunks.sizes, chunks.seeds, chunks.columns))
    workers = usable_workers(max(1, min(workers, len(tasks))))
    if workers == 1:
        results = []
        for task in tasks:
            results.append(simulate_chunk(sim, *task))
            if progress:
                progress(task[0])
        return merge(results)
    return merge(_run_in_pool(sim, tasks, workers, progress))


def _run_in_pool(sim: Simulation, tasks: list[tuple], workers: int,
                 progress: Callable[[int], None] | None) -> list[ChunkResult]:
    """The results of ``tasks`` ``(paths, seed, columns)``, in their order, from ``workers`` spawned processes.

    Raises
    ------
    WorkerStartError
        When a worker dies, or they do not all start within :data:`STARTUP_TIMEOUT_S`.
    """
    results: list[ChunkResult | None] = [None] * len(tasks)
    context = multiprocessing.get_context("spawn")
    ready = context.Queue()
    ours = set(multiprocessing.active_children())
    with _shared_file(sim) as sim_file, ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker,
                                                            initargs=(sim_file, ready)) as pool:
        futures = {}
        started = False
        try:
            with single_threaded_children(), sigint_deferred():
                for c, task in enumerate(tasks):
                    futures[pool.submit(_run_in_worker, *task)] = c
            _await_start(ready, workers, futures)
            started = True
            for future in as_completed(futures):
                c = futures[future]
                results[c] = future.result()
                if progress:
                    progress(tasks[c][0])
        except BrokenProcessPool as exc:
            raise worker_failure(f"died {'while simulating' if started else 'while starting'} ({exc})",
                                 starting=not started) from None
        except BaseException as exc:
            for future in futures:
                future.cancel()
            if isinstance(exc, WorkerStartError):  # alive but stuck: the pool's shutdown would wait for them
                for process in set(multiprocessing.active_children()) - ours:
                    process.terminate()
            raise
    return results
