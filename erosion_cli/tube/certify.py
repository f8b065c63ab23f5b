"""A certified contraction rate of a nonlinear closed loop over a region (docs/theory.md §4.1, §4.3).

The rate the tube needs is ``c ≥ sup μ_P(J(x, u, x + e))`` over the region
``z = (x, u, e)`` in state box × input box × tracking-error box, with
``J = ∂f/∂x (x, u, x_ref)`` and ``μ_P(J) = λmax(sym(Θ J Θ⁻¹))``, ``P = ΘᵀΘ``.

* :class:`MetricMeasure` evaluates ``μ_P`` at points (estimates, for sampling
  and local ascent) and bounds it over boxes (rigorously): interval arithmetic
  (:mod:`erosion_cli.tube.interval`) encloses the entries of ``M = sym(Θ J Θ⁻¹)``
  over a box, intersected with the mean-value form ``M(z_c) + ∂M/∂z(B)·(B − z_c)``
  when M is continuous; λmax over the interval matrix is bounded by Weyl's
  inequality ``λmax(M_c) + λmax(R)`` (``M_c`` centre, ``R`` radius) and, where
  that is not enough, by its exact maximum over the matrix box, attained at one
  of its vertices (λmax is convex).
* :func:`sampled_supremum` is the estimate: the best of random samples, a
  bounded local ascent from the best of them and the region's corners.
* :func:`branch_and_bound` splits boxes until every box's bound is within the
  tolerance of the best value found at a point: the maximum of the bounds is
  the certified rate.
* :func:`search_metric` picks a constant metric for the erosion by an SDP over
  Jacobians at points of the region, then the branch and bound certifies it.

The argument is in docs/theory.md §4.1 and §4.3.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np
from scipy.linalg import solve_triangular
from scipy.optimize import minimize

from ..errors import InternalError
from .interval import IntervalFunction
from ..model.models import CasadiOps, ClosedLoop
from .region import Region
from .sdp import ConicProgram, bmat

#: Least allowance (1/s) added to a certified bound for the floating-point steps outside the interval
#: arithmetic (the inverse of the metric's factor, the stored metric); 10 times their estimate when
#: that is larger (:meth:`MetricMeasure.rounding_allowance`). For the scenarios the estimate is ~1e-15.
ROUNDING = 1e-9

#: Largest number of free entries of the interval matrix for which its vertices are enumerated.
MAX_VERTEX_ENTRIES = 10

#: Largest number of open switches of one box enumerated at their two values (:func:`switch_parameters`).
MAX_SWITCH_VERTICES = 5

_EPS = float(np.finfo(float).eps)


#: Exact identities on all of ℝ applied to the drift before it is differentiated: ``tan(atan(y)) = y``
#: (atan maps ℝ into (−π/2, π/2)) and ``log(exp(y)) = y`` (exp > 0). Their derivatives are 1, but as
#: written, e.g. ``(1/(1 + y²)) / cos²(atan y)``, interval arithmetic loses the cancellation.
IDENTITIES = {ca.OP_TAN: ca.OP_ATAN, ca.OP_LOG: ca.OP_EXP}


def _kink_form(op: int, a: ca.SX, b: ca.SX) -> ca.SX:
    """``fmin(a, b) = (a + b − |a − b|)/2`` and ``fmax(a, b) = (a + b + |a − b|)/2``.

    The same real functions, but CasADi differentiates them to
    ``(1 ∓ sign(a − b))/2``, which interval arithmetic encloses by [0, 1] at a
    tie (the Clarke gradient), where CasADi's own derivative of fmin,
    ``(a ≤ b)/((a ≤ b) + (b ≤ a))``, divides by an enclosure that contains 0.
    """
    spread = ca.fabs(a - b)
    return 0.5 * (a + b - spread) if op == ca.OP_FMIN else 0.5 * (a + b + spread)


#: A rule of :func:`_replay`: ``rule(op, operands, producers)`` gives the expression to use instead of
#: the operation (with the producer tag it leaves for later rules), or None to keep it.
Rule = Callable[[int, list, list], "tuple[ca.SX, tuple[int, ca.SX | None]] | None"]


def _replay(f: ca.Function, inputs: list[ca.SX], rule: Rule) -> ca.SX:
    """Output 0 of an SX function rebuilt instruction by instruction on ``inputs``, with ``rule`` applied.

    Every operation is rebuilt as it is unless ``rule`` replaces it. A producer
    tag ``(op, first operand)`` of each register lets a rule see what made its operands.
    """
    value: dict[int, ca.SX] = {}
    made_by: dict[int, tuple[int, ca.SX | None]] = {}
    outputs = [ca.SX(0)] * f.nnz_out(0)
    for k in range(f.n_instructions()):
        op, args, out = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            value[out[0]], made_by[out[0]] = inputs[args[0]][args[1]], (op, None)
        elif op == ca.OP_OUTPUT:
            if out[0] == 0:
                outputs[out[1]] = value[args[0]]
        elif op == ca.OP_CONST:
            value[out[0]], made_by[out[0]] = ca.SX(f.instruction_constant(k)), (op, None)
        else:
            operands = [value[a] for a in args]
            replaced = rule(op, operands, [made_by[a] for a in args])
            if replaced is None:
                expr = ca.SX.unary(op, operands[0]) if len(args) == 1 else ca.SX.binary(op, *operands)
                replaced = expr, (op, operands[0])
            value[out[0]], made_by[out[0]] = replaced
    sp = f.sparsity_out(0)
    return ca.SX(sp, ca.vertcat(*outputs)) if outputs else ca.SX(sp)


def _interval_friendly(op: int, operands: list, producers: list):
    """The :data:`IDENTITIES` and :func:`_kink_form` as a :func:`_replay` rule."""
    if op in IDENTITIES and producers[0][0] == IDENTITIES[op]:
        return producers[0][1], (ca.OP_ASSIGN, None)
    if op in (ca.OP_FMIN, ca.OP_FMAX):
        return _kink_form(op, *operands), (op, None)
    return None


def rewritten_drift(loop: ClosedLoop) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """Symbols ``x`` (n), ``u`` (p), ``r`` (n) and the drift ``f(x, u, r)`` (SX) rebuilt for interval arithmetic.

    The :data:`IDENTITIES` are applied and ``fmin``/``fmax`` are written with
    ``fabs`` (:func:`_kink_form`). The rebuilt drift is the same real function as
    the loop's, so its Jacobian is the same wherever it is defined, and its
    enclosure contains the Clarke gradient where it is not; only the expression,
    and hence the tightness of interval enclosures, differs.
    """
    n, p = loop.n, loop.p
    x, u, r = ca.SX.sym("x", n), ca.SX.sym("u", p), ca.SX.sym("r", n)
    f = ca.Function("f", [x, u, r], [loop.drift(x, u, r, CasadiOps)])
    return x, u, r, _replay(f, [x, u, r], _interval_friendly)


def rewritten_law(loop: ClosedLoop, x: ca.SX, u: ca.SX, r: ca.SX) -> ca.SX:
    """The applied input ``w(x, u, r)`` (SX, p) rebuilt for interval arithmetic, as :func:`rewritten_drift` does.

    The same real function as the loop's law; its derivatives' enclosures contain the Clarke gradient at kinks.
    """
    xs, us, rs = ca.SX.sym("x", loop.n), ca.SX.sym("u", loop.p), ca.SX.sym("r", loop.n)
    w = ca.Function("w", [xs, us, rs], [loop.applied(xs, us, rs, CasadiOps)])
    return _replay(w, [x, u, r], _interval_friendly)


def switch_parameters(m: ca.SX, z: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``m`` with each ``sign(g(z))`` it is affine in replaced by a parameter, (m_s, s, g).

    Where ``g`` keeps one sign over a box, ``s`` takes that value; where it may
    change sign, ``s`` may take any value in [−1, 1] (the closed enclosure of
    ``sign``), and since ``m_s`` is affine in each parameter and ``μ_P`` is
    convex in ``m``, the largest ``μ_P`` over the parameters' box is at one of
    its vertices ``s ∈ {−1, 1}``. Enumerating the two keeps the entries of the
    matrix that one switch moves together, which interval arithmetic over
    ``sign(g) ∈ [−1, 1]`` would decorrelate. A ``sign`` whose argument holds
    another switch, or in which ``m`` is not provably affine (reaches a
    non-smooth operation, or CasADi's structure shows a derivative that depends
    on it), is left in place.

    Returns
    -------
    m_s : SX, same shape as m
    s : SX, shape (q,)
        The parameters, one per replaced ``sign``.
    g : SX, shape (q,)
        Their arguments as functions of z.
    """
    params: list[ca.SX] = []
    arguments: list[ca.SX] = []

    def rule(op: int, operands: list, producers: list):
        if op != ca.OP_SIGN or (params and ca.depends_on(operands[0], ca.vertcat(*params))):
            return None
        params.append(ca.SX.sym(f"s{len(params)}"))
        arguments.append(operands[0])
        return params[-1], (op, None)

    m_s = _replay(ca.Function("m", [z], [m]), [z], rule)
    if not params:
        return m_s, ca.SX(0, 1), ca.SX(0, 1)
    s = ca.vertcat(*params)
    kinked = IntervalFunction(ca.Function("m_s", [z, s], [m_s])).nonsmooth_inputs[z.numel():]
    keep = [j for j in range(len(params)) if not kinked[j] and not ca.depends_on(ca.jacobian(m_s, params[j]), params[j])]
    dropped = [j for j in range(len(params)) if j not in keep]
    if dropped:
        m_s = ca.substitute(m_s, ca.vertcat(*[params[j] for j in dropped]),
                            ca.vertcat(*[ca.sign(arguments[j]) for j in dropped]))
    if not keep:
        return m_s, ca.SX(0, 1), ca.SX(0, 1)
    return m_s, ca.vertcat(*[params[j] for j in keep]), ca.vertcat(*[arguments[j] for j in keep])


