"""Interval arithmetic over CasADi SX functions (docs/theory.md §4.3).

:class:`IntervalFunction` walks the instruction list of a CasADi SX
``Function`` once and then evaluates it over many boxes at a time: every
register holds a lower bound, an upper bound and a flag saying whether the
operation is defined on the whole box, each an array with one entry per box.
The result encloses every value the function takes at the points of each box:
``lo[b, j] ≤ f_j(z) ≤ hi[b, j]`` for all ``z`` in box ``b``.

Rounding
--------
* ``+ − * / sqrt`` and ``sq`` are correctly rounded in IEEE 754, so moving each
  computed bound one ulp outwards (``np.nextafter``) encloses the exact result.
* ``neg``, ``twice``, ``fabs``, ``fmin``, ``fmax``, ``sign``, ``floor``,
  ``ceil``, comparisons and constants are exact.

Closed enclosures of the operations that jump
---------------------------------------------
``sign``, the comparisons, ``floor``, ``ceil`` and the truth value of a
register (``not``, ``and``, ``or``, ``if_else``) are enclosed over the *closure*
of their graph: every value the operation takes at points of the box, and every
limit of its values at points converging to a point of the box, from anywhere.
So ``sign`` over ``[0, 1]`` is ``[−1, 1]``, and ``x < y`` is undecided where the
two touch. Every register then encloses the limits of its values as well, which
is what a derivative needs: the derivative of a piecewise smooth function
(``sign`` is the derivative of ``fabs``) enclosed this way contains its Clarke
generalised gradient at every point of the box, boundary points included
(docs/theory.md §4.3). For values alone the enclosure is only wider.
* The library functions (``exp``, ``log``, ``sin``, ``cos``, ``tan``, ``asin``,
  ``acos``, ``atan``, ``atan2``, ``sinh``, ``cosh``, ``tanh``, ``pow``) are not
  correctly rounded; their bounds are moved out by the relative tolerance
  :data:`LIBM_RELATIVE` (about 4000 ulps; numpy's functions are within a few
  ulps) and one more ulp.

Domains
-------
Where an operation may be undefined on a box (``sqrt`` or ``log`` of an
interval reaching below its domain, ``asin``/``acos`` outside [−1, 1], a
division by an interval containing zero, ``tan`` across a pole, ``pow`` of a
base that may be negative with a non-integer exponent) the flag is cleared,
and every output that depends on it is returned as ``(−inf, +inf)`` for that
box: no claim is made.

Only nonzeros are evaluated: a function's inputs are its inputs' nonzeros
concatenated in order (``n_in`` values), its outputs likewise (``n_out``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

#: Relative widening of the bounds of library (not correctly rounded) functions, 2^-40 ≈ 9.1e-13.
LIBM_RELATIVE = 2.0 ** -40

#: Absolute widening of the same, for results at or below the normal range (2^-1000).
LIBM_ABSOLUTE = 2.0 ** -1000

_INF = np.inf
_MAX = float(np.finfo(float).max)
_HALF_PI_UP = float(np.nextafter(np.pi / 2, np.inf))
_PI_UP = float(np.nextafter(np.pi, np.inf))

#: Operations whose value jumps somewhere: a function using any of them may be discontinuous.
DISCONTINUOUS = frozenset({ca.OP_SIGN, ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_NOT, ca.OP_AND,
                           ca.OP_OR, ca.OP_IF_ELSE_ZERO, ca.OP_FLOOR, ca.OP_CEIL, ca.OP_ATAN2})

#: Operations that are not differentiable everywhere: the discontinuous ones and the kinks of ``fabs``,
#: ``fmin`` and ``fmax``. CasADi's derivative of a jump is a structural zero, so a function's
#: derivative proves nothing about how it depends on an input that reaches one of these.
NONSMOOTH = DISCONTINUOUS | frozenset({ca.OP_FABS, ca.OP_FMIN, ca.OP_FMAX})


def _down(a: np.ndarray) -> np.ndarray:
    return np.nextafter(a, -_INF)


def _up(a: np.ndarray) -> np.ndarray:
    return np.nextafter(a, _INF)


def _libm(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward widening of the bounds computed by a library function."""
    return (_down(lo - (np.abs(lo) * LIBM_RELATIVE + LIBM_ABSOLUTE)),
            _up(hi + (np.abs(hi) * LIBM_RELATIVE + LIBM_ABSOLUTE)))


