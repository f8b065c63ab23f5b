"""``μ_P`` of a closed loop's Jacobian: at points (estimates) and over boxes (bounds) (docs/theory.md §4.1, §4.3).

With ``J = ∂f/∂x (x, u, x_ref)`` and ``μ_P(J) = λmax(sym(Θ J Θ⁻¹))``, ``P = ΘᵀΘ``,
:class:`MetricMeasure` evaluates ``μ_P`` at points ``z = (x, u, e)`` (for sampling
and local ascent) and bounds it over boxes (rigorously): interval arithmetic
(:mod:`erosion_cli.tube.interval`) encloses the entries of ``M = sym(Θ J Θ⁻¹)``
over a box, intersected with the mean-value form ``M(z_c) + ∂M/∂z(B)·(B − z_c)``
when M is continuous; λmax over the interval matrix is bounded by Weyl's
inequality ``λmax(M_c) + λmax(R)`` (``M_c`` centre, ``R`` radius) and, where
that is not enough, by its exact maximum over the matrix box, attained at one
of its vertices (λmax is convex) (:func:`interval_lambda_max`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.linalg import solve_triangular
from scipy.optimize import minimize

from .interval import IntervalFunction
from ..model.models import ClosedLoop
from .region import Region
from .rewrite import rewritten_jacobian, switch_parameters

#: Least allowance (1/s) added to a certified bound for the floating-point steps outside the interval
#: arithmetic (the inverse of the metric's factor, the stored metric); 10 times their estimate when
#: that is larger (:meth:`MetricMeasure.rounding_allowance`). For the scenarios the estimate is ~1e-15.
ROUNDING = 1e-9

#: Largest number of free entries of the interval matrix for which its vertices are enumerated.
MAX_VERTEX_ENTRIES = 10

#: Largest number of open switches of one box enumerated at their two values (:func:`switch_parameters`).
MAX_SWITCH_VERTICES = 5

_EPS = float(np.finfo(float).eps)


def _triangle(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n)


def _symmetric(entries: np.ndarray, n: int) -> np.ndarray:
    """Symmetric matrices (k, n, n) from their upper-triangle entries (k, n(n+1)/2)."""
    i, j = _triangle(n)
    M = np.zeros((entries.shape[0], n, n))
    M[:, i, j] = entries
    M[:, j, i] = entries
    return M


def top_eigenvalue(M: np.ndarray) -> np.ndarray:
    """λmax of symmetric matrices (..., n, n), (...)."""
    return np.linalg.eigvalsh(M)[..., -1]


def interval_lambda_max(lo: np.ndarray, hi: np.ndarray, n: int, above: float = -np.inf) -> np.ndarray:
    """Upper bound of λmax over symmetric matrices with upper-triangle entries in ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : ndarray, shape (k, n(n+1)/2)
        Entry bounds, row-major over the upper triangle.
    above : float
        The vertices are enumerated only for boxes whose Weyl bound exceeds it.

    Returns
    -------
    ndarray, shape (k,)
        λmax is non-decreasing in every diagonal entry (adding ``t e_i e_iᵀ ⪰ 0``),
        so the diagonal is taken at its upper bound. Then the smaller of Weyl's
        ``λmax(M_c) + λmax(R)`` (``M_c`` with the diagonal's upper bounds and the
        off-diagonal centres, ``R`` the off-diagonal radii; valid because
        ``|M − M_c| ≤ R`` off the diagonal gives ``λmax(M − M_c) ≤ ρ(R) = λmax(R)``)
        and, for at most :data:`MAX_VERTEX_ENTRIES` off-diagonal entries, the
        largest λmax over the vertices of the off-diagonal box, which is its
        maximum (λmax is convex). Each is raised by ``16 n ε (‖M_c‖_F + ‖R‖_F)``
        for the eigenvalue solver's backward error; ``inf`` where an entry is unbounded.
    """
    k = lo.shape[0]
    out = np.full(k, np.inf)
    finite = np.all(np.isfinite(lo) & np.isfinite(hi), axis=1)
    if not finite.any():
        return out
    lo, hi = lo[finite], hi[finite]
    i, j = _triangle(n)
    off = i != j
    mid = np.where(off, 0.5 * lo + 0.5 * hi, hi)
    rad = np.where(off, np.nextafter(np.maximum(hi - mid, mid - lo), np.inf), 0.0)
    Mc, R = _symmetric(mid, n), _symmetric(rad, n)
    slack = 16 * n * _EPS * (np.linalg.norm(Mc, axis=(1, 2)) + np.linalg.norm(R, axis=(1, 2)))
    bound = top_eigenvalue(Mc) + top_eigenvalue(R) + slack
    free = int(off.sum())
    todo = np.flatnonzero(bound > above)
    if 0 < free <= MAX_VERTEX_ENTRIES and todo.size:
        signs = np.zeros((1 << free, mid.shape[1]))
        signs[:, off] = np.array(np.meshgrid(*[[-1.0, 1.0]] * free, indexing="ij")).reshape(free, -1).T
        vertices = mid[todo, None, :] + signs[None] * rad[todo, None, :]  # (m, 2^free, q)
        top = top_eigenvalue(_symmetric(vertices.reshape(-1, mid.shape[1]), n)).reshape(todo.size, -1).max(axis=1)
        bound[todo] = np.minimum(bound[todo], top + slack[todo])
    out[finite] = bound
    return out


def metric_factor(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The factor ``Θ`` of ``P = ΘᵀΘ``, its computed inverse ``W ≈ Θ⁻¹`` and the error of μ_P they carry.

    ``μ_P(J) = λmax(sym(Θ J Θ⁻¹))`` is evaluated as ``λmax(sym(Θ J W))``: with
    ``ρ ≥ ‖I − ΘW‖`` the two differ by at most ``‖Θ‖‖W‖‖J‖ρ/(1 − ρ)``; and the
    stored P differs from ``ΘᵀΘ`` by a relative ``n·ε``, which moves μ by at most
    ``n·ε·cond(P)·‖J‖``. Used by :meth:`MetricMeasure.rounding_allowance` and by the
    LMI rate (:func:`erosion_cli.tube.contraction.lmi_bound`).

    Parameters
    ----------
    P : ndarray, shape (n, n)
        Symmetric positive definite metric.

    Returns
    -------
    theta : ndarray, shape (n, n)
        Upper triangular (the transposed Cholesky factor).
    inverse : ndarray, shape (n, n)
        ``W``, by triangular solve.
    relative : float
        The sum of both errors per unit ``‖J‖`` (1/s per 1/s): a bound of ``|μ_P(J) − λmax(sym(Θ J W))|``
        and of the stored-metric error is ``relative · ‖J‖_F``.
    """
    n = P.shape[0]
    theta = np.linalg.cholesky(P).T  # P = Θᵀ Θ, Θ upper triangular
    inverse = solve_triangular(theta, np.eye(n), lower=False)
    residual = np.linalg.norm(np.eye(n) - theta @ inverse, 2) + n * _EPS * np.linalg.norm(
        np.abs(theta) @ np.abs(inverse))
    factor = float(np.linalg.norm(theta, 2) * np.linalg.norm(inverse, 2) * residual / (1 - residual))
    return theta, inverse, factor + float(n * _EPS * np.linalg.cond(P))


