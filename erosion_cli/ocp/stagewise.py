"""An optimal-control NLP assembled from one stage function, with derivatives computed per stage.

A multiple-shooting NLP repeats the same stage N times. Differentiating the
whole problem symbolically (CasADi's default) costs seconds for a few
thousand stages; differentiating the stage once and mapping its derivative
functions costs milliseconds, and the mapped evaluation is as fast as the
flattened one. This module does the bookkeeping: it places every stage's
Jacobian and Hessian nonzeros in the NLP's sparse matrices (summing where
two stages share a variable) and hands IPOPT the assembled ``grad_f``,
``jac_g`` and ``hess_lag`` functions.

Layout. The variable vector is ``[v_0; v_1; …; v_{N−1}; v_N]`` with stage
blocks of ``ns`` entries and a last block of ``nl``. Stage k reads its own
block and the first ``nlink`` entries of the next one (the states), so its
local vector is ``w_k = [v_k; v_{k+1}[:nlink]]``. The constraints are
``[G_0; first(v_0[:nlink]); G_1; …; G_{N−1}; G_last]`` and the objective
``Σ q_k + q_last``.

Node families. Constraints that hold at some nodes only (the pairwise separations
a screening keeps, :mod:`erosion_cli.ocp.screening`) are not part of the stage: each
family is one SX function ``g(w, d)`` mapped over its items, an item reading its
own entries of the variable vector (an index list) and its own data column. Their
rows follow ``G_last``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class StagewiseNlp:
    """The assembled NLP.

    Attributes
    ----------
    x, p : MX
        Variables and parameters.
    f, g : MX
        Objective and constraints.
    grad_f, jac_g, hess_lag : casadi.Function
        With the signatures IPOPT's interface expects: ``(x, p) -> (f, grad_f)``,
        ``(x, p) -> (g, jac_g)``, ``(x, p, lam_f, lam_g) -> triu(hess)``.
    """

    x: ca.MX
    p: ca.MX
    f: ca.MX
    g: ca.MX
    grad_f: ca.Function
    jac_g: ca.Function
    hess_lag: ca.Function


def _nonzeros(M: ca.SX) -> ca.SX:
    """The structural nonzeros of M as a column, in CCS order."""
    return ca.vertcat(*[M.nz[i] for i in range(M.nnz())]) if M.nnz() else ca.SX.zeros(0, 1)


def _pattern(sp: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of every nonzero of a sparsity pattern, in CCS order."""
    rows, cols = sp.get_triplet()
    return np.asarray(rows, int), np.asarray(cols, int)


def _ccs(nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray) -> ca.Sparsity:
    """The pattern of nonzeros at (rows, cols), given sorted by column then row and without repeats."""
    colind = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=ncol))])
    return ca.Sparsity(nrow, ncol, colind.tolist(), np.asarray(rows).tolist())


def _derivatives(fn: ca.Function) -> tuple[ca.Function, ca.Function, ca.Function, ca.Sparsity, ca.Sparsity,
                                           ca.Sparsity]:
    """Jacobian, gradient and Lagrangian-Hessian functions of ``fn(w, d) -> (g, q)`` in w, with their patterns."""
    w = ca.SX.sym("w", fn.size1_in(0))
    d = ca.SX.sym("d", fn.size1_in(1))
    g, q = fn(w, d)
    lam = ca.SX.sym("lam", g.shape[0])
    lf = ca.SX.sym("lf")
    J = ca.jacobian(g, w)
    grad = ca.gradient(q, w)
    H = ca.triu(ca.hessian(lf * q + ca.dot(lam, g), w)[0])
    return (ca.Function("stage_jacobian", [w, d], [_nonzeros(J)]), ca.Function("stage_gradient", [w, d], [_nonzeros(grad)]),
            ca.Function("stage_hessian", [w, d, lf, lam], [_nonzeros(H)]), J.sparsity(), grad.sparsity(), H.sparsity())


