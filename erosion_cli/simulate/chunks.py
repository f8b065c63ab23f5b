"""One chunk of Monte-Carlo paths: stepping, checks at the grid times, streaming sums; chunk plans.

Paths are simulated in chunks of columns; a chunk's result holds counters and
streaming sums only (plus a few recorded paths), so memory does not grow with
the number of paths. Chunk ``c`` draws from its own generator seeded by
``SeedSequence(seed).spawn(...)[c]``, so results do not depend on how chunks
are spread over worker processes.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

from ..geometry.sets import every_set
from .bridge import tube_crossing
from .montecarlo import EXACT_OU, Simulation
from .screen import APPLIED_AFFINE, APPLIED_LAW

#: numpy bit generator of every chunk. SFC64 draws normals about 1.4x faster than PCG64 here. Its state
#: holds a 64-bit counter, so streams started from distinct SeedSequence children cannot overlap for at
#: least 2^64 draws (numpy's SFC64 notes); a chunk draws fewer than 2^40.
BIT_GENERATOR = np.random.SFC64

#: Fine steps simulated between two rounds of checks (keeps the working set in cache).
BLOCK_STEPS = 8


# ------------------------------------------------------------------ chunk results
@dataclass(frozen=True)
class ChunkResult:
    """Counters and streaming sums over a set of paths (one chunk, or merged chunks).

    Attributes
    ----------
    paths : int
    collisions : int
        Paths that entered an obstacle or left the workspace at a grid node.
    tube_exits : int
        Paths with ``‖X_t − x_t‖_P > r_P(t)`` at a grid node.
    first_collision_times : ndarray, shape (collisions,)
        First grid time in an obstacle (or outside the workspace) per colliding path, seconds.
    sum_d, sum_d2 : ndarray, shape (M,)
        ``Σ_paths d`` and ``Σ_paths d²`` with ``d = ℓ(X_t) − ℓ(x_t)``.
    cost_sum, cost_sum2 : float
        ``Σ_paths (J − J_fine)`` and its square sum, J the path's cost.
    terminal_sum : ndarray, shape (n,)
        ``Σ_paths (X_T − x_T)``.
    terminal_outer : ndarray, shape (n, n)
        ``Σ_paths (X_T − x_T)(X_T − x_T)ᵀ``.
    sample_paths : ndarray, shape (k, M, n)
        Recorded paths.
    sample_costs : ndarray, shape (k,)
        Their costs J.
    screened : int
        Path-blocks that needed an exact check (a diagnostic of the screening).
    applied_violations : int
        Paths whose applied input left its limits at some grid time.
    collision_bridge, tube_exit_bridge : float
        Estimated number of paths, among those without a collision (tube exit)
        at the grid times, that have one between grid times: the sum over
        those paths of ``1 − Π_steps (1 − p)``, p the bridge crossing estimate
        of a step (summed over the sets for collisions).
    peak_rss_mib : float
        Largest peak resident memory of the processes that simulated the paths, MiB
        (NaN where the platform does not report it).
    """

    paths: int
    collisions: int
    tube_exits: int
    first_collision_times: np.ndarray
    sum_d: np.ndarray
    sum_d2: np.ndarray
    cost_sum: float
    cost_sum2: float
    terminal_sum: np.ndarray
    terminal_outer: np.ndarray
    sample_paths: np.ndarray
    sample_costs: np.ndarray
    screened: int
    applied_violations: int
    collision_bridge: float
    tube_exit_bridge: float
    peak_rss_mib: float


def peak_rss_mib() -> float:
    """Peak resident memory of this process since it started its program, MiB (NaN if unknown).

    Linux: ``VmHWM`` of ``/proc/self/status``, which belongs to the current
    program (``getrusage`` would also count the parent's pages that a spawned
    child shares between fork and exec). Elsewhere: ``getrusage``.
    """
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0  # kB
    except OSError:
        pass
    try:
        import resource
    except ImportError:  # Windows
        return math.nan
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 2**10  # bytes on macOS, KiB elsewhere


def merge(results: list[ChunkResult]) -> ChunkResult:
    """Combine chunk results, in the given order (deterministic sums)."""
    if not results:
        raise ValueError("nothing to merge")
    return ChunkResult(
        paths=sum(r.paths for r in results),
        collisions=sum(r.collisions for r in results),
        tube_exits=sum(r.tube_exits for r in results),
        first_collision_times=np.concatenate([r.first_collision_times for r in results]),
        sum_d=np.sum([r.sum_d for r in results], axis=0),
        sum_d2=np.sum([r.sum_d2 for r in results], axis=0),
        cost_sum=float(sum(r.cost_sum for r in results)),
        cost_sum2=float(sum(r.cost_sum2 for r in results)),
        terminal_sum=np.sum([r.terminal_sum for r in results], axis=0),
        terminal_outer=np.sum([r.terminal_outer for r in results], axis=0),
        sample_paths=np.concatenate([r.sample_paths for r in results]),
        sample_costs=np.concatenate([r.sample_costs for r in results]),
        screened=sum(r.screened for r in results),
        applied_violations=sum(r.applied_violations for r in results),
        collision_bridge=float(sum(r.collision_bridge for r in results)),
        tube_exit_bridge=float(sum(r.tube_exit_bridge for r in results)),
        peak_rss_mib=max(r.peak_rss_mib for r in results),
    )


class _Accumulator:
    """Checks and sums over blocks of fine steps for one chunk of paths."""

    def __init__(self, sim: Simulation, paths: int, sample_columns: np.ndarray) -> None:
        self.sim = sim
        B, n = BLOCK_STEPS, sim.n
        self.G = np.vstack([np.ones(n), sim.lam])  # rows: ‖y‖², Σ λ y²
        if sim.agent_rows is not None:  # and ‖e_a‖²_{P_a} of every agent
            self.G = np.vstack([self.G, sim.agent_rows])
        self.squares = np.empty((B, n, paths))
        self.forms = np.empty((B, self.G.shape[0], paths))
        # ‖y‖² (one joint tube) or every ‖e_a‖²_{P_a} (k, paths) at the node before the block (y = 0 at t = 0)
        self.q_last = np.zeros(paths) if sim.agent_rows is None else np.zeros((sim.agent_rows.shape[0], paths))
        self.sum_d = np.zeros(sim.t.size)
        self.sum_d2 = np.zeros(sim.t.size)
        self.cost = np.zeros(paths)
        self.exited = np.zeros(paths, dtype=bool)
        self.collided = np.zeros(paths, dtype=bool)
        self.first_hit = np.full(paths, np.nan)
        self.applied_bad = np.zeros(paths, dtype=bool)
        self.collision_clear = np.zeros(paths)  # log P(no crossing between grid times | grid values)
        self.tube_clear = np.zeros(paths)
        self.law = sim.law() if sim.applied_mode == APPLIED_LAW else None
        self.columns = np.asarray(sample_columns, dtype=np.intp)
        self.samples = np.empty((self.columns.size, sim.t.size, n))
        self.samples[:, 0, :] = sim.x_fine[0]
        self.screened = 0
        x0 = sim.x_fine[0][None, :, None]
        if self._hits(x0, sim.t[:1])[0, 0]:
            self.collided[:] = True
            self.first_hit[:] = sim.t[0]
        if sim.applied_mode == APPLIED_AFFINE:
            self.applied_bad[:] = bool(np.any((sim.applied_low[0] > 0.0) | (sim.applied_high[0] < 0.0)))
        elif sim.applied_mode == APPLIED_LAW:
            self._check_law(0, x0)

    def _hits(self, X: np.ndarray, times: np.ndarray) -> np.ndarray:
        """In an obstacle (where it is at each time) or outside the workspace, (B, k) for states X (B, n, k)
        at grid times ``times`` (B,)."""
        B, _, k = X.shape
        hit = np.zeros((B, k), dtype=bool)
        at = np.repeat(times, k)
        for o in every_set(self.sim.obstacles, self.sim.workspace):
            z = X[:, list(o.axes), :].transpose(1, 0, 2).reshape(len(o.axes), B * k)
            hit |= (o.distance(z, at) < 0.0).reshape(B, k)
        return hit

    def _check_law(self, first: int, X: np.ndarray, cols: np.ndarray | slice = slice(None)) -> None:
        """Evaluate the applied input at nodes ``first, first+1, …`` of states X (nb, n, k), both sides of a switch."""
        sim, K, N = self.sim, self.sim.substeps, self.sim.u.shape[0]
        lo, hi = sim.applied_lower[:, None], sim.applied_upper[:, None]
        for j in range(X.shape[0]):
            node = first + j
            intervals = {min(node // K, N - 1)} | ({node // K - 1} if node % K == 0 and 0 < node < N * K else set())
            for k in intervals:
                w = self.law(X[j], sim.u[k][:, None], sim.x_ref[k][:, None])
                self.applied_bad[cols] |= np.any((w < lo) | (w > hi), axis=0)

    def block(self, i0: int, nb: int, Y: np.ndarray, lin: np.ndarray, X: np.ndarray | None = None) -> None:
        """Account for nodes ``i0+1 … i0+nb``.

        Parameters
        ----------
        i0 : int
            Node before the block.
        nb : int
            Nodes in the block.
        Y : ndarray, shape (nb + 1, n, paths)
            Deviations in metric coordinates at nodes ``i0 … i0+nb`` (the node
            before the block first: the crossing estimate needs both ends of a step).
        lin : ndarray, shape (nb, paths)
            ``bᵀ y`` at nodes ``i0+1 … i0+nb``.
        X : ndarray, shape (nb + 1, n, paths), optional
            The states at the same nodes, when the sampler has them.
        """
        sim, nodes = self.sim, slice(i0 + 1, i0 + nb + 1)
        S = np.square(Y[1:], out=self.squares[:nb])
        forms = np.matmul(self.G, S, out=self.forms[:nb])
        q, d = forms[:, 0], forms[:, 1]
        if sim.agent_rows is not None:  # per-agent tubes: each agent against its own threshold
            q = forms[:, 2:]  # (nb, k, paths)
            reach = np.maximum(q.max(axis=0), self.q_last, out=self.q_last)
            flagged = np.flatnonzero((reach >= sim.threshold[i0:i0 + nb + 1].min(axis=0)[:, None]).any(axis=0))
        else:
            reach = np.maximum(q.max(axis=0), self.q_last, out=self.q_last)
            flagged = np.flatnonzero(reach >= sim.threshold[i0:i0 + nb + 1].min())
        self.q_last[:] = q[nb - 1]
        if flagged.size:
            self._exact(i0, nb, Y, q, flagged, X)
        if self.law is not None:
            self._check_law(i0 + 1, X[1:] if X is not None else self._states(i0, Y)[1:])
        d += lin  # d = ℓ(X) − ℓ(x) = bᵀy + Σ λ y²
        self.sum_d[nodes] += d.sum(axis=1)
        self.sum_d2[nodes] += np.einsum("bc,bc->b", d, d)
        self.cost += sim.weights[nodes] @ d
        lo, hi = np.searchsorted(sim.boundary, [i0 + 1, i0 + nb + 1])
        for coef, node in zip(sim.boundary_coef[lo:hi], sim.boundary[lo:hi]):
            self.cost += coef @ Y[node - i0]
        if self.columns.size:
            Xs = sim.x_fine[nodes, :, None] + np.matmul(sim.T_inv, Y[1:, :, self.columns])
            self.samples[:, nodes, :] = Xs.transpose(2, 0, 1)

    def _states(self, i0: int, Y: np.ndarray, cols: np.ndarray | slice = slice(None)) -> np.ndarray:
        """States X = x + T⁻¹ y (nb + 1, n, k) at nodes ``i0 …`` of paths ``cols``."""
        return self.sim.x_fine[i0:i0 + Y.shape[0], :, None] + np.matmul(self.sim.T_inv, Y[:, :, cols])

    def _exact(self, i0: int, nb: int, Y: np.ndarray, q: np.ndarray, cols: np.ndarray,
               X: np.ndarray | None) -> None:
        """Exact tube, obstacle and applied-input checks of paths ``cols`` on a block, and the crossing estimate."""
        sim, nodes = self.sim, slice(i0 + 1, i0 + nb + 1)
        self.screened += cols.size
        # q (nb, paths) against r² (nb,), or per agent (nb, k, paths) against (nb, k): any node, any agent.
        self.exited[cols] |= (q[..., cols] > sim.radius2[nodes][..., None]).reshape(-1, cols.size).any(axis=0)
        Xc = X[:, :, cols] if X is not None else self._states(i0, Y, cols)
        hit = self._hits(Xc[1:], sim.t[nodes])
        new = hit.any(axis=0) & ~self.collided[cols]
        if new.any():
            first = np.argmax(hit[:, new], axis=0)
            self.collided[cols[new]] = True
            self.first_hit[cols[new]] = sim.t[i0 + 1 + first]
        if sim.applied_mode == APPLIED_AFFINE:
            dw = np.matmul(sim.applied_gain, Y[1:, :, cols])  # (nb, p, k)
            out = (dw < sim.applied_low[nodes, :, None]) | (dw > sim.applied_high[nodes, :, None])
            self.applied_bad[cols] |= out.any(axis=(0, 1))
        self._bridge(i0, nb, Y[:, :, cols], Xc, cols)

    def _bridge(self, i0: int, nb: int, Y: np.ndarray, X: np.ndarray, cols: np.ndarray) -> None:
        """Add the crossing estimates of the steps ``i0 → i0+1 … → i0+nb`` of paths ``cols``."""
        sim, k = self.sim, cols.size
        n = sim.n

        def ends(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # (n, nb k) each: the two ends of every step
            return (A[:-1].transpose(1, 0, 2).reshape(n, nb * k), A[1:].transpose(1, 0, 2).reshape(n, nb * k))

        # Given the grid values the bridges of different steps are independent (X is Markov): a path
        # misses none with probability Π_steps (1 − p_step); within a step the sets are combined by Boole.
        X0, X1 = ends(X)
        t0, t1 = np.repeat(sim.t[i0:i0 + nb], k), np.repeat(sim.t[i0 + 1:i0 + nb + 1], k)
        p = np.zeros(nb * k)
        for b_set in sim.bridge:
            p += b_set.crossing(X0, X1, sim.h, t0, t1)
        r = np.sqrt(sim.radius2[i0:i0 + nb + 1])
        Y0, Y1 = ends(Y)
        if sim.agent_rows is None:
            pt = tube_crossing(Y0, Y1, np.repeat(r[:-1], k), np.repeat(r[1:], k), sim.tube_noise, sim.h)
        else:  # any agent's tube, combined by Boole within a step like the sets
            pt = np.zeros(nb * k)
            for a, row in enumerate(sim.agent_rows):
                m = np.flatnonzero(row)
                pt += tube_crossing(Y0[m], Y1[m], np.repeat(r[:-1, a], k), np.repeat(r[1:, a], k),
                                    sim.tube_noise[np.ix_(m, m)], sim.h)
        with np.errstate(divide="ignore"):  # p = 1: log 0 = −inf, the path is missed for sure
            self.collision_clear[cols] += np.log1p(-np.minimum(p, 1.0)).reshape(nb, k).sum(axis=0)
            self.tube_clear[cols] += np.log1p(-np.minimum(pt, 1.0)).reshape(nb, k).sum(axis=0)

    def finish(self, y_final: np.ndarray) -> ChunkResult:
        """Add the terminal cost from the final deviations y (n, paths) and summarise."""
        sim = self.sim
        e = sim.T_inv @ y_final
        terminal = sim.cost.terminal_cost(sim.x_fine[-1][:, None] + e)
        cost = self.cost + (terminal - sim.terminal_nominal)
        return ChunkResult(
            paths=cost.size,
            collisions=int(self.collided.sum()),
            tube_exits=int(self.exited.sum()),
            first_collision_times=self.first_hit[self.collided],
            sum_d=self.sum_d,
            sum_d2=self.sum_d2,
            cost_sum=float(cost.sum()),
            cost_sum2=float(cost @ cost),
            terminal_sum=e.sum(axis=1),
            terminal_outer=e @ e.T,
            sample_paths=self.samples,
            sample_costs=cost[self.columns] + sim.cost_fine,
            screened=self.screened,
            applied_violations=int(self.applied_bad.sum()),
            collision_bridge=float(-np.expm1(self.collision_clear[~self.collided]).sum()),
            tube_exit_bridge=float(-np.expm1(self.tube_clear[~self.exited]).sum()),
            peak_rss_mib=peak_rss_mib(),
        )


def _run_exact_ou(sim: Simulation, rng: np.random.Generator, acc: _Accumulator, paths: int) -> np.ndarray:
    """Exact OU steps in metric coordinates; returns the final deviations y (n, paths).

    Buffer row layout per node: ``[bᵀy ; y (n rows) ; ξ (r rows)]``, so one
    matrix product ``[b_{i+1}ᵀ F ; F] @ [y_i ; ξ_i]`` writes ``[bᵀy ; y]`` of
    the next node without temporaries.
    """
    n, r, B = sim.n, sim.noise_dim, BLOCK_STEPS
    buf = np.zeros((B + 1, 1 + n + r, paths))
    step = np.empty((B, 1 + n, n + r))
    step[:, 1:, :] = sim.F
    for i0 in range(0, sim.steps, B):
        nb = min(B, sim.steps - i0)
        step[:nb, 0, :] = sim.b[i0 + 1:i0 + nb + 1] @ sim.F
        for j in range(nb):
            rng.standard_normal(out=buf[j, 1 + n:])
            np.matmul(step[j], buf[j, 1:], out=buf[j + 1, :1 + n])
        acc.block(i0, nb, buf[:nb + 1, 1:1 + n], buf[1:nb + 1, 0])
        buf[0, 1:1 + n] = buf[nb, 1:1 + n]
    return buf[0, 1:1 + n].copy()


def _run_euler(sim: Simulation, rng: np.random.Generator, acc: _Accumulator, paths: int) -> np.ndarray:
    """Euler–Maruyama steps of X; returns the final deviations y (n, paths).

    The normals of a block of steps are drawn in one call and turned into the
    noise increments ``√h g ξ`` by one batched product (the stream is the one
    per-step draws would give); each step then adds the drift.
    """
    n, B, K = sim.n, BLOCK_STEPS, sim.substeps
    f = sim.drift()
    u, r = sim.u[:, :, None], sim.x_ref[:, :, None]
    Tx = sim.x_fine @ sim.T.T  # T x on the fine grid, (M, n)
    X = np.empty((B + 1, n, paths))
    X[0] = sim.x_fine[0][:, None]
    xi = np.empty((B, sim.noise_dim, paths))
    Y = np.zeros((B + 1, n, paths))
    lin = np.empty((B, paths))
    for i0 in range(0, sim.steps, B):
        nb = min(B, sim.steps - i0)
        rng.standard_normal(out=xi[:nb])
        np.matmul(sim.noise_step, xi[:nb], out=X[1:nb + 1])
        for j in range(nb):
            k = (i0 + j) // K
            X[j + 1] += X[j]
            X[j + 1] += sim.h * f(X[j], u[k], r[k])
        nodes = slice(i0 + 1, i0 + nb + 1)
        np.matmul(sim.T, X[1:nb + 1], out=Y[1:nb + 1])
        Y[1:nb + 1] -= Tx[nodes, :, None]
        np.einsum("bn,bnc->bc", sim.b[nodes], Y[1:nb + 1], out=lin[:nb])
        acc.block(i0, nb, Y[:nb + 1], lin[:nb], X[:nb + 1])
        X[0] = X[nb]
        Y[0] = Y[nb]
    return Y[0].copy()


def chunk_generator(seed: np.random.SeedSequence) -> np.random.Generator:
    """The generator of one chunk: :data:`BIT_GENERATOR` seeded by the chunk's ``SeedSequence`` child."""
    return np.random.Generator(BIT_GENERATOR(seed))