def _hull(*values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    stack = np.stack(values)
    return stack.min(axis=0), stack.max(axis=0)


@dataclass
class _Register:
    """Bounds (k,) and a definedness flag (k,) of one work register."""

    lo: np.ndarray
    hi: np.ndarray
    ok: np.ndarray


def _periodic_extrema(lo: np.ndarray, hi: np.ndarray, phase: float) -> tuple[np.ndarray, np.ndarray]:
    """Whether ``[lo, hi]`` may contain a point ``phase + kπ`` with k even (first) or odd (second).

    The test is widened by a relative 1e-9 so that rounding of ``x/π`` can only
    report an extremum that is not there (which widens the result), never miss one.
    """
    a = (lo - phase) / np.pi
    b = (hi - phase) / np.pi
    k_lo = np.ceil(a - 1e-9 * (1.0 + np.abs(a)))
    k_hi = np.floor(b + 1e-9 * (1.0 + np.abs(b)))
    many = ~(k_hi - k_lo < 1)  # two or more candidates (also inf and nan)
    one = k_hi == k_lo
    even = one & (np.mod(k_lo, 2) == 0)
    odd = one & (np.mod(k_lo, 2) == 1)
    return many | even, many | odd


def _cos_like(r: _Register, f, phase: float) -> tuple[np.ndarray, np.ndarray]:
    """Range of ``f`` = cos (phase 0) or sin (phase π/2): maxima at phase + 2kπ, minima at phase + (2k+1)π."""
    a, b = f(r.lo), f(r.hi)
    lo, hi = _libm(np.minimum(a, b), np.maximum(a, b))
    has_max, has_min = _periodic_extrema(r.lo, r.hi, phase)
    hi = np.where(has_max, 1.0, np.minimum(hi, 1.0))
    lo = np.where(has_min, -1.0, np.maximum(lo, -1.0))
    return lo, hi


def _monotone(f, r: _Register, lower: float = -_INF, upper: float = _INF, decreasing: bool = False):
    a, b = f(r.lo), f(r.hi)
    if decreasing:
        a, b = b, a
    lo, hi = _libm(a, b)
    return np.maximum(lo, lower), np.minimum(hi, upper)


def _mul(a_lo, a_hi, b_lo, b_hi) -> tuple[np.ndarray, np.ndarray]:
    """Hull of the four end-point products.

    A product 0·∞ (NaN) is skipped by fmin/fmax: with a 0 end point and the
    other factor unbounded, another product is 0 or ±∞ already, and where all
    four are NaN the result is NaN, which the caller turns into (−∞, ∞).
    """
    p1, p2, p3, p4 = a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi
    return (_down(np.fmin(np.fmin(p1, p2), np.fmin(p3, p4))),
            _up(np.fmax(np.fmax(p1, p2), np.fmax(p3, p4))))


def _scale(r: _Register, c: float) -> _Register:
    """``c · r`` for a constant c (correctly rounded, one ulp outwards; exactly 0 for c = 0)."""
    if c == 0:
        zero = np.zeros_like(r.lo)
        return _Register(zero, zero, r.ok)
    a, b = r.lo * c, r.hi * c
    return _Register(_down(a), _up(b), r.ok) if c > 0 else _Register(_down(b), _up(a), r.ok)


def _integer_power(r: _Register, n: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x**n`` for an integer n (exact rules for the sign; library rounding)."""
    a, b = np.power(r.lo, n), np.power(r.hi, n)
    straddle = (r.lo < 0) & (r.hi > 0)
    ok = r.ok & ~(straddle | (r.lo == 0) | (r.hi == 0)) if n < 0 else r.ok.copy()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    if n > 0 and n % 2 == 0:
        lo = np.where(straddle, 0.0, lo)
    lo, hi = _libm(lo, hi)
    if n > 0 and n % 2 == 0:
        lo = np.maximum(lo, 0.0)
    return lo, hi, ok


def _power(base: _Register, expo: _Register) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``base**expo``: integer exponents by :func:`_integer_power`, otherwise on base ≥ 0 by corners.

    For a base in (0, ∞), x**y is monotone in x for fixed y and in y for fixed
    x, so its extremes over a box are at the corners; a base reaching 0 is
    allowed for positive exponents (the limit 0), and a negative base only
    with a fixed integer exponent.
    """
    fixed = expo.lo == expo.hi
    if expo.lo.size and np.all(fixed) and np.all(expo.lo == expo.lo[0]) and float(expo.lo[0]).is_integer():
        lo, hi, ok = _integer_power(base, float(expo.lo[0]))
        return lo, hi, ok & expo.ok
    ok = base.ok & expo.ok & ((base.lo > 0) | ((base.lo == 0) & (expo.lo > 0)))
    corners = [np.power(x, y) for x in (base.lo, base.hi) for y in (expo.lo, expo.hi)]
    lo, hi = _libm(*_hull(*corners))
    return np.maximum(lo, 0.0), hi, ok


def _atan2(y: _Register, x: _Register) -> tuple[np.ndarray, np.ndarray]:
    """Range of ``atan2(y, x)``: [−π, π] if the box meets the origin or the cut x < 0, y = 0; else its corners.

    Away from the origin and the cut, ∂/∂x has the sign of −y and ∂/∂y that of x;
    over such a box one of the two keeps its sign, so the extremes are at corners.
    """
    full = (x.lo < 0) & (y.lo <= 0) & (y.hi >= 0) | (x.lo <= 0) & (x.hi >= 0) & (y.lo <= 0) & (y.hi >= 0)
    lo, hi = _libm(*_hull(*[np.arctan2(b, a) for a in (x.lo, x.hi) for b in (y.lo, y.hi)]))
    return np.where(full, -_PI_UP, np.maximum(lo, -_PI_UP)), np.where(full, _PI_UP, np.minimum(hi, _PI_UP))


def _truth(r: _Register) -> tuple[np.ndarray, np.ndarray]:
    """Closed 0/1 interval of ``r != 0``: undecided wherever r may be 0 (1 is a limit there)."""
    surely = (r.lo > 0) | (r.hi < 0)
    return np.where(surely, 1.0, 0.0), np.ones_like(r.lo)


def _comparison(op: int, a: _Register, b: _Register) -> tuple[np.ndarray, np.ndarray]:
    """Closed 0/1 interval of ``a < b``, ``a <= b``, ``a == b`` or ``a != b`` over the box.

    Decided only where the two are strictly apart; where they may touch, both
    values are limits of the comparison.
    """
    below, above = a.hi < b.lo, a.lo > b.hi
    if op in (ca.OP_LT, ca.OP_LE):
        yes, no = below, above
    else:
        apart = below | above
        yes, no = (np.zeros_like(apart), apart) if op == ca.OP_EQ else (apart, np.zeros_like(apart))
    return np.where(yes, 1.0, 0.0), np.where(no, 0.0, 1.0)


_NAMES = {getattr(ca, name): name[3:].lower() for name in dir(ca) if name.startswith("OP_")}

#: One-argument library functions: (numpy function, lower and upper clip of the range, decreasing).
_MONOTONE = {
    ca.OP_EXP: (np.exp, 0.0, _INF, False),
    ca.OP_SINH: (np.sinh, -_INF, _INF, False),
    ca.OP_TANH: (np.tanh, -1.0, 1.0, False),
    ca.OP_ATAN: (np.arctan, -_HALF_PI_UP, _HALF_PI_UP, False),
    ca.OP_ASIN: (np.arcsin, -_HALF_PI_UP, _HALF_PI_UP, False),
    ca.OP_ACOS: (np.arccos, 0.0, _PI_UP, True),
    ca.OP_LOG: (np.log, -_INF, _INF, False),
    ca.OP_TAN: (np.tan, -_INF, _INF, False),
}

_UNARY = frozenset({ca.OP_ASSIGN, ca.OP_NEG, ca.OP_TWICE, ca.OP_SQ, ca.OP_SQRT, ca.OP_INV, ca.OP_FABS,
                    ca.OP_SIGN, ca.OP_FLOOR, ca.OP_CEIL, ca.OP_COS, ca.OP_SIN, ca.OP_COSH, ca.OP_NOT,
                    *_MONOTONE})
_BINARY = frozenset({ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_DIV, ca.OP_FMIN, ca.OP_FMAX, ca.OP_POW,
                     ca.OP_CONSTPOW, ca.OP_ATAN2, ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_AND,
                     ca.OP_OR, ca.OP_IF_ELSE_ZERO})

#: Internal code of a multiplication by a constant (one operand an ``OP_CONST`` register).
_SCALE = -1

#: Every operation :class:`IntervalFunction` evaluates.
SUPPORTED = frozenset({ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST}) | _UNARY | _BINARY


def _unary(op: int, r: _Register) -> _Register:
    ok = r.ok
    lo, hi = r.lo, r.hi
    if op == ca.OP_ASSIGN:
        pass
    elif op == ca.OP_NEG:
        lo, hi = -r.hi, -r.lo
    elif op == ca.OP_TWICE:
        lo, hi = 2.0 * r.lo, 2.0 * r.hi
    elif op == ca.OP_SQ:
        a, b = r.lo * r.lo, r.hi * r.hi
        lo = np.where((r.lo < 0) & (r.hi > 0), 0.0, _down(np.minimum(a, b)))
        hi = _up(np.maximum(a, b))
    elif op == ca.OP_SQRT:
        ok = ok & (r.lo >= 0)
        lo, hi = _down(np.sqrt(np.maximum(r.lo, 0.0))), _up(np.sqrt(np.maximum(r.hi, 0.0)))
        lo = np.maximum(lo, 0.0)
    elif op == ca.OP_INV:
        ok = ok & ((r.lo > 0) | (r.hi < 0))
        lo, hi = _down(1.0 / r.hi), _up(1.0 / r.lo)
    elif op == ca.OP_FABS:
        lo = np.where(r.lo >= 0, r.lo, np.where(r.hi <= 0, -r.hi, 0.0))
        hi = np.maximum(np.abs(r.lo), np.abs(r.hi))
    elif op == ca.OP_SIGN:  # closed: −1 and 1 are limits of sign at 0
        lo, hi = np.where(r.lo > 0, 1.0, -1.0), np.where(r.hi < 0, -1.0, 1.0)
    elif op == ca.OP_FLOOR:  # closed: floor(k) − 1 is a limit of floor at an integer k
        lo, hi = np.ceil(r.lo) - 1.0, np.floor(r.hi)
    elif op == ca.OP_CEIL:  # closed: ceil(k) + 1 is a limit of ceil at an integer k
        lo, hi = np.ceil(r.lo), np.floor(r.hi) + 1.0
    elif op == ca.OP_NOT:
        t_lo, t_hi = _truth(r)
        lo, hi = 1.0 - t_hi, 1.0 - t_lo
    elif op == ca.OP_COS:
        lo, hi = _cos_like(r, np.cos, 0.0)
    elif op == ca.OP_SIN:
        lo, hi = _cos_like(r, np.sin, np.pi / 2)
    elif op == ca.OP_COSH:
        a, b = np.cosh(r.lo), np.cosh(r.hi)
        lo, hi = _libm(np.where((r.lo < 0) & (r.hi > 0), 1.0, np.minimum(a, b)), np.maximum(a, b))
        lo = np.maximum(lo, 1.0)
    else:
        f, lower, upper, decreasing = _MONOTONE[op]
        if op == ca.OP_LOG:
            ok = ok & (r.lo > 0)
        elif op in (ca.OP_ASIN, ca.OP_ACOS):
            ok = ok & (r.lo >= -1) & (r.hi <= 1)
        elif op == ca.OP_TAN:
            pole_even, pole_odd = _periodic_extrema(r.lo, r.hi, np.pi / 2)
            ok = ok & ~(pole_even | pole_odd)
        lo, hi = _monotone(f, r, lower, upper, decreasing)
    return _Register(lo, hi, ok)


def _binary(op: int, a: _Register, b: _Register) -> _Register:
    ok = a.ok & b.ok
    if op == ca.OP_ADD:
        lo, hi = _down(a.lo + b.lo), _up(a.hi + b.hi)
    elif op == ca.OP_SUB:
        lo, hi = _down(a.lo - b.hi), _up(a.hi - b.lo)
    elif op == ca.OP_MUL:
        lo, hi = _mul(a.lo, a.hi, b.lo, b.hi)
    elif op == ca.OP_DIV:
        ok = ok & ((b.lo > 0) | (b.hi < 0))
        lo, hi = _hull(a.lo / b.lo, a.lo / b.hi, a.hi / b.lo, a.hi / b.hi)
        lo, hi = _down(lo), _up(hi)
    elif op == ca.OP_FMIN:
        lo, hi = np.minimum(a.lo, b.lo), np.minimum(a.hi, b.hi)
    elif op == ca.OP_FMAX:
        lo, hi = np.maximum(a.lo, b.lo), np.maximum(a.hi, b.hi)
    elif op in (ca.OP_POW, ca.OP_CONSTPOW):
        lo, hi, ok = _power(a, b)
    elif op == ca.OP_ATAN2:
        lo, hi = _atan2(a, b)
    elif op in (ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE):
        lo, hi = _comparison(op, a, b)
    elif op in (ca.OP_AND, ca.OP_OR):
        (a_lo, a_hi), (b_lo, b_hi) = _truth(a), _truth(b)
        lo, hi = (np.minimum(a_lo, b_lo), np.minimum(a_hi, b_hi)) if op == ca.OP_AND else \
            (np.maximum(a_lo, b_lo), np.maximum(a_hi, b_hi))
    else:  # OP_IF_ELSE_ZERO: b where a != 0, else 0
        t_lo, t_hi = _truth(a)
        lo = np.where(t_lo == 1, b.lo, np.where(t_hi == 0, 0.0, np.minimum(b.lo, 0.0)))
        hi = np.where(t_lo == 1, b.hi, np.where(t_hi == 0, 0.0, np.maximum(b.hi, 0.0)))
    return _Register(lo, hi, ok)


def _may_jump(op: int, args: list[_Register]) -> np.ndarray:
    """Whether a discontinuous operation may take two different values over each box (k,), from its arguments."""
    varies = np.zeros_like(args[0].ok)
    for a in args:
        varies |= a.lo < a.hi
    if op == ca.OP_ATAN2:
        y, x = args
        return varies & (x.lo <= 0) & (y.lo <= 0) & (y.hi >= 0)
    if op == ca.OP_IF_ELSE_ZERO:
        t_lo, _ = _truth(args[0])
        return (args[0].lo < args[0].hi) & (t_lo == 0)
    if op in _UNARY:
        r = _unary(op, args[0])
    else:
        r = _binary(op, *args)
    return varies & (r.lo < r.hi)


class IntervalFunction:
    """Interval extension of a CasADi Function, evaluated over many boxes at once.

    Parameters
    ----------
    function : casadi.Function
        An SX function; an MX function is expanded to SX first (it must
        contain no calls that cannot be expanded).

    Attributes
    ----------
    n_in, n_out : int
        Number of input and output nonzeros (all inputs, then all outputs, concatenated).
    depends : ndarray of bool, shape (n_out, n_in)
        ``depends[j, i]``: output nonzero j is computed from input nonzero i.
    continuous : bool
        False when an operation that can jump (sign, comparisons, ``if_else``,
        ``floor``, ``ceil``, ``atan2``'s cut) is used: then a derivative of the
        function does not bound its differences (no mean-value form).
    nonsmooth_inputs : ndarray of bool, shape (n_in,)
        Input nonzeros that reach an argument of a :data:`NONSMOOTH` operation:
        the function may have a kink or a jump along them, so CasADi's
        structural derivative says nothing about how it depends on them.

    Raises
    ------
    ValueError
        For an operation that is not supported, named in the message.
    """

    def __init__(self, function: ca.Function) -> None:
        if not function.is_a("SXFunction"):
            function = function.expand()
        self.function = function
        self._in_offset = np.cumsum([0] + [function.nnz_in(i) for i in range(function.n_in())])
        self._out_offset = np.cumsum([0] + [function.nnz_out(i) for i in range(function.n_out())])
        self.n_in = int(self._in_offset[-1])
        self.n_out = int(self._out_offset[-1])
        self._program: list[tuple[int, tuple[int, ...], int, float]] = []
        deps: dict[int, int] = {}
        constant: dict[int, float] = {}  # registers holding a constant, by value
        depends = np.zeros((self.n_out, self.n_in), bool)
        nonsmooth = 0  # inputs reaching a non-smooth operation, as a bit mask
        #: Position in the program, operation and input mask of every operation that can jump.
        self._jumps: list[tuple[int, int, int]] = []
        used: set[int] = set()
        for k in range(function.n_instructions()):
            op = function.instruction_id(k)
            if op not in SUPPORTED:
                raise ValueError(f"interval arithmetic does not support the CasADi operation "
                                 f"'{_NAMES.get(op, op)}' (in {function.name()})")
            args = tuple(int(i) for i in function.instruction_input(k))
            out = tuple(int(i) for i in function.instruction_output(k))
            used.add(op)
            if op == ca.OP_INPUT:
                flat = int(self._in_offset[args[0]]) + args[1]
                self._program.append((op, (flat,), out[0], 0.0))
                deps[out[0]] = 1 << flat
            elif op == ca.OP_OUTPUT:
                flat = int(self._out_offset[out[0]]) + out[1]
                self._program.append((op, args, flat, 0.0))
                mask = deps[args[0]]
                depends[flat] = [(mask >> i) & 1 for i in range(self.n_in)]
            elif op == ca.OP_CONST:
                self._program.append((op, (), out[0], float(function.instruction_constant(k))))
                deps[out[0]] = 0
            else:
                fixed = [a for a in args if a in constant]
                if op == ca.OP_MUL and len(fixed) == 1:
                    other = args[1] if args[0] == fixed[0] else args[0]
                    self._program.append((_SCALE, (other,), out[0], constant[fixed[0]]))
                else:
                    self._program.append((op, args, out[0], 0.0))
                mask = 0
                for a in args:
                    mask |= deps[a]
                deps[out[0]] = mask
                if op in NONSMOOTH:
                    nonsmooth |= mask
                if op in DISCONTINUOUS:
                    self._jumps.append((len(self._program) - 1, op, mask))
            if op == ca.OP_CONST:
                constant[out[0]] = float(function.instruction_constant(k))
            elif op != ca.OP_OUTPUT:
                constant.pop(out[0], None)
        self.depends = depends
        self.continuous = not (used & DISCONTINUOUS)
        self.nonsmooth_inputs = np.array([(nonsmooth >> i) & 1 == 1 for i in range(self.n_in)], bool)

    def __call__(self, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Enclosure of the outputs over boxes.

        Parameters
        ----------
        lower, upper : ndarray, shape (k, n_in) or (n_in,)
            Corners of k boxes (``lower ≤ upper``; infinite bounds allowed).

        Returns
        -------
        (lo, hi) : ndarray, shape (k, n_out) or (n_out,)
            Bounds of every output nonzero over each box; ``(−inf, inf)`` where
            an operation may be undefined on the box.
        """
        lower = np.asarray(lower, float)
        single = lower.ndim == 1
        lo_out, hi_out, _ = self._evaluate(lower, upper)
        if single:
            return lo_out[0], hi_out[0]
        return lo_out, hi_out

    def may_jump(self, lower: np.ndarray, upper: np.ndarray,
                 inputs: np.ndarray | None = None) -> tuple[np.ndarray, tuple[str, ...]]:
        """Where an operation that can jump may jump inside a box.

        Parameters
        ----------
        lower, upper : ndarray, shape (k, n_in) or (n_in,)
            Corners of k boxes.
        inputs : ndarray of bool, shape (n_in,), optional
            Only operations whose arguments depend on one of these inputs count (default: all).

        Returns
        -------
        jumps : ndarray of bool, shape (k,)
            False only where every such operation is provably constant on the box
            (``sign``, comparisons, ``floor``, ``ceil``, truth values: its closed
            enclosure is a single value, or its arguments are; ``if_else``: the
            condition is decided; ``atan2(y, x)``: the box stays off its cut
            ``x ≤ 0, y = 0``). True where one may jump.
        names : tuple of str
            The operations that may jump in some box, e.g. ``('atan2',)``.
        """
        watch = np.ones(self.n_in, bool) if inputs is None else np.asarray(inputs, bool)
        mask = sum(1 << i for i in np.flatnonzero(watch))
        _, _, jumps = self._evaluate(np.asarray(lower, float), upper, [j for j in self._jumps if j[2] & mask])
        names = tuple(sorted({_NAMES.get(op, str(op)) for op, jumped in jumps.items() if jumped.any()}))
        total = np.zeros(np.atleast_2d(lower).shape[0], bool)
        for jumped in jumps.values():
            total |= jumped
        return total, names

    def _evaluate(self, lower: np.ndarray, upper: np.ndarray,
                  watch: list[tuple[int, int, int]] = ()) -> tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]]:
        """Output bounds (k, n_out) twice, and per watched operation where it may jump (k,)."""
        upper = np.asarray(upper, float)
        lower, upper = np.atleast_2d(lower), np.atleast_2d(upper)
        if lower.shape != upper.shape or lower.shape[1] != self.n_in:
            raise ValueError(f"expected lower and upper of shape (k, {self.n_in}), found {lower.shape} and {upper.shape}")
        if np.any(np.isnan(lower)) or np.any(np.isnan(upper)) or np.any(lower > upper):
            raise ValueError("every corner must be a number and every lower corner at most the upper one")
        k = lower.shape[0]
        true = np.ones(k, bool)
        lo_out = np.full((k, self.n_out), -_INF)
        hi_out = np.full((k, self.n_out), _INF)
        watched = {position: op for position, op, _ in watch}
        jumps = {op: np.zeros(k, bool) for op in watched.values()}
        w: dict[int, _Register] = {}
        with np.errstate(all="ignore"):
            for position, (op, args, out, value) in enumerate(self._program):
                if position in watched:
                    jumps[op] |= _may_jump(op, [w[a] for a in args])
                if op == ca.OP_INPUT:
                    w[out] = _Register(lower[:, args[0]], upper[:, args[0]], true)
                elif op == ca.OP_CONST:
                    w[out] = _Register(np.full(k, value), np.full(k, value), true)
                elif op == ca.OP_OUTPUT:
                    r = w[args[0]]
                    lo_out[:, out] = np.where(r.ok, r.lo, -_INF)
                    hi_out[:, out] = np.where(r.ok, r.hi, _INF)
                else:
                    if op == _SCALE:
                        r = _scale(w[args[0]], value)
                    elif op in _UNARY:
                        r = _unary(op, w[args[0]])
                    else:
                        r = _binary(op, w[args[0]], w[args[1]])
                    # A defined value is a finite real: a NaN bound says nothing (fmax/fmin turn it into ∓∞),
                    # an overflowed one is the largest float.
                    r.lo = np.fmax(np.minimum(r.lo, _MAX), -_INF)
                    r.hi = np.fmin(np.maximum(r.hi, -_MAX), _INF)
                    w[out] = r
        return lo_out, hi_out, jumps

    def dense(self, values: np.ndarray, output: int = 0) -> np.ndarray:
        """Nonzeros of output ``output`` (k, n_out) scattered into dense matrices (k, rows, cols).

        Structural zeros are exact zeros.
        """
        values = np.atleast_2d(values)
        sp = self.function.sparsity_out(output)
        rows, cols = sp.get_triplet()
        out = np.zeros((values.shape[0], sp.size1(), sp.size2()))
        a, b = int(self._out_offset[output]), int(self._out_offset[output + 1])
        out[:, rows, cols] = values[:, a:b]
        return out

    def depends_on(self, output: int = 0) -> np.ndarray:
        """Input nonzeros (bool, n_in) that output ``output`` depends on."""
        a, b = int(self._out_offset[output]), int(self._out_offset[output + 1])
        return self.depends[a:b].any(axis=0)


def enclose(function: ca.Function, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of a CasADi function's outputs over boxes of its inputs.

    Parameters
    ----------
    function : casadi.Function
        SX function (MX functions are expanded), inputs and outputs taken as
        their nonzeros concatenated in order.
    lower, upper : ndarray, shape (k, n_in) or (n_in,)
        Corners of the boxes.

    Returns
    -------
    (lo, hi) : ndarray, shape (k, n_out) or (n_out,)
        ``lo ≤ f(z) ≤ hi`` for every z in each box (outward rounded); ``(−inf, inf)``
        where the function may be undefined on the box.

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x")
    >>> lo, hi = enclose(ca.Function("f", [x], [ca.sin(x)]), [0.0], [np.pi])
    >>> bool(lo[0] <= 0.0 and hi[0] >= 1.0)
    True
    """
    return IntervalFunction(function)(lower, upper)


def norm_bound(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Upper bound of the Euclidean norm of every vector with entries in ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : ndarray, shape (..., d)
        Entry bounds, e.g. from :func:`enclose`.

    Returns
    -------
    ndarray, shape (...)
        ``sqrt(Σ_i max(|lo_i|, |hi_i|)²)``, raised by a relative ``2(d + 2)ε`` and one
        ulp for the rounding of the sum and the square root.
    """
    m = np.maximum(np.abs(lo), np.abs(hi))
    d = m.shape[-1]
    eps = float(np.finfo(float).eps)
    return np.nextafter(np.sqrt(np.sum(m * m, axis=-1)) * (1 + 2 * (d + 2) * eps), np.inf)
