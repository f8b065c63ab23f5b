"""Small semidefinite programs stated directly in Clarabel's conic form.

Clarabel solves ``min qᵀx  s.t.  A x + s = b,  s ∈ K`` with ``K`` a product of
zero cones (equalities), nonnegative orthants (inequalities) and positive
semidefinite cones in triangular form. This module lets the project's LMIs be
written as they read on paper, with matrix expressions affine in the decision
variables, and builds ``(q, A, b, K)`` itself. It replaces a modelling layer
whose import alone took longer than every SDP of a solve together.

Conventions
-----------
An expression is a real matrix ``M(x) = M₀ + Σ_v x_v M_v`` (:class:`Affine`),
2-D always (a scalar is 1×1). A constraint ``M(x) ∈ K`` becomes the slack
``s = M(x)``, i.e. ``b = M₀`` and ``A = −[M_v]``. Clarabel's ``PSDTriangleConeT(n)``
holds the *scaled upper triangle stacked by columns* of a symmetric matrix:
entries ``(0,0), (0,1), (1,1), (0,2), (1,2), (2,2), …`` with the off-diagonal
ones multiplied by ``√2`` (so that ``⟨svec X, svec Y⟩ = tr(XY)``); see
:func:`svec` and the test that solves a problem with a known answer in it.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Real

import clarabel
import numpy as np
from scipy import sparse

#: Statuses whose point is returned. Inaccurate solutions are accepted: every caller
#: recomputes what it certifies (the rate, the scales) exactly from the returned matrices.
_ACCEPTED = ("Solved", "AlmostSolved")


class Affine:
    """A matrix affine in the decision variables: ``M₀ + Σ_v x_v M_v``.

    Parameters
    ----------
    const : ndarray, shape (r, c)
        ``M₀``.
    coef : ndarray, shape (k, r, c)
        ``M_v`` for the first ``k`` variables of the program (later ones have
        zero coefficients).

    Notes
    -----
    Supports ``+``, ``-`` (with expressions and constant arrays of the same
    shape), multiplication by a real number, a 1×1 expression times a constant
    matrix, ``@`` with constant matrices on either side, ``.T`` and slicing.
    numpy arrays defer to these operators (``__array_ufunc__ = None``), so
    ``A @ X`` and ``X @ A`` both work with ``A`` an ndarray.
    """

    __array_ufunc__ = None

    def __init__(self, const: np.ndarray, coef: np.ndarray):
        const = np.asarray(const, dtype=float)
        if const.ndim != 2 or coef.ndim != 3 or coef.shape[1:] != const.shape:
            raise ValueError(f"an expression is a matrix with one coefficient matrix per variable; "
                             f"got constant {const.shape} and coefficients {coef.shape}")
        self.const = const
        self.coef = coef

    @staticmethod
    def constant(M: np.ndarray | float) -> "Affine":
        """A constant expression (a number becomes 1×1)."""
        M = np.atleast_2d(np.asarray(M, dtype=float))
        return Affine(M, np.zeros((0, *M.shape)))

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, columns)``."""
        return self.const.shape

    @property
    def T(self) -> "Affine":
        """The transpose."""
        return Affine(self.const.T, np.swapaxes(self.coef, 1, 2))

    def __getitem__(self, key) -> "Affine":
        const = self.const[key]
        if const.ndim != 2:
            raise IndexError("index an expression with slices that keep it a matrix, e.g. Y[i:i+1, :]")
        rest = key if isinstance(key, tuple) else (key,)
        return Affine(const, self.coef[(slice(None), *rest)])

    def _combine(self, other: "Affine | np.ndarray | float", sign: float) -> "Affine":
        other = other if isinstance(other, Affine) else Affine.constant(other)
        if other.shape != self.shape:
            raise ValueError(f"shapes {self.shape} and {other.shape} do not match")
        a, b = _padded(self.coef, other.coef)
        return Affine(self.const + sign * other.const, a + sign * b)

    def __add__(self, other):
        return self._combine(other, 1.0)

    __radd__ = __add__

    def __sub__(self, other):
        return self._combine(other, -1.0)

    def __rsub__(self, other):
        return (-self)._combine(other, 1.0)

    def __neg__(self) -> "Affine":
        return Affine(-self.const, -self.coef)

    def __mul__(self, other) -> "Affine":
        if isinstance(other, Real):
            return Affine(float(other) * self.const, float(other) * self.coef)
        M = np.asarray(other, dtype=float)
        if self.shape == (1, 1) and M.ndim == 2:
            return Affine(self.const[0, 0] * M, self.coef[:, 0, 0][:, None, None] * M)
        raise TypeError("an expression multiplies a real number, or a 1x1 expression a constant matrix")

    __rmul__ = __mul__

    def __matmul__(self, other) -> "Affine":
        if isinstance(other, Affine):
            if not np.any(other.coef):
                return self @ other.const
            if not np.any(self.coef):
                return self.const @ other
            raise TypeError("the product of two expressions in the variables is not affine")
        M = np.asarray(other, dtype=float)
        return Affine(self.const @ M, self.coef @ M)

    def __rmatmul__(self, other) -> "Affine":
        M = np.asarray(other, dtype=float)
        return Affine(M @ self.const, M @ self.coef)


