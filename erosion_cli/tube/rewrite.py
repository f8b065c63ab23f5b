"""The drift and the law rebuilt for interval arithmetic (docs/theory.md §4.3).

The rebuilt expressions are the same real functions as the loop's; only the
way they are written changes, so that interval enclosures of them and of their
derivatives are tighter: exact identities are applied (:data:`IDENTITIES`),
``fmin``/``fmax`` are written with ``fabs`` (:func:`_kink_form`), and the
``sign`` terms of a matrix can be made parameters enumerated at their two
values (:func:`switch_parameters`).
"""

from __future__ import annotations

from typing import Callable

import casadi as ca

from .interval import IntervalFunction
from ..model.models import CasadiOps, ClosedLoop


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