def rewritten_jacobian(loop: ClosedLoop) -> ca.Function:
    """``J(x, u, r) = ∂f/∂x`` (SX) of the :func:`rewritten_drift`."""
    x, u, r, drift = rewritten_drift(loop)
    return ca.Function("J", [x, u, r], [ca.jacobian(drift, x)])


def drift_discontinuity(loop: ClosedLoop, region: Region) -> tuple[str, ...]:
    """The operations through which the drift may jump in the state over the region (empty: it cannot).

    A contraction rate is a bound on the Jacobian, and bounds the drift's
    differences only for a drift that is Lipschitz in the state (docs/theory.md
    §4.3): a jump (``atan2`` across its cut ``x ≤ 0, y = 0``, or any operation of
    :data:`erosion_cli.tube.interval.DISCONTINUOUS`) is invisible to the Jacobian.
    The region's states, inputs and references ``x + e`` are enclosed by one box,
    so an operation that may jump there is reported even if the actual states
    never reach its jump.
    """
    x, u, r, drift = rewritten_drift(loop)
    function = IntervalFunction(ca.Function("f", [x, u, r], [drift]))
    lower = np.concatenate([region.state_lower, region.input_lower, region.state_lower + region.lower[loop.n + loop.p:]])
    upper = np.concatenate([region.state_upper, region.input_upper, region.state_upper + region.upper[loop.n + loop.p:]])
    state = np.zeros(function.n_in, bool)
    state[:loop.n] = True
    jumps, names = function.may_jump(lower, upper, state)
    return names if jumps.any() else ()