def _padded(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coefficient stacks (k, r, c) brought to the same number of variables."""
    k = max(a.shape[0], b.shape[0])
    return _pad(a, k), _pad(b, k)


def _pad(coef: np.ndarray, k: int) -> np.ndarray:
    if coef.shape[0] == k:
        return coef
    return np.concatenate([coef, np.zeros((k - coef.shape[0], *coef.shape[1:]))])


def bmat(blocks: list[list["Affine | np.ndarray"]]) -> Affine:
    """Block matrix of expressions and constant arrays (every block given, as in ``np.block``)."""
    rows = [[b if isinstance(b, Affine) else Affine.constant(b) for b in row] for row in blocks]
    k = max(b.coef.shape[0] for row in rows for b in row)
    const = np.block([[b.const for b in row] for row in rows])
    coef = np.block([[_pad(b.coef, k) for b in row] for row in rows]) if k else np.zeros((0, *const.shape))
    return Affine(const, coef)


def trace(M: Affine) -> Affine:
    """``tr M`` of a square expression, 1×1."""
    return Affine(np.trace(M.const).reshape(1, 1), np.trace(M.coef, axis1=1, axis2=2).reshape(-1, 1, 1))


def svec_indices(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row and column indices and weights of Clarabel's triangle order for an n×n matrix.

    Returns
    -------
    (rows, cols, weights) : ndarrays, shape (n(n+1)/2,)
        Upper triangle stacked by columns: ``(0,0), (0,1), (1,1), (0,2), …``;
        weight 1 on the diagonal and ``√2`` off it.
    """
    # numpy's lower-triangle order (r ≥ c, by rows) read as (column, row) is the upper triangle by columns.
    cols, rows = np.tril_indices(n)
    weights = np.where(rows == cols, 1.0, np.sqrt(2.0))
    return rows, cols, weights


def svec(X: np.ndarray) -> np.ndarray:
    """Scaled upper triangle of a symmetric (n, n) matrix in Clarabel's order, shape (n(n+1)/2,)."""
    i, j, w = svec_indices(X.shape[0])
    return w * X[i, j]


@dataclass(frozen=True)
class Solution:
    """What Clarabel returned.

    Attributes
    ----------
    status : str
        Clarabel's status (``'Solved'``, ``'AlmostSolved'``, ``'PrimalInfeasible'``, …).
    x : ndarray, shape (N,)
        The decision variables (meaningful only when :attr:`ok`).
    objective : float
        ``qᵀx`` plus the objective's constant.
    """

    status: str
    x: np.ndarray
    objective: float

    @property
    def ok(self) -> bool:
        """True for a solved (or almost solved) problem."""
        return self.status in _ACCEPTED

    def value(self, expr: Affine) -> np.ndarray:
        """The value (r, c) of an expression at the solution."""
        coef = expr.coef
        return expr.const + np.tensordot(self.x[: coef.shape[0]], coef, axes=1)


class ConicProgram:
    """A linear objective under equalities, elementwise inequalities and LMIs.

    Examples
    --------
    The smallest ``c``-feasible metric's trace (``AᵀP + PA ⪯ 2cP, P ⪰ I``):

    >>> prog = ConicProgram()
    >>> P = prog.symmetric(2)
    >>> A = np.array([[0.0, 1.0], [-10.0, -5.0]])
    >>> prog.psd(P - np.eye(2))
    >>> prog.psd(2 * -2.0 * P - A.T @ P - P @ A)
    >>> sol = prog.minimize(trace(P))
    >>> sol.status
    'Solved'
    """

    def __init__(self) -> None:
        self.size = 0
        self._zero: list[Affine] = []
        self._nonneg: list[Affine] = []
        self._psd: list[Affine] = []

    def variable(self, rows: int = 1, cols: int = 1) -> Affine:
        """A matrix (rows, cols) of free variables (a scalar by default)."""
        k = rows * cols
        coef = np.zeros((self.size + k, rows, cols))
        coef[self.size + np.arange(k), np.repeat(np.arange(rows), cols), np.tile(np.arange(cols), rows)] = 1.0
        self.size += k
        return Affine(np.zeros((rows, cols)), coef)

    def symmetric(self, n: int) -> Affine:
        """A symmetric (n, n) matrix of variables, one per upper-triangular entry."""
        i, j = np.triu_indices(n)
        k = i.size
        coef = np.zeros((self.size + k, n, n))
        v = self.size + np.arange(k)
        coef[v, i, j] = 1.0
        coef[v, j, i] = 1.0
        self.size += k
        return Affine(np.zeros((n, n)), coef)

    def equal(self, lhs: Affine, rhs: Affine | np.ndarray | float = 0.0) -> None:
        """``lhs = rhs`` elementwise."""
        self._zero.append(lhs - _like(rhs, lhs))

    def at_least(self, lhs: Affine, rhs: Affine | np.ndarray | float = 0.0) -> None:
        """``lhs ≥ rhs`` elementwise."""
        self._nonneg.append(lhs - _like(rhs, lhs))

    def psd(self, M: Affine) -> None:
        """``M ⪰ 0`` for a symmetric expression (checked to 1e-9 relative, then symmetrised)."""
        if M.shape[0] != M.shape[1]:
            raise ValueError(f"an LMI needs a square expression, got {M.shape}")
        scale = max(1.0, float(np.abs(M.const).max(initial=0.0)), float(np.abs(M.coef).max(initial=0.0)))
        asym = max(float(np.abs(M.const - M.const.T).max(initial=0.0)),
                   float(np.abs(M.coef - np.swapaxes(M.coef, 1, 2)).max(initial=0.0)))
        if asym > 1e-9 * scale:
            raise ValueError(f"an LMI needs a symmetric expression (asymmetry {asym:.3g})")
        self._psd.append(0.5 * (M + M.T))

    def minimize(self, objective: Affine, settings: dict | None = None) -> Solution:
        """Solve with Clarabel.

        Parameters
        ----------
        objective : Affine, shape (1, 1)
        settings : dict, optional
            Clarabel settings by name (``verbose`` is off by default).
        """
        if objective.shape != (1, 1):
            raise ValueError(f"the objective must be a scalar expression, got {objective.shape}")
        N = self.size
        rows_A, rows_b, cones = [], [], []
        for group, cone in ((self._zero, clarabel.ZeroConeT), (self._nonneg, clarabel.NonnegativeConeT)):
            if group:
                G = np.concatenate([_pad(e.coef, N).reshape(N, -1).T for e in group])
                rows_A.append(-G)
                rows_b.append(np.concatenate([e.const.ravel() for e in group]))
                cones.append(cone(G.shape[0]))
        for M in self._psd:
            i, j, w = svec_indices(M.shape[0])
            rows_A.append(-(w[:, None] * _pad(M.coef, N)[:, i, j].T))
            rows_b.append(w * M.const[i, j])
            cones.append(clarabel.PSDTriangleConeT(M.shape[0]))
        if not cones:
            raise ValueError("a program needs at least one constraint")
        A = sparse.csc_matrix(np.vstack(rows_A))
        b = np.concatenate(rows_b)
        q = _pad(objective.coef, N)[:, 0, 0]
        options = clarabel.DefaultSettings()
        options.verbose = False
        for key, value in (settings or {}).items():
            setattr(options, key, value)
        solver = clarabel.DefaultSolver(sparse.csc_matrix((N, N)), q, A, b, cones, options)
        result = solver.solve()
        x = np.asarray(result.x, dtype=float)
        return Solution(str(result.status), x, float(q @ x + objective.const[0, 0]))


def _like(value: Affine | np.ndarray | float, shape_of: Affine) -> Affine:
    """A right-hand side as an expression of ``shape_of``'s shape (a number is broadcast)."""
    if isinstance(value, Affine):
        return value
    return Affine.constant(np.broadcast_to(np.asarray(value, dtype=float), shape_of.shape))