@dataclass(frozen=True)
class NodeFamily:
    """Rows of one kind at chosen places: ``fn(w, d) -> g`` (SX, m rows) for every item.

    Attributes
    ----------
    fn : casadi.Function
        ``(w (q,), d (r,)) -> g (m,)``, no objective.
    index : ndarray of int, shape (P, q)
        Global variable indices of each item's w, distinct within an item.
    data : MX, shape (r, P)
        Each item's data, an expression of the parameters.
    lower, upper : ndarray, shape (m,)
        Bounds of one item's rows.
    """

    fn: ca.Function
    index: np.ndarray
    data: ca.MX
    lower: np.ndarray
    upper: np.ndarray

    @property
    def items(self) -> int:
        """Number of items P."""
        return self.index.shape[0]

    @property
    def rows(self) -> int:
        """Rows of all its items, P · m."""
        return self.items * self.fn.size1_out(0)


def family_derivatives(fn: ca.Function) -> tuple[ca.Function, ca.Function, ca.Sparsity, ca.Sparsity]:
    """Jacobian and full (both triangles) Hessian functions of a family's ``fn(w, d) -> g``, with patterns.

    The Hessian is ``(w, d, lam) -> nonzeros of ∇²(lamᵀ g)``; both triangles, since an item's
    entries may map to global indices in any order.
    """
    w = ca.SX.sym("w", fn.size1_in(0))
    d = ca.SX.sym("d", fn.size1_in(1))
    g = fn(w, d)
    lam = ca.SX.sym("lam", g.shape[0])
    J = ca.jacobian(g, w)
    H = ca.hessian(ca.dot(lam, g), w)[0]
    return (ca.Function("family_jacobian", [w, d], [_nonzeros(J)]),
            ca.Function("family_hessian", [w, d, lam], [_nonzeros(H)]), J.sparsity(), H.sparsity())