def _triangle(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n)


def _symmetric(entries: np.ndarray, n: int) -> np.ndarray:
    """Symmetric matrices (k, n, n) from their upper-triangle entries (k, n(n+1)/2)."""
    i, j = _triangle(n)
    M = np.zeros((entries.shape[0], n, n))
    M[:, i, j] = entries
    M[:, j, i] = entries
    return M


def _top_eigenvalue(M: np.ndarray) -> np.ndarray:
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
    bound = _top_eigenvalue(Mc) + _top_eigenvalue(R) + slack
    free = int(off.sum())
    todo = np.flatnonzero(bound > above)
    if 0 < free <= MAX_VERTEX_ENTRIES and todo.size:
        signs = np.zeros((1 << free, mid.shape[1]))
        signs[:, off] = np.array(np.meshgrid(*[[-1.0, 1.0]] * free, indexing="ij")).reshape(free, -1).T
        vertices = mid[todo, None, :] + signs[None] * rad[todo, None, :]  # (m, 2^free, q)
        top = _top_eigenvalue(_symmetric(vertices.reshape(-1, mid.shape[1]), n)).reshape(todo.size, -1).max(axis=1)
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
        non-smooth operation (:data:`erosion_cli.tube.interval.NONSMOOTH`, whose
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
        return _top_eigenvalue(np.moveaxis(M, 2, 0))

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
        value[defined] = _top_eigenvalue(_symmetric(0.5 * c_lo[defined] + 0.5 * c_hi[defined], self.n))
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


@dataclass(frozen=True)
class Supremum:
    """The sampled estimate of ``sup μ_P`` over a region.

    Attributes
    ----------
    raw : float
        Largest value over the random samples (1/s).
    refined : float
        Largest over the samples, the corners and the local ascents (1/s).
    point : ndarray, shape (2n + p,)
        Where ``refined`` is attained.
    peaks : ndarray, shape (m, 2n + p)
        End points of the local ascents, best first.
    samples : int
    """

    raw: float
    refined: float
    point: np.ndarray
    peaks: np.ndarray
    samples: int


def sampled_supremum(measure: MetricMeasure, region: Region, samples: int, seed: int,
                     starts: int = 20) -> Supremum:
    """Random samples, the region's corners and a local ascent from the best of both (an estimate).

    The samples are drawn by :meth:`Region.sample` with ``numpy.random.default_rng(seed)``;
    the ascents start from the ``starts`` best samples and the 3 best corners.
    """
    rng = np.random.default_rng(seed)
    z = region.sample(rng, samples)
    mu = measure.values(z)
    corners = measure.corners(region)
    mu_c = measure.values(corners)
    starts_at = np.vstack([z[np.argsort(mu)[::-1][:starts]], corners[np.argsort(mu_c)[::-1][:3]]])
    ascents = [measure.local_maximum(start, region) for start in starts_at]
    values = np.array([v for v, _ in ascents])
    peaks = np.array([at for _, at in ascents])[np.argsort(values)[::-1]]
    candidates = [(float(mu.max()), z[int(np.argmax(mu))]), (float(mu_c.max()), corners[int(np.argmax(mu_c))]),
                  *ascents]
    best, point = max(candidates, key=lambda item: item[0])
    return Supremum(float(mu.max()), best, point, peaks, samples)


@dataclass(frozen=True)
class Certificate:
    """Outcome of :func:`branch_and_bound`.

    Attributes
    ----------
    bound : float
        ``sup μ_P ≤ bound`` over the region (1/s): a proof, also when not ``converged``.
    best : float
        Largest μ_P found at a point (the sampled supremum or a box centre), 1/s.
    best_point : ndarray, shape (2n + p,)
    boxes : int
        Boxes evaluated.
    seconds : float
    converged : bool
        Whether ``bound ≤ best + gap allowance`` was reached within the box budget.
    enclosure : str
        How boxes were bounded.
    parts : ndarray, shape (m,)
        ``sup μ_P ≤ parts[k]`` over the k-th piece (one entry, ``bound``, for a single region).
    """

    bound: float
    best: float
    best_point: np.ndarray
    boxes: int
    seconds: float
    converged: bool
    enclosure: str
    parts: np.ndarray


def allowed_gap(best: float, tolerance: float, scale: float) -> float:
    """``tolerance · max(|best|, scale)``: the stopping gap between the bound and the best value.

    With ``scale = 1/T``, near a zero rate an extra Δc ≤ tolerance/T in the
    rate changes the c ≥ 0 radius r(T) by at most the factor e^{ΔcT} ≤ e^{tolerance}.
    """
    return tolerance * max(abs(best), scale)


def branch_and_bound(measure: MetricMeasure, region: Region, best: float, best_point: np.ndarray,
                     tolerance: float, scale: float, max_boxes: int, batch: int = 1024,
                     pieces: list[Region] | None = None) -> Certificate:
    """Certified upper bound of μ_P over ``region`` (or the union of ``pieces``) by branch and bound.

    Boxes whose bound exceeds ``best + allowed_gap(best)`` are split, the
    largest bounds first, ``batch`` at a time, each at the midpoint of the
    coordinate that contributes most to its enclosure's width. Box centres
    raise ``best``. Stops when no box is above the allowance or after
    ``max_boxes`` boxes; the bound is the largest over all final boxes, and
    each piece's bound the largest over the final boxes split from it.

    Parameters
    ----------
    region : Region
        Holds every piece (its rounding allowance is used for all boxes).
    best, best_point : float, ndarray (2n + p,)
        The best value found at a point so far, and where (e.g. from :func:`sampled_supremum`).
    tolerance, scale : float
        See :func:`allowed_gap`.
    max_boxes : int
        Budget of evaluated boxes.
    pieces : list of Region, optional
        Boxes inside ``region`` whose union is bounded instead of ``region`` (e.g. the
        neighbourhood of a plan, :mod:`erosion_cli.ocp.plan_rate`).
    """
    start = time.perf_counter()
    allowance = measure.rounding_allowance(region)

    def raised(best: float, best_point: np.ndarray, value: np.ndarray, lower: np.ndarray,
               upper: np.ndarray) -> tuple[float, np.ndarray]:
        if value.size and value.max() > best:
            k = int(np.argmax(value))
            return float(value[k]), 0.5 * (lower[k] + upper[k])
        return best, best_point

    faces = [measure.faces(piece) for piece in (pieces if pieces is not None else [region])]
    lower, upper = np.vstack([lo for lo, _ in faces]), np.vstack([hi for _, hi in faces])
    owner = np.concatenate([np.full(lo.shape[0], k) for k, (lo, _) in enumerate(faces)])
    bound, value, score = measure.bounds(lower, upper, best + allowed_gap(best, tolerance, scale), allowance)
    boxes = bound.size
    best, best_point = raised(best, best_point, value, lower, upper)
    closed = np.full(len(faces), -np.inf)  # per piece, the largest bound of its boxes that need no split
    while True:
        target = best + allowed_gap(best, tolerance, scale)
        keep = bound > target
        np.maximum.at(closed, owner[~keep], bound[~keep])
        lower, upper, bound, score, owner = lower[keep], upper[keep], bound[keep], score[keep], owner[keep]
        if not keep.any() or boxes >= max_boxes:
            break
        take = np.argsort(bound)[::-1][:max(1, min(batch, (max_boxes - boxes) // 2))]
        rest = np.setdiff1d(np.arange(bound.size), take)
        dim = np.argmax(score[take], axis=1)
        rows = np.arange(take.size)
        lo, hi = lower[take], upper[take]
        mid = 0.5 * lo[rows, dim] + 0.5 * hi[rows, dim]
        left_hi, right_lo = hi.copy(), lo.copy()
        left_hi[rows, dim] = mid
        right_lo[rows, dim] = mid
        new_lower, new_upper = np.vstack([lo, right_lo]), np.vstack([left_hi, hi])
        new_bound, value, new_score = measure.bounds(new_lower, new_upper, target, allowance)
        boxes += new_bound.size
        best, best_point = raised(best, best_point, value, new_lower, new_upper)
        lower, upper = np.vstack([lower[rest], new_lower]), np.vstack([upper[rest], new_upper])
        bound, score = np.concatenate([bound[rest], new_bound]), np.vstack([score[rest], new_score])
        owner = np.concatenate([owner[rest], owner[take], owner[take]])
    parts = closed.copy()
    np.maximum.at(parts, owner, bound)
    final = float(parts.max())
    if not final >= best:
        raise InternalError(
            f"the certified bound {final:+.6g} 1/s of the contraction rate is below the value {best:+.6g} 1/s "
            f"found at a point of the region (z = {np.array2string(best_point, precision=4)}): the interval "
            f"enclosure is wrong for this model; no rate is certified (please report it with the scenario)")
    enclosure = ("interval arithmetic intersected with the mean-value form" if measure.continuous
                 else "interval arithmetic") + "; lambda_max by Weyl's inequality, the matrix box's vertices" + \
        (" and the mean-value form in the centre's eigenbasis" if measure.continuous else "")
    return Certificate(final, best, best_point, boxes, time.perf_counter() - start,
                       bool(final <= best + allowed_gap(best, tolerance, scale)), enclosure, parts)


def metric_sdp(jacobians: np.ndarray, selectors: list[np.ndarray],
               max_condition: float) -> Callable[[float], np.ndarray | None]:
    """The erosion-optimal metric for given Jacobians at a rate c, as a function of c.

    ``min t  s.t.  P ⪯ I,  P ⪰ I/max_condition,  J_iᵀP + P J_i ⪯ 2cP (all i),
    [[P, Cᵀ], [C, tI]] ⪰ 0 (all C)``: the metric in which every J_i has rate c
    and the tube's extent in the obstacles' coordinates, ``sqrt(λmax(C P⁻¹ Cᵀ)) ≤ sqrt(t)``,
    is smallest (σ_P ≤ σ by ``P ⪯ I``); stated in Clarabel's conic form by
    :mod:`erosion_cli.tube.sdp`.

    Parameters
    ----------
    jacobians : ndarray, shape (k, n, n)
    selectors : list of ndarray, shape (d, n)
    max_condition : float

    Returns
    -------
    callable
        ``solve(c)``: the metric (n, n), symmetrised with its eigenvalues clipped to
        ``[λmax/max_condition, λmax]``, or None when infeasible or failed.
    """
    n = jacobians.shape[1]

    def solve(c: float) -> np.ndarray | None:
        prog = ConicProgram()
        P = prog.symmetric(n)
        t = prog.variable()
        prog.psd(np.eye(n) - P)
        prog.psd(P - np.eye(n) / max_condition)
        for J in jacobians:
            prog.psd(2 * float(c) * P - J.T @ P - P @ J)
        for C in selectors:
            prog.psd(bmat([[P, C.T], [C, t * np.eye(C.shape[0])]]))
        sol = prog.minimize(t)
        if not sol.ok:
            return None
        S = sol.value(P)
        w, V = np.linalg.eigh(0.5 * (S + S.T))
        if not w.max() > 0:
            return None
        return (V * np.clip(w, w.max() / max_condition, None)) @ V.T

    return solve


@dataclass(frozen=True)
class MetricSearch:
    """A constant metric chosen for the erosion from Jacobians at points of the region.

    Attributes
    ----------
    metric : ndarray, shape (n, n)
    rate : float
        Largest μ_P over the points the SDP saw (1/s), an estimate.
    points : int
        Number of points (Jacobians) in the last SDP.
    rounds : int
        Rounds of adding the worst points found by sampling in the new metric.
    """

    metric: np.ndarray
    rate: float
    points: int
    rounds: int


def _measures(jacobians: np.ndarray, P: np.ndarray) -> np.ndarray:
    theta = np.linalg.cholesky(P).T
    inverse = np.linalg.inv(theta)
    A = theta @ jacobians @ inverse
    return _top_eigenvalue(0.5 * (A + np.swapaxes(A, 1, 2)))


def search_metric(loop: ClosedLoop, region: Region, identity: Supremum, erosion: Callable[[float, np.ndarray], float],
                  selectors: list[np.ndarray], samples: int, seed: int, max_condition: float = 1e4,
                  rounds: int = 4, grid: int = 9) -> MetricSearch:
    """The metric minimising the erosion over Jacobians at points of the region (an estimate to certify).

    Points: 400 random ones (at random vertices in the affine coordinates, where
    the maximum is), the corners in the active coordinates and the identity
    metric's local maxima. For each candidate rate c on a grid between
    the largest spectral abscissa of the Jacobians and the identity's rate,
    :func:`metric_sdp` gives the erosion-optimal metric P(c), scored by
    ``erosion(max_i μ_P(J_i), P)``; the best grid point is refined by a bounded
    scalar search. The region is then sampled in the chosen metric; where that
    finds a larger μ_P than the points gave, its worst points join the points
    and the search is repeated (at most ``rounds`` times).

    Parameters
    ----------
    identity : Supremum
        The sampled supremum in the identity metric.
    erosion : callable
        ``erosion(c, P)``: the largest erosion over the horizon for rate c in metric P.
    selectors : list of ndarray (d, n)
        The obstacles' coordinate selectors.
    samples, seed : int
        Sampling of the region in each new metric.
    """
    from scipy.optimize import minimize_scalar

    euclid = MetricMeasure(loop, np.eye(loop.n))
    rng = np.random.default_rng(seed + 1)
    random = region.sample(rng, 400)
    snap = euclid.affine  # the maximum is at a vertex in these: draw the points there
    random[:, snap] = np.where(rng.random((400, int(snap.sum()))) < 0.5, region.lower[snap], region.upper[snap])
    points = np.vstack([random, euclid.corners(region, 256), identity.peaks])
    best: tuple[float, float, np.ndarray] = (erosion(identity.refined, np.eye(loop.n)), identity.refined, np.eye(loop.n))
    done = 0
    for done in range(1, rounds + 1):
        J = euclid.jacobians(points)
        solve = metric_sdp(J, selectors, max_condition)
        low = float(np.max(np.linalg.eigvals(J).real))
        high = max(identity.refined, float(_measures(J, np.eye(loop.n)).max()))
        cache: dict[float, tuple[float, float, np.ndarray]] = {}

        def score(c: float) -> float:
            if c not in cache:
                P = solve(c)
                if P is None:
                    cache[c] = (np.inf, c, np.eye(loop.n))
                else:
                    rate = float(_measures(J, P).max())
                    cache[c] = (erosion(rate, P), rate, P)
            return cache[c][0]

        span = high - low
        cs = low + span * np.linspace(0.0, 1.0, grid + 1)[1:]
        values = [score(float(c)) for c in cs]
        k = int(np.argmin(values))
        if np.isfinite(values[k]) and span > 0:
            lo = cs[k - 1] if k > 0 else low + 1e-6 * span
            hi = cs[k + 1] if k + 1 < len(cs) else high
            minimize_scalar(score, bounds=(float(lo), float(hi)), method="bounded", options={"xatol": 1e-3 * span})
        value, rate, P = min(cache.values(), key=lambda item: item[0])
        found = sampled_supremum(MetricMeasure(loop, P), region, samples, seed + 1 + done)
        best = (erosion(found.refined, P), found.refined, P) if erosion(found.refined, P) < best[0] else best
        if found.refined <= rate + 1e-3 * max(abs(rate), 1.0):
            break
        points = np.vstack([points, found.peaks[:10], found.point])
    return MetricSearch(best[2], best[1], int(points.shape[0]), done)


@dataclass(frozen=True)
class CertifiedRate:
    """A rate certified over a region, its metric and the facts to store.

    Attributes
    ----------
    rate : float
        ``sup μ_P(J) ≤ rate`` over the region (1/s).
    metric : ndarray, shape (n, n)
    details : dict
        HDF5-storable facts: samples, seed, tolerance, the region, ``sampled_raw``,
        ``sampled_refined`` and ``best`` (estimates in the stored metric),
        ``certified_bound``, ``gap`` (certified − best) and ``relative_gap``, ``boxes``,
        ``seconds``, ``converged``, ``enclosure``, ``cond``, the best point, and
        for ``metric: search`` the identity metric's figures next to the searched one's.
    """

    rate: float
    metric: np.ndarray
    details: dict


def point_details(region: Region, z: np.ndarray) -> dict:
    """A point of the region as ``worst_state``, ``worst_input``, ``worst_reference`` attributes."""
    x, u, r = region.split(np.atleast_2d(z))
    return {"worst_state": x[:, 0].tolist(), "worst_input": u[:, 0].tolist(), "worst_reference": r[:, 0].tolist()}


def _certify_metric(loop: ClosedLoop, region: Region, P: np.ndarray, samples: int, seed: int, tolerance: float,
                    scale: float, max_boxes: int) -> tuple[Supremum, Certificate]:
    measure = MetricMeasure(loop, P)
    found = sampled_supremum(measure, region, samples, seed)
    return found, branch_and_bound(measure, region, found.refined, found.point, tolerance, scale, max_boxes)


def certified_rate(loop: ClosedLoop, region: Region, erosion: Callable[[float, np.ndarray], float],
                   selectors: list[np.ndarray], T: float, *, samples: int, seed: int, tolerance: float,
                   metric: str, max_boxes: int) -> CertifiedRate:
    """The certified rate over a region (``tube.rate: {method: interval, ...}``).

    Parameters
    ----------
    loop : ClosedLoop
    region : Region
    erosion : callable
        ``erosion(c, P)``, the largest erosion over the horizon (to compare metrics).
    selectors : list of ndarray (d, n)
        The obstacles' coordinate selectors (for the metric search).
    T : float
        Horizon (s): the gap allowance near a zero rate is ``tolerance / T``.
    samples, seed : int
        Random points for the best value at a point, and their generator's seed.
    tolerance : float
        Relative gap between the certified bound and the best value at which the search stops.
    metric : {'identity', 'search'}
    max_boxes : int
        Budget of the branch and bound (its bound is sound whenever it stops).
    """
    start = time.perf_counter()
    scale = 1.0 / T
    identity = np.eye(loop.n)
    found, cert = _certify_metric(loop, region, identity, samples, seed, tolerance, scale,
                                  max_boxes)
    P, extra = identity, {}
    if metric == "search":
        search = search_metric(loop, region, found, erosion, selectors, min(samples, 20_000), seed)
        found_s, cert_s = _certify_metric(loop, region, search.metric, samples, seed, tolerance,
                                          scale, max_boxes)
        e_identity, e_search = erosion(cert.bound, identity), erosion(cert_s.bound, search.metric)
        extra = {"identity_sampled_refined": found.refined, "identity_certified": cert.bound,
                 "identity_erosion": e_identity, "search_certified": cert_s.bound, "search_erosion": e_search,
                 "search_cond": float(np.linalg.cond(search.metric)), "search_points": search.points,
                 "search_rounds": search.rounds,
                 "metric_chosen": "searched" if e_search < e_identity else "identity (the searched metric's "
                                                                          "certified erosion is not smaller)"}
        if e_search < e_identity:
            P, found, cert = search.metric, found_s, cert_s
    details = {
        "samples": samples, "seed": seed, "tolerance": tolerance, "metric_option": metric,
        **region.details(),
        "sampled_raw": found.raw, "sampled_refined": found.refined, "best": cert.best, "certified_bound": cert.bound,
        "gap": cert.bound - cert.best, "relative_gap": (cert.bound - cert.best) / max(abs(cert.best), scale),
        "boxes": cert.boxes, "seconds": cert.seconds, "converged": cert.converged, "enclosure": cert.enclosure,
        "cond": float(np.linalg.cond(P)), "total_seconds": time.perf_counter() - start,
        **point_details(region, cert.best_point), **extra,
    }
    return CertifiedRate(cert.bound, P, details)