class MetricMeasure:
    """``μ_P(J(x, u, x + e))`` of a closed loop as a function of ``z = (x, u, e)``, for one metric P.

    Parameters
    ----------
    loop : ClosedLoop
    P : ndarray, shape (n, n)
        Symmetric positive definite metric.

    Attributes
    ----------
    active : ndarray of bool, shape (2n + p,)
        The coordinates of z that μ_P depends on (only these are split or searched).
    affine : ndarray of bool, shape (2n + p,)
        Active coordinates in which M is provably jointly affine: they reach no
        non-smooth operation (:data:`erosion_cli.tube.interval_ops.NONSMOOTH`, whose
        CasADi derivatives are structural zeros at kinks and jumps), and CasADi's
        structure shows M's derivative in them independent of them (found
        greedily). μ_P, convex in them, takes its maximum over a box at one of
        their vertices.
    switches : int
        Number of ``sign`` terms of M enumerated at their two values where they may switch
        (:func:`switch_parameters`).
    continuous : bool
        Whether the mean-value form is used: with the switches fixed, no operation of M jumps.
    """

    def __init__(self, loop: ClosedLoop, P: np.ndarray) -> None:
        n, p = loop.n, loop.p
        self.n, self.p, self.P = n, p, np.asarray(P, float)
        theta, inverse, self._relative_error = metric_factor(self.P)
        z = ca.SX.sym("z", 2 * n + p)
        x, u, e = z[:n], z[n:n + p], z[n + p:]
        J = rewritten_jacobian(loop)(x, u, x + e)
        A = ca.mtimes([ca.sparsify(ca.DM(theta)), J, ca.sparsify(ca.DM(inverse))])
        M = 0.5 * (A + A.T)
        i, j = _triangle(n)
        m = ca.densify(ca.vertcat(*[M[a, b] for a, b in zip(i, j)]))  # structural zeros kept as entries
        plain = IntervalFunction(ca.Function("m", [z], [m]))
        self.active = plain.depends_on(0)
        self.affine = np.zeros(self.size, bool)
        for k in np.flatnonzero(self.active & ~plain.nonsmooth_inputs):
            trial = ca.vertcat(*[z[int(i)] for i in [*np.flatnonzero(self.affine), k]])
            if not ca.depends_on(ca.jacobian(m, trial), trial):
                self.affine[k] = True
        m_s, s, g = switch_parameters(m, z)
        self.switches = int(s.numel())
        self._values = IntervalFunction(ca.Function("m", [z, s], [m_s]))
        self._arguments = IntervalFunction(ca.Function("g", [z], [g])) if self.switches else None
        self._switch_depends = self._arguments.depends if self.switches else np.zeros((0, self.size), bool)
        self.continuous = self._values.continuous
        self._slopes = IntervalFunction(ca.Function("dm", [z, s], [ca.densify(ca.jacobian(m_s, z))])) \
            if self.continuous else None
        self._point = ca.Function("M", [z], [ca.densify(M), ca.densify(ca.jacobian(ca.vec(M), z))])
        self._matrix = ca.Function("M", [z], [ca.vec(ca.densify(M))])
        self._jacobian = ca.Function("J", [z], [ca.densify(J)])

    @property
    def size(self) -> int:
        """Length of z."""
        return 2 * self.n + self.p

    def rounding_allowance(self, region: Region) -> float:
        """What is added to every bound over ``region`` for the steps outside the interval arithmetic (1/s).

        ``max(ROUNDING, 10 × estimate)``, the estimate being the metric-factor and
        stored-metric errors (:func:`metric_factor`) times a bound of ``‖J‖_F`` over the
        region (interval arithmetic); infinite when J is unbounded there.
        """
        lo, hi = IntervalFunction(self._jacobian)(region.lower, region.upper)
        size = float(np.sqrt(np.sum(np.maximum(np.abs(lo), np.abs(hi)) ** 2)))
        return max(ROUNDING, 10 * self._relative_error * size)

    # ------------------------------------------------------------------ points
    def values(self, z: np.ndarray) -> np.ndarray:
        """μ_P at points z (k, 2n + p), (k,): estimates (floating point, not bounds)."""
        z = np.atleast_2d(z)
        k = z.shape[0]
        f = self._matrix if k == 1 else self._matrix.map(k, "thread", 2)
        M = np.asarray(f(z.T)).reshape(self.n, self.n, k, order="F")
        return top_eigenvalue(np.moveaxis(M, 2, 0))

    def jacobians(self, z: np.ndarray) -> np.ndarray:
        """The closed-loop Jacobians J(x, u, x + e) at points z (k, 2n + p), (k, n, n)."""
        z = np.atleast_2d(z)
        k = z.shape[0]
        J = np.asarray(self._jacobian.map(k, "thread", 2)(z.T)).reshape(self.n, k, self.n)
        return np.moveaxis(J, 1, 0)

    def value_and_gradient(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """μ_P at one point and its (sub)gradient ``vᵀ (∂M/∂z_k) v``, v the top eigenvector."""
        M, dM = self._point(z)
        M = np.asarray(M)
        w, V = np.linalg.eigh(M)
        v = V[:, -1]
        dM = np.asarray(dM).reshape(self.n, self.n, self.size, order="F")
        return float(w[-1]), np.einsum("i,ijk,j->k", v, dM, v)

    def local_maximum(self, start: np.ndarray, region: Region) -> tuple[float, np.ndarray]:
        """Bounded local ascent (L-BFGS-B) of μ_P from ``start`` over the active coordinates."""
        free = np.flatnonzero(self.active)
        z0 = np.clip(start, region.lower, region.upper)
        if free.size == 0:
            return float(self.values(z0)[0]), z0

        def negative(y: np.ndarray) -> tuple[float, np.ndarray]:
            z = z0.copy()
            z[free] = y
            value, grad = self.value_and_gradient(z)
            return -value, -grad[free]

        res = minimize(negative, z0[free], jac=True, method="L-BFGS-B",
                       bounds=list(zip(region.lower[free], region.upper[free])), options={"maxiter": 200})
        z = z0.copy()
        z[free] = np.clip(res.x, region.lower[free], region.upper[free])
        return float(self.values(z)[0]), z

    def corners(self, region: Region, max_corners: int = 1 << 16) -> np.ndarray:
        """The region's corners in the active coordinates (the others at the centre), (m, 2n + p).

        With more than ``max_corners`` of them, the first ``max_corners`` in binary order.
        """
        free = np.flatnonzero(self.active & (region.upper > region.lower))
        count = min(1 << free.size, max_corners)
        bits = (np.arange(count)[:, None] >> np.arange(free.size)[None, :]) & 1
        z = np.tile(0.5 * (region.lower + region.upper), (count, 1))
        z[:, free] = np.where(bits == 1, region.upper[free], region.lower[free])
        return z

    # ------------------------------------------------------------------- boxes
    def faces(self, region: Region, max_faces: int = 1 << 10) -> tuple[np.ndarray, np.ndarray]:
        """The boxes whose union holds the maximum of μ_P over the region, (m, 2n + p) each.

        One box per vertex of the :attr:`affine` coordinates (the first
        ``log2(max_faces)`` of them; the others keep their range): for every
        value of the other coordinates, μ_P is convex in the affine ones, so its
        maximum over their box is at a vertex.
        """
        fixed = np.flatnonzero(self.affine & (region.upper > region.lower))[:int(np.log2(max_faces))]
        count = 1 << fixed.size
        bits = (np.arange(count)[:, None] >> np.arange(fixed.size)[None, :]) & 1
        lower, upper = np.tile(region.lower, (count, 1)), np.tile(region.upper, (count, 1))
        corner = np.where(bits == 1, region.upper[fixed], region.lower[fixed])
        lower[:, fixed] = corner
        upper[:, fixed] = corner
        return lower, upper

    def bounds(self, lower: np.ndarray, upper: np.ndarray, above: float = -np.inf,
               allowance: float = ROUNDING) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rigorous upper bounds of μ_P over boxes, the value at their centres and split scores.

        Parameters
        ----------
        lower, upper : ndarray, shape (k, 2n + p)
        above : float
            Bounds at or below it need not be tight (the costlier matrix bound is skipped there).
        allowance : float
            Added to every bound (:meth:`rounding_allowance` of the region the boxes are in).

        Returns
        -------
        bound : ndarray, shape (k,)
            ``μ_P(J(z)) ≤ bound`` for every z in the box (``inf`` if unbounded or undefined there).
        centre : ndarray, shape (k,)
            μ_P at the box's centre (an estimate).
        score : ndarray, shape (k, 2n + p)
            How much each coordinate's width contributes to the enclosure's width
            (``max_j |∂m_j/∂z_i| · radius_i``, or the relative width without the
            mean-value form); zero for coordinates μ_P does not depend on.
        """
        k = lower.shape[0]
        centre = np.clip(0.5 * lower + 0.5 * upper, lower, upper)
        rows, s_lo, s_hi, open_ = self._switch_rows(lower, upper)
        bound_r, score_r = self._fixed_switch_bounds(np.hstack([lower[rows], s_lo]), np.hstack([upper[rows], s_hi]),
                                                     centre[rows], above)
        bound = np.full(k, -np.inf)
        np.maximum.at(bound, rows, bound_r)
        score = np.zeros((k, self.size))
        np.maximum.at(score, rows, score_r)
        if self.switches:  # the coordinates that decide an open switch compete for the split too
            width = np.where(self.active, upper - lower, 0.0)  # each box's widths relative to its widest
            relative = width / np.maximum(width.max(axis=1, keepdims=True), np.finfo(float).tiny)
            deciding = (open_.astype(float) @ self._switch_depends.astype(float)) > 0
            peak = np.max(np.where(np.isfinite(score), score, 0.0), axis=1, keepdims=True)
            score = np.maximum(score / np.maximum(peak, np.finfo(float).tiny), np.where(deciding, relative, 0.0))
            score = np.where(np.isfinite(score), score, 1e300)
        s_centre = np.sign(self._arguments(centre, centre)[0]) if self.switches else np.zeros((k, 0))
        c_lo, c_hi = self._values(np.hstack([centre, s_centre]), np.hstack([centre, s_centre]))
        defined = np.all(np.isfinite(c_lo) & np.isfinite(c_hi), axis=1)
        value = np.full(k, -np.inf)  # no value where μ_P may be undefined at the centre
        value[defined] = top_eigenvalue(_symmetric(0.5 * c_lo[defined] + 0.5 * c_hi[defined], self.n))
        return bound + allowance, value, score

    def _switch_rows(self, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, ...]:
        """The boxes with their switches fixed: one row per box and vertex of its open switches.

        Returns
        -------
        rows : ndarray of int, shape (R,)
            The box of each row.
        s_lo, s_hi : ndarray, shape (R, switches)
            The switches' range in each row: the sign of an argument that keeps
            one over the box; ±1 for the first :data:`MAX_SWITCH_VERTICES` open
            switches of the box, in every combination; [−1, 1] for the others.
            An argument that may be undefined or unbounded on the box leaves
            every switch of the row at [−1, 1] and its bound infinite.
        open_ : ndarray of bool, shape (k, switches)
            Whether each switch may change sign over each box.
        """
        k = lower.shape[0]
        if not self.switches:
            return np.arange(k), np.zeros((k, 0)), np.zeros((k, 0)), np.zeros((k, 0), bool)
        a_lo, a_hi = self._arguments(lower, upper)
        positive, negative = a_lo > 0, a_hi < 0
        open_ = ~(positive | negative)
        base_lo, base_hi = np.where(positive, 1.0, -1.0), np.where(negative, -1.0, 1.0)
        undefined = ~np.all(np.isfinite(a_lo) & np.isfinite(a_hi), axis=1)
        count = np.where(undefined, 0, np.minimum(open_.sum(axis=1), MAX_SWITCH_VERTICES))
        order = np.argsort(~open_, axis=1, kind="stable")  # the open switches first
        rows, lows, highs = [], [], []
        for u in np.unique(count):
            boxes = np.flatnonzero(count == u)
            bits = ((np.arange(1 << u)[:, None] >> np.arange(u)[None, :]) & 1) * 2.0 - 1.0  # (2^u, u)
            lo = np.repeat(base_lo[boxes], 1 << u, axis=0)
            hi = np.repeat(base_hi[boxes], 1 << u, axis=0)
            which = np.repeat(order[boxes, :u], 1 << u, axis=0)
            vertex = np.tile(bits, (boxes.size, 1))
            np.put_along_axis(lo, which, vertex, axis=1)
            np.put_along_axis(hi, which, vertex, axis=1)
            rows.append(np.repeat(boxes, 1 << u))
            lows.append(lo)
            highs.append(hi)
        rows, s_lo, s_hi = np.concatenate(rows), np.vstack(lows), np.vstack(highs)
        s_hi = np.where(undefined[rows][:, None], np.inf, s_hi)  # no claim where an argument may be undefined
        return rows, s_lo, s_hi, open_

    def _fixed_switch_bounds(self, lower: np.ndarray, upper: np.ndarray, centre: np.ndarray,
                             above: float) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of μ_P and split scores over boxes of ``(z, s)`` (R, 2n + p + switches), without the allowance."""
        size = self.size
        lo, hi = self._values(lower, upper)
        # M at the box's centre z_c over the switches' range: M(z, s) ∈ M(z_c, s) + ∂M/∂z (B) (z − z_c).
        c_lo, c_hi = self._values(np.hstack([centre, lower[:, size:]]), np.hstack([centre, upper[:, size:]]))
        z_lower, z_upper = lower[:, :size], upper[:, :size]
        radius = np.nextafter(np.maximum(centre - z_lower, z_upper - centre), np.inf)
        if self._slopes is not None:
            g_lo, g_hi = self._slopes(lower, upper)
            q = lo.shape[1]
            g_lo, g_hi = g_lo.reshape(-1, size, q), g_hi.reshape(-1, size, q)  # column-major (z, m)
            slope = np.maximum(np.abs(g_lo), np.abs(g_hi))
            with np.errstate(invalid="ignore"):
                terms = np.where(radius[:, :, None] > 0, slope * radius[:, :, None], 0.0)
            excess = np.nextafter(terms.sum(axis=1) * (1 + 4 * size * _EPS), np.inf)  # (k, q)
            lo = np.maximum(lo, np.nextafter(c_lo - excess, -np.inf))
            hi = np.minimum(hi, np.nextafter(c_hi + excess, np.inf))
            score = terms.max(axis=2)
        else:
            width = np.where(self.active, z_upper - z_lower, 0.0)
            score = width / np.maximum(width.max(axis=0, keepdims=True), np.finfo(float).tiny)
        score = np.where(np.isfinite(score), score, np.where(self.active, 1e300, 0.0))
        # The cheap bound first; the eigenbasis bound and the vertices only where it is above ``above``.
        bound = interval_lambda_max(lo, hi, self.n, np.inf)
        todo = np.flatnonzero(bound > above)
        if self._slopes is not None and todo.size:
            bound[todo] = np.minimum(bound[todo], self._eigenbasis_bound(
                c_lo[todo], c_hi[todo], g_lo[todo], g_hi[todo], radius[todo], above))
            todo = todo[bound[todo] > above]
        if todo.size:
            bound[todo] = np.minimum(bound[todo], interval_lambda_max(lo[todo], hi[todo], self.n, above))
        return bound, score

    def _eigenbasis_bound(self, c_lo: np.ndarray, c_hi: np.ndarray, g_lo: np.ndarray, g_hi: np.ndarray,
                          radius: np.ndarray, above: float) -> np.ndarray:
        """Mean-value bound of λmax in the eigenbasis V of the centre's matrix, (k,).

        ``M(z) ∈ M(z_c) + Σ_i ∂M/∂z_i(B)·[−r_i, r_i]``, so ``Vᵀ M(z) V`` lies in
        ``Vᵀ M(z_c) V ± Σ_i r_i (|Vᵀ G_i,c V| + |V|ᵀ G_i,r |V|)`` entrywise (G_i,c and
        G_i,r the centre and radius of ∂M/∂z_i over the box, floating-point
        products covered by a relative 4nε). Near a simple top eigenvalue only
        the (1, 1) entry moves λmax to first order, which the vertices of this
        matrix box see. V is orthogonal only to rounding: by Ostrowski's theorem
        ``λmax(VᵀMV) = θ λmax(M)`` with θ between the extreme eigenvalues of VᵀV,
        which turns a bound of the first into one of the second.
        """
        n = self.n
        gamma = 4 * n * _EPS
        finite = np.all(np.isfinite(g_lo) & np.isfinite(g_hi), axis=(1, 2)) & np.all(
            np.isfinite(c_lo) & np.isfinite(c_hi), axis=1)
        out = np.full(c_lo.shape[0], np.inf)
        if not finite.any():
            return out
        c_lo, c_hi, g_lo, g_hi, radius = c_lo[finite], c_hi[finite], g_lo[finite], g_hi[finite], radius[finite]
        mid = 0.5 * c_lo + 0.5 * c_hi
        C = _symmetric(mid, n)
        C_rad = _symmetric(np.nextafter(np.maximum(c_hi - mid, mid - c_lo), np.inf), n)
        _, V = np.linalg.eigh(C)
        absV = np.abs(V)
        k, N, q = g_lo.shape
        g_mid = 0.5 * g_lo + 0.5 * g_hi
        g_rad = np.nextafter(np.maximum(g_hi - g_mid, g_mid - g_lo), np.inf)
        Gc = _symmetric(g_mid.reshape(-1, q), n).reshape(k, N, n, n)
        Gr = _symmetric(g_rad.reshape(-1, q), n).reshape(k, N, n, n)
        Vt, absVt = np.swapaxes(V, 1, 2), np.swapaxes(absV, 1, 2)
        rotated = Vt[:, None] @ Gc @ V[:, None]
        spread = absVt[:, None] @ (Gr + gamma * np.abs(Gc)) @ absV[:, None]
        E = np.einsum("kzij,kz->kij", np.abs(rotated) + spread, radius) * (1 + 4 * N * _EPS)
        A = Vt @ C @ V
        A_err = absVt @ (C_rad + gamma * np.abs(C)) @ absV
        width = np.nextafter(E + A_err * (1 + 4 * n * _EPS), np.inf)
        i, j = _triangle(n)
        lam = interval_lambda_max(np.nextafter((A - width)[:, i, j], -np.inf),
                                  np.nextafter((A + width)[:, i, j], np.inf), n, above)
        # fl(VᵀV) is within nε entrywise (unit columns), n²ε in norm, of VᵀV; eigvalsh adds its own 8nε.
        theta = np.linalg.eigvalsh(Vt @ V)
        t_min, t_max = theta[:, 0] - (n * n + 8 * n) * _EPS, theta[:, -1] + (n * n + 8 * n) * _EPS
        out[finite] = np.where(lam >= 0, lam / t_min, lam / t_max)
        return out
