"""Interval arithmetic over CasADi SX functions (docs/theory.md §4.3).

:class:`IntervalFunction` walks the instruction list of a CasADi SX
``Function`` once and then evaluates it over many boxes at a time: every
register holds a lower bound, an upper bound and a flag saying whether the
operation is defined on the whole box, each an array with one entry per box.
The result encloses every value the function takes at the points of each box:
``lo[b, j] ≤ f_j(z) ≤ hi[b, j]`` for all ``z`` in box ``b``.

The enclosure of each operation (outward rounding, the closed enclosures of the
operations that jump, domains) is :mod:`erosion_cli.tube.interval_ops`'s.

Only nonzeros are evaluated: a function's inputs are its inputs' nonzeros
concatenated in order (``n_in`` values), its outputs likewise (``n_out``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .interval_ops import DISCONTINUOUS, NONSMOOTH, OP_NAMES, SCALE, SUPPORTED, Register, apply, may_jump_at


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
                                 f"'{OP_NAMES.get(op, op)}' (in {function.name()})")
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
                    self._program.append((SCALE, (other,), out[0], constant[fixed[0]]))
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
        names = tuple(sorted({OP_NAMES.get(op, str(op)) for op, jumped in jumps.items() if jumped.any()}))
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
        lo_out = np.full((k, self.n_out), -np.inf)
        hi_out = np.full((k, self.n_out), np.inf)
        watched = {position: op for position, op, _ in watch}
        jumps = {op: np.zeros(k, bool) for op in watched.values()}
        w: dict[int, Register] = {}
        with np.errstate(all="ignore"):
            for position, (op, args, out, value) in enumerate(self._program):
                if position in watched:
                    jumps[op] |= may_jump_at(op, [w[a] for a in args])
                if op == ca.OP_INPUT:
                    w[out] = Register(lower[:, args[0]], upper[:, args[0]], true)
                elif op == ca.OP_CONST:
                    w[out] = Register(np.full(k, value), np.full(k, value), true)
                elif op == ca.OP_OUTPUT:
                    r = w[args[0]]
                    lo_out[:, out] = np.where(r.ok, r.lo, -np.inf)
                    hi_out[:, out] = np.where(r.ok, r.hi, np.inf)
                else:
                    w[out] = apply(op, [w[a] for a in args], value)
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