def simulate_chunk(sim: Simulation, paths: int, seed: np.random.SeedSequence,
                   sample_columns: np.ndarray | None = None) -> ChunkResult:
    """Simulate ``paths`` independent paths with the generator seeded by ``seed``.

    Parameters
    ----------
    sim : Simulation
    paths : int
        Number of paths (columns), ≥ 1.
    seed : SeedSequence
        Seeds this chunk's generator (:func:`chunk_generator`).
    sample_columns : ndarray of int, shape (k,), optional
        Columns whose full paths are recorded (none by default).
    """
    rng = chunk_generator(seed)
    acc = _Accumulator(sim, paths, np.empty(0, np.intp) if sample_columns is None else sample_columns)
    run = _run_exact_ou if sim.sampler == EXACT_OU else _run_euler
    return acc.finish(run(sim, rng, acc, paths))


# ------------------------------------------------------------------- many chunks
@dataclass(frozen=True)
class ChunkPlan:
    """How the paths are split: chunk sizes, seeds and recorded columns.

    Attributes
    ----------
    sizes : list of int
        Paths per chunk (all ``chunk_size`` but the last).
    seeds : list of SeedSequence
        ``SeedSequence(seed).spawn(len(sizes) + 1)[:-1]``.
    columns : list of ndarray
        Recorded columns per chunk; the recorded paths are a uniform random
        subset of all paths drawn with the last spawned seed.
    """

    sizes: list[int]
    seeds: list[np.random.SeedSequence]
    columns: list[np.ndarray]


def plan_chunks(paths: int, seed: int, chunk_size: int, samples: int) -> ChunkPlan:
    """Split ``paths`` into fixed-size chunks with independent seeds."""
    if paths < 1 or chunk_size < 1:
        raise ValueError("need paths >= 1 and chunk_size >= 1")
    count = -(-paths // chunk_size)
    sizes = [chunk_size] * (count - 1) + [paths - chunk_size * (count - 1)]
    children = np.random.SeedSequence(seed).spawn(count + 1)
    picked = np.sort(np.random.default_rng(children[-1]).choice(paths, size=min(samples, paths), replace=False))
    starts = np.arange(count) * chunk_size
    columns = [picked[(picked >= s) & (picked < s + size)] - s for s, size in zip(starts, sizes)]
    return ChunkPlan(sizes, children[:-1], columns)
