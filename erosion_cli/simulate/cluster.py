"""Monte-Carlo chunks as tasks on a Dask distributed cluster (``erosion validate --scheduler``).

The chunks are those of :func:`erosion_cli.simulate.montecarlo.plan_chunks`: fixed
sizes, one ``SeedSequence`` child each. Each chunk is one task, a pure
function of (simulation, size, seed, recorded columns) computed by
:func:`~erosion_cli.simulate.montecarlo.simulate_chunk`; the simulation is scattered
to every worker once. The results are merged in chunk order, as
:func:`~erosion_cli.simulate.montecarlo.run_chunks` merges them, so the counts and
floating-point sums are those of a local run with the same seed and paths.

A chunk's task has a key of its own, and its result is taken once per key.
A task re-run elsewhere (its worker was lost, or it raised and was retried)
recomputes the same chunk from the same seed and replaces the lost result:
nothing is counted twice.

``dask`` and ``distributed`` are an optional extra
(``pip install -e '.[cluster]'`` in a clone, or ``pip install dask distributed``); this module imports them only
when a cluster is used.
"""

from __future__ import annotations

import contextlib
import uuid
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Iterator

from . import montecarlo as mc
from ..errors import InputError

if TYPE_CHECKING:  # the optional extra is imported at run time only
    from distributed import Client

#: Message for a ``--scheduler`` given without the optional extra.
INSTALL_HINT = ("install the cluster extra: pip install -e '.[cluster]' in the clone of erosion, or "
                "pip install 'dask>=2024.8.0' 'distributed>=2024.8.0'")

#: Prefix of a scheduler spec that starts a local cluster: ``local:N`` for N workers.
LOCAL_PREFIX = "local:"

#: Seconds allowed to connect to an existing scheduler.
CONNECT_TIMEOUT_S = 10.0

#: Times a chunk's task is re-run after it raised (a lost worker is handled by the scheduler).
RETRIES = 3

#: Only loopback addresses are used by a local cluster.
LOCAL_HOST = "127.0.0.1"


@dataclass(frozen=True)
class Scheduler:
    """Where the chunks run.

    Attributes
    ----------
    spec : str
        As given: an address such as ``tcp://host:8786``, or ``local:N``.
    local_workers : int or None
        N for ``local:N`` (a local cluster started for the run), None for an address.
    """

    spec: str
    local_workers: int | None

    @classmethod
    def parse(cls, spec: str) -> "Scheduler":
        """Read a ``--scheduler`` value.

        Raises
        ------
        InputError
            For an empty value, or ``local:N`` with N not a positive integer.
        """
        if not spec.strip():
            raise InputError("--scheduler", "is empty; expected a scheduler address such as tcp://host:8786 "
                             "or local:N")
        if not spec.startswith(LOCAL_PREFIX):
            return cls(spec, None)
        count = spec[len(LOCAL_PREFIX):]
        if not (count.isascii() and count.isdigit()) or int(count) < 1:
            raise InputError("--scheduler", f"{spec!r}: expected local:N with N a positive number of workers")
        return cls(spec, int(count))


def _distributed():
    """The ``distributed`` package, or an :class:`InputError` saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise InputError("--scheduler", INSTALL_HINT) from None
    return distributed


@contextlib.contextmanager
def connect(scheduler: Scheduler) -> Iterator["Client"]:
    """A client of the scheduler; for ``local:N``, of a local cluster started (and closed) here.

    The local cluster has N worker processes of one thread each; its
    scheduler, workers, nannies and status page listen on 127.0.0.1 only
    (free ports). The nannies restart a worker process that dies and start
    each with one BLAS thread (``distributed.nanny.pre-spawn-environ``).

    Raises
    ------
    InputError
        Without the cluster extra, or when the scheduler cannot be reached
        within :data:`CONNECT_TIMEOUT_S` seconds.
    """
    distributed = _distributed()
    with contextlib.ExitStack() as stack:
        if scheduler.local_workers is not None:
            cluster = stack.enter_context(distributed.LocalCluster(
                n_workers=scheduler.local_workers, threads_per_worker=1, processes=True, host=LOCAL_HOST,
                dashboard_address=f"{LOCAL_HOST}:0"))
            client = stack.enter_context(distributed.Client(cluster))
        else:
            try:
                client = distributed.Client(scheduler.spec, timeout=CONNECT_TIMEOUT_S)
            except (OSError, ValueError) as exc:
                raise InputError("--scheduler", f"cannot connect to the scheduler at {scheduler.spec}: {exc}") from None
            stack.enter_context(client)
        yield client


def worker_count(client: "Client") -> int:
    """Workers connected to the client's scheduler now."""
    return len(client.scheduler_info()["workers"])


def run_on_cluster(
    client: "Client",
    sim: mc.Simulation,
    chunks: mc.ChunkPlan,
    progress: Callable[[int], None] | None = None,
) -> mc.ChunkResult:
    """Simulate all chunks as tasks of the client's cluster; merge in chunk order.

    Parameters
    ----------
    client : distributed.Client
    sim : Simulation
        Scattered to every worker once.
    chunks : ChunkPlan
    progress : callable, optional
        Called with the number of paths of every chunk as its result arrives.

    Returns
    -------
    ChunkResult
        Equal, counts and sums, to :func:`erosion_cli.simulate.montecarlo.run_chunks`
        of the same chunks.

    Notes
    -----
    Task keys are ``erosion-chunk-<run>-<index>`` with a random run token, so
    runs sharing a scheduler never share results. A task that raises is
    re-run up to :data:`RETRIES` times; one whose worker is lost is
    rescheduled by the scheduler (``distributed.scheduler.allowed-failures``
    times). Either way the chunk's result is recomputed from its own seed and
    taken once.
    """
    distributed = _distributed()
    run = uuid.uuid4().hex[:12]
    shared = client.scatter(sim, broadcast=True, hash=False)
    futures = {
        client.submit(mc.simulate_chunk, shared, size, seed, columns, key=f"erosion-chunk-{run}-{c}",
                      retries=RETRIES): c
        for c, (size, seed, columns) in enumerate(zip(chunks.sizes, chunks.seeds, chunks.columns))
    }
    results: list[mc.ChunkResult | None] = [None] * len(futures)
    pending = dict(futures)
    try:
        for future in distributed.as_completed(futures):
            c = pending.pop(future)
            results[c] = future.result()
            future.release()  # the cluster may forget the result: it has been taken
            if progress:
                progress(chunks.sizes[c])
    finally:
        client.cancel([*pending, shared])
    return mc.merge(results)