@dataclass(frozen=True)
class _Layout:
    """Where each stage's entries sit in the NLP: N stage blocks of ns variables and a last block of nl.

    Constraint rows: the first stage's m rows, the first node's mf rows, the other stages' rows,
    the last block's ml rows. A stage function sees its own block followed by the first ``nlink``
    entries of the next block.
    """

    N: int
    ns: int
    nl: int
    m: int
    mf: int
    ml: int

    @property
    def nv(self) -> int:
        return self.ns * self.N + self.nl

    @property
    def ng(self) -> int:
        return self.m * self.N + self.mf + self.ml

    def variable(self, k: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Global index of entry j of stage k's input (its block, then the next block's leading entries)."""
        return np.where(j < self.ns, k * self.ns + j, (k + 1) * self.ns + (j - self.ns))

    def stage_entries(self, local: np.ndarray) -> np.ndarray:
        """Global indices of the local indices ``local`` for every stage, stage by stage (N·len,)."""
        ks = np.arange(self.N)
        return self.variable(ks[None, :], local[:, None]).T.ravel()

    def jacobian_pattern(self, stage: ca.Sparsity, first: ca.Sparsity, last: ca.Sparsity,
                         families: list[tuple[np.ndarray, np.ndarray]] = (), extra_rows: int = 0):
        """The constraint Jacobian's CCS pattern and the order that sorts the stacked nonzeros into it.

        Every nonzero has its own place (stages share variables but not rows). ``families`` gives the
        global (rows, cols) of the node families' nonzeros, in their stacked order, below the
        ``ng`` rows; ``extra_rows`` is their number of rows.
        """
        ks = np.arange(self.N)
        rJ, cJ = _pattern(stage)
        rF, cF = _pattern(first)
        rL, cL = _pattern(last)
        stage_rows = (ks[None, :] * self.m + rJ[:, None] + np.where(ks[None, :] >= 1, self.mf, 0)).T.ravel()
        rows = np.concatenate([stage_rows, self.m + rF, self.m * self.N + self.mf + rL] + [r for r, _ in families])
        cols = np.concatenate([self.stage_entries(cJ), cF, self.ns * self.N + cL] + [c for _, c in families])
        order = np.lexsort((rows, cols))
        return _ccs(self.ng + extra_rows, self.nv, rows[order], cols[order]), order

    def gradient_sum(self, stage: ca.Sparsity, last: ca.Sparsity) -> ca.DM:
        """The matrix that adds the stacked stage gradients into the objective's gradient (nv, ·).

        Stages share their linked entries, so their contributions add up.
        """
        cGs, _ = _pattern(stage)
        cGl, _ = _pattern(last)
        targets = np.concatenate([self.stage_entries(cGs), self.ns * self.N + cGl])
        return ca.DM(_ccs(self.nv, targets.size, targets, np.arange(targets.size)), np.ones(targets.size))

    def hessian_sum(self, stage: ca.Sparsity, last: ca.Sparsity,
                    families: list[tuple[np.ndarray, np.ndarray]] = ()) -> tuple[ca.Sparsity, ca.DM]:
        """The upper triangle's CCS pattern of the Lagrangian's Hessian and the matrix summing the stacked
        stage Hessians into its nonzeros (where stages overlap); ``families`` gives the global
        (rows, cols), row ≤ col, of the node families' kept nonzeros, in their stacked order."""
        rH, cH = _pattern(stage)
        rHl, cHl = _pattern(last)
        rows = np.concatenate([self.stage_entries(rH), self.ns * self.N + rHl] + [r for r, _ in families])
        cols = np.concatenate([self.stage_entries(cH), self.ns * self.N + cHl] + [c for _, c in families])
        keys = cols.astype(np.int64) * self.nv + rows
        unique, position = np.unique(keys, return_inverse=True)  # sorted by (col, row): CCS order
        pattern = _ccs(self.nv, self.nv, unique % self.nv, unique // self.nv)
        return pattern, ca.DM(_ccs(unique.size, keys.size, position, np.arange(keys.size)), np.ones(keys.size))


def _cached(cache: dict, fn: ca.Function, make):
    """``make(fn)``, computed once per function name in ``cache``."""
    if fn.name() not in cache:
        cache[fn.name()] = make(fn)
    return cache[fn.name()]


class _FamilyTerms:
    """The node families' rows, Jacobian and Hessian nonzeros, and their global patterns.

    Parameters
    ----------
    families : list of NodeFamily
        Families with at least one item, in the order of their rows.
    V : MX
        The NLP variables.
    first_row : int
        Index of the families' first row (the stages' row count ``ng``).
    cache : dict
        Derivative functions by function name (:func:`_cached`).
    """

    def __init__(self, families: list[NodeFamily], V: ca.MX, first_row: int, cache: dict) -> None:
        self.families, self.cache = families, cache
        # Each item's w (q, P), gathered from V by its index list.
        self.w = [ca.reshape(V[fam.index.ravel().tolist()], fam.index.shape[1], fam.items) for fam in families]
        self.g = [ca.vec(fam.fn.map(fam.items)(w, fam.data)) for fam, w in zip(families, self.w)]
        self.jacobian_pattern, self.jacobian_values, self.hessian_pattern, self.keep = [], [], [], []
        self.starts, start = [], first_row
        for fam, w in zip(families, self.w):
            jac_x, _, spJx, spHx = _cached(cache, fam.fn, family_derivatives)
            m, items = fam.fn.size1_out(0), np.arange(fam.items)
            r, c = _pattern(spJx)
            self.jacobian_pattern.append(((start + items[:, None] * m + r[None, :]).ravel(), fam.index[:, c].ravel()))
            self.jacobian_values.append(ca.vec(jac_x.map(fam.items)(w, fam.data)))
            r, c = _pattern(spHx)
            gr, gc = fam.index[:, r].ravel(), fam.index[:, c].ravel()
            keep = np.flatnonzero(gr <= gc)  # the upper triangle in the global order
            self.hessian_pattern.append((gr[keep], gc[keep]))
            self.keep.append(keep)
            self.starts.append(start)
            start += fam.rows
        self.rows = start - first_row

    def hessian_values(self, lam_g: ca.MX) -> list[ca.MX]:
        """Each family's kept Hessian nonzeros of ``Σ λ g``, in the order of :attr:`hessian_pattern`."""
        out = []
        for fam, w, keep, start in zip(self.families, self.w, self.keep, self.starts):
            _, hess_x, _, _ = _cached(self.cache, fam.fn, family_derivatives)
            lam_items = ca.reshape(lam_g[start:start + fam.rows], fam.fn.size1_out(0), fam.items)
            out.append(ca.vec(hess_x.map(fam.items)(w, fam.data, lam_items))[keep.tolist()])
        return out


def assemble(stage: ca.Function, first: ca.Function, last: ca.Function, N: int, nlink: int,
             stage_data: ca.MX, last_data: ca.MX, p: ca.MX, ns: int, nl: int,
             families: tuple[NodeFamily, ...] = (), cache: dict | None = None) -> StagewiseNlp:
    """Assemble the NLP of N identical stages, a first-node function, a last stage and node families.

    Parameters
    ----------
    stage : Function
        SX ``(w (ns + nlink), d) -> (G (m), q (1))``.
    first : Function
        SX ``(v_0[:nlink], d0) -> G_first`` (the initial-condition rows; ``d0`` empty).
    last : Function
        SX ``(v_N (nl), d_last) -> (G_last, q_last)``.
    N : int
        Number of stages (≥ 1).
    nlink : int
        Leading entries of a block that the previous stage reads.
    stage_data : MX, shape (size1_in(stage, 1), N)
        Each stage's data (columns), an expression of the parameters p.
    last_data : MX
        The last stage's data.
    p : MX
        The parameters (a symbol).
    ns, nl : int
        Sizes of the stage and last blocks.
    families : tuple of NodeFamily
        Rows at chosen places, after ``G_last`` in this order.
    cache : dict, optional
        Derivative functions by function name, filled here and reused (a re-assembly with
        other families differentiates nothing again).
    """
    cache = {} if cache is None else cache
    V = ca.MX.sym("V", ns * N + nl)
    stages = ca.reshape(V[:ns * N], ns, N)
    tail = V[ns * N:]
    nxt = ca.horzcat(stages[:nlink, 1:], tail[:nlink]) if N > 1 else tail[:nlink]
    W = ca.vertcat(stages, nxt)
    G, Q = stage.map(N)(W, stage_data)
    g_first = first(V[:nlink], ca.MX.zeros(first.size1_in(1), 1))
    g_last, q_last = last(tail, last_data)
    layout = _Layout(N, ns, nl, stage.size1_out(0), first.size1_out(0), last.size1_out(0))
    fam = _FamilyTerms([fam for fam in families if fam.items], V, layout.ng, cache)
    g = ca.vertcat(ca.vec(G[:, 0]), g_first, ca.vec(G[:, 1:]), g_last, *fam.g)
    f = ca.sum2(Q) + q_last
    jac_s, grad_s, hess_s, spJ, spG, spH = _cached(cache, stage, _derivatives)
    jac_l, grad_l, hess_l, spJl, spGl, spHl = _cached(cache, last, _derivatives)
    w0 = ca.SX.sym("w0", nlink)
    Jf = ca.jacobian(first(w0, ca.SX.zeros(first.size1_in(1), 1)), w0)
    jac_f = ca.Function("jac_first", [w0], [_nonzeros(Jf)])

    jac_sp, order = layout.jacobian_pattern(spJ, Jf.sparsity(), spJl, fam.jacobian_pattern, fam.rows)
    Jvals = ca.vertcat(ca.vec(jac_s.map(N)(W, stage_data)), jac_f(V[:nlink]), jac_l(tail, last_data),
                       *fam.jacobian_values)
    J = ca.sparsity_cast(Jvals[order.tolist()], jac_sp)
    grad = ca.mtimes(layout.gradient_sum(spG, spGl),
                     ca.vertcat(ca.vec(grad_s.map(N)(W, stage_data)), grad_l(tail, last_data)))
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", layout.ng + fam.rows)
    m, mf = layout.m, layout.mf
    lam_stages = ca.horzcat(lam_g[:m], ca.reshape(lam_g[m + mf:m + mf + m * (N - 1)], m, N - 1)) if N > 1 \
        else lam_g[:m]
    hess_sp, S_hess = layout.hessian_sum(spH, spHl, fam.hessian_pattern)
    Hvals = ca.vertcat(ca.vec(hess_s.map(N)(W, stage_data, ca.repmat(lam_f, 1, N), lam_stages)),
                       hess_l(tail, last_data, lam_f, lam_g[m * N + mf:layout.ng]), *fam.hessian_values(lam_g))
    H = ca.sparsity_cast(ca.mtimes(S_hess, Hvals), hess_sp)
    return StagewiseNlp(
        V, p, f, g,
        ca.Function("grad_f", [V, p], [f, grad], ["x", "p"], ["f", "grad_f_x"]),
        ca.Function("jac_g", [V, p], [g, J], ["x", "p"], ["g", "jac_g_x"]),
        ca.Function("hess_lag", [V, p, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    )
