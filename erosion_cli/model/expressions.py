"""Safe arithmetic expressions for user-defined models and feedback laws.

A scenario may define a model by one expression per state derivative and a
feedback law by one expression per input. This module turns such a string into
an immutable expression tree with a small hand-written recursive-descent
parser; nothing read from a file is ever passed to ``eval``, ``exec``,
``compile`` or Python's ``ast``. Trees are compiled into a straight-line
:class:`Program` (common subexpressions computed once) that runs against a math
namespace (``NumpyOps`` or ``CasadiOps`` of :mod:`erosion_cli.model.models`), so one
tree gives both the CasADi expression of the optimal control problem and the
vectorised numpy function of Monte Carlo.

Grammar (whitespace is ignored)::

    expression := sum END
    sum        := product (('+' | '-') product)*
    product    := unary (('*' | '/') unary)*
    unary      := ('-' | '+') unary | power
    power      := atom (('^' | '**') unary)?          # right-associative
    atom       := NUMBER | NAME | FUNCTION '(' sum (',' sum)* ')' | '(' sum ')'

so ``2^3^2 = 512``, ``-2^2 = -4``, ``2^-1 = 0.5`` and ``1-2-3 = -4``. Numbers
are decimal (``3``, ``0.5``, ``.5``, ``1e-3``, ``2.5E+2``); names are ASCII
identifiers; the functions are those of :data:`FUNCTIONS` and the named
constants those of :data:`CONSTANTS`. There is no attribute access, no
indexing, no string, no comparison and no call of anything else.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Collection, Mapping, Sequence, Union

#: Whitelisted functions: name -> number of arguments. Each is an attribute of
#: the same name of the math namespaces (``abs`` is ``fabs``, ``min``/``max``
#: are ``fmin``/``fmax`` in CasADi; ``atan2(y, x)`` is the angle of (x, y)).
FUNCTIONS: dict[str, int] = {
    "sin": 1, "cos": 1, "tan": 1, "asin": 1, "acos": 1, "atan": 1,
    "sinh": 1, "cosh": 1, "tanh": 1, "exp": 1, "log": 1, "sqrt": 1, "abs": 1,
    "atan2": 2, "min": 2, "max": 2,
}

#: Named constants.
CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e}

#: Names that may not be used for states, inputs or parameters.
RESERVED = frozenset(FUNCTIONS) | frozenset(CONSTANTS)

#: Longest accepted expression, characters (this also bounds the height of the
#: tree, hence the depth of the recursion that compiles it).
MAX_LENGTH = 1000

#: Deepest accepted nesting of parentheses, unary signs and powers.
MAX_DEPTH = 100

IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z", re.ASCII)


class ParseError(ValueError):
    """An expression that cannot be parsed or names something not allowed.

    Parameters
    ----------
    reason : str
        What was found and what was expected.
    text : str
        The expression.
    column : int
        1-based column of the offending character in ``text``.

    Notes
    -----
    ``str(error)`` is ``"<reason> (column <k>)"`` followed by two indented
    lines: the expression and a caret under column ``k``.
    """

    def __init__(self, reason: str, text: str, column: int) -> None:
        self.reason = reason
        self.text = text
        self.column = column
        shown = re.sub(r"\s", " ", text)  # one character per column, on one line
        super().__init__(f"{reason} (column {column})\n    {shown}\n    {' ' * (column - 1)}^")


# ------------------------------------------------------------------------ tree
@dataclass(frozen=True)
class Number:
    """A numeric literal or a named constant (already replaced by its value)."""

    value: float
    column: int


@dataclass(frozen=True)
class Name:
    """A variable: a state, an input, a reference ``ref_<state>`` or a parameter."""

    name: str
    column: int


@dataclass(frozen=True)
class Unary:
    """``-operand`` or ``+operand``."""

    op: str
    operand: "Node"
    column: int


@dataclass(frozen=True)
class Binary:
    """``left op right`` with ``op`` one of ``+ - * / ^`` (``**`` is stored as ``^``)."""

    op: str
    left: "Node"
    right: "Node"
    column: int


@dataclass(frozen=True)
class Call:
    """A call of a whitelisted function."""

    function: str
    arguments: tuple["Node", ...]
    column: int


Node = Union[Number, Name, Unary, Binary, Call]


@dataclass(frozen=True)
class Expression:
    """A parsed expression.

    Attributes
    ----------
    text : str
        The source text.
    tree : Node
        Its expression tree.
    names : frozenset of str
        The variables it reads.
    """

    text: str
    tree: Node
    names: frozenset[str]


# ------------------------------------------------------------------- tokenizer
@dataclass(frozen=True)
class _Token:
    kind: str  # 'number', 'name', 'op', 'end'
    text: str
    column: int


_NUMBER = re.compile(r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*", re.ASCII)
_OPERATORS = ("**", "+", "-", "*", "/", "^", "(", ")", ",")
_HINTS = {
    ".": " (attribute access is not allowed)",
    "[": " (indexing is not allowed)",
    "'": " (strings are not allowed)",
    '"': " (strings are not allowed)",
    "=": " (comparisons and assignments are not allowed)",
    "<": " (comparisons are not allowed)",
    ">": " (comparisons are not allowed)",
}


def _tokens(text: str) -> list[_Token]:
    out: list[_Token] = []
    i = 0
    while i < len(text):
        ch = text[i]
        if ch.isspace():
            i += 1
            continue
        if (m := _NUMBER.match(text, i)) is not None:
            out.append(_Token("number", m.group(), i + 1))
            i = m.end()
            continue
        if (m := _NAME.match(text, i)) is not None:
            out.append(_Token("name", m.group(), i + 1))
            i = m.end()
            continue
        op = next((o for o in _OPERATORS if text.startswith(o, i)), None)
        if op is None:
            raise ParseError(f"unexpected character {ch!r}{_HINTS.get(ch, '')}", text, i + 1)
        out.append(_Token("op", op, i + 1))
        i += len(op)
    out.append(_Token("end", "", len(text) + 1))
    return out


# ---------------------------------------------------------------------- parser
def _describe(tok: _Token) -> str:
    if tok.kind == "end":
        return "the end of the expression"
    return f"{tok.kind} {tok.text!r}" if tok.kind != "op" else repr(tok.text)


class _Parser:
    """Recursive descent over the token list; one method per grammar rule."""

    def __init__(self, text: str, allowed: Collection[str] | None) -> None:
        self.text = text
        self.allowed = None if allowed is None else frozenset(allowed)
        self.tokens = _tokens(text)
        self.pos = 0
        self.depth = 0
        self.names: set[str] = set()

    def error(self, reason: str, column: int) -> ParseError:
        return ParseError(reason, self.text, column)

    @property
    def tok(self) -> _Token:
        return self.tokens[self.pos]

    def take(self) -> _Token:
        tok = self.tokens[self.pos]
        self.pos += 1
        return tok

    def at(self, *ops: str) -> bool:
        return self.tok.kind == "op" and self.tok.text in ops

    def nest(self, column: int) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise self.error(f"expression nested deeper than {MAX_DEPTH} levels", column)

    def expression(self) -> Node:
        if self.tok.kind == "end":
            raise self.error("empty expression, expected a formula", 1)
        node = self.sum()
        if self.tok.kind != "end":
            what = "')' without a matching '('" if self.at(")") else _describe(self.tok)
            raise self.error(f"expected an operator or the end of the expression, found {what}", self.tok.column)
        return node

    def sum(self) -> Node:
        node = self.product()
        while self.at("+", "-"):
            op = self.take()
            node = Binary(op.text, node, self.product(), op.column)
        return node

    def product(self) -> Node:
        node = self.unary()
        while self.at("*", "/"):
            op = self.take()
            node = Binary(op.text, node, self.unary(), op.column)
        return node

    def unary(self) -> Node:
        if self.at("-", "+"):
            op = self.take()
            self.nest(op.column)
            node: Node = Unary(op.text, self.unary(), op.column)
            self.depth -= 1
            return node
        return self.power()

    def power(self) -> Node:
        base = self.atom()
        if self.at("^", "**"):
            op = self.take()
            self.nest(op.column)
            base = Binary("^", base, self.unary(), op.column)
            self.depth -= 1
        return base

    def atom(self) -> Node:
        tok = self.take()
        if tok.kind == "number":
            value = float(tok.text)
            if not math.isfinite(value):
                raise self.error(f"number {tok.text} is out of range", tok.column)
            return Number(value, tok.column)
        if tok.kind == "name":
            if self.at("("):
                return self.call(tok)
            return self.variable(tok)
        if tok.kind == "op" and tok.text == "(":
            self.nest(tok.column)
            node = self.sum()
            if not self.at(")"):
                raise self.error(f"expected ')' to close the '(' at column {tok.column}, "
                                 f"found {_describe(self.tok)}", self.tok.column)
            self.take()
            self.depth -= 1
            return node
        raise self.error(f"expected a number, a name, a function call or '(', found {_describe(tok)}", tok.column)

    def variable(self, tok: _Token) -> Node:
        if tok.text in CONSTANTS:
            return Number(CONSTANTS[tok.text], tok.column)
        if tok.text in FUNCTIONS:
            raise self.error(f"{tok.text!r} is a function; call it as {tok.text}(...)", tok.column)
        if self.allowed is not None and tok.text not in self.allowed:
            allowed = ", ".join(sorted(self.allowed)) or "none"
            raise self.error(f"unknown name {tok.text!r}; the names allowed here are: {allowed} "
                             f"and the constants {', '.join(CONSTANTS)}", tok.column)
        self.names.add(tok.text)
        return Name(tok.text, tok.column)

    def call(self, tok: _Token) -> Node:
        if tok.text not in FUNCTIONS:
            kind = "a constant" if tok.text in CONSTANTS else "a variable" if (
                self.allowed is not None and tok.text in self.allowed) else "not a known function"
            raise self.error(f"{tok.text!r} is {kind} and cannot be called; the functions are: "
                             f"{', '.join(sorted(FUNCTIONS))}", tok.column)
        opening = self.take()
        self.nest(opening.column)
        arguments = [self.sum()]
        while self.at(","):
            self.take()
            arguments.append(self.sum())
        if not self.at(")"):
            raise self.error(f"expected ',' or ')' in the call of {tok.text} opened at column "
                             f"{opening.column}, found {_describe(self.tok)}", self.tok.column)
        self.take()
        self.depth -= 1
        arity = FUNCTIONS[tok.text]
        if len(arguments) != arity:
            raise self.error(f"{tok.text} takes {arity} argument{'s' if arity > 1 else ''}, "
                             f"found {len(arguments)}", tok.column)
        return Call(tok.text, tuple(arguments), tok.column)


def parse(text: str, allowed: Collection[str] | None = None) -> Expression:
    """Parse an expression.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"v * cos(theta)"``.
    allowed : collection of str, optional
        The variable names it may use; any other name is an error. ``None``
        accepts every identifier that is not a function or a constant.

    Returns
    -------
    Expression

    Raises
    ------
    ParseError
        For a syntax error, a character outside the grammar, an unknown name
        or function, a wrong number of arguments, an expression longer than
        :data:`MAX_LENGTH` or nested deeper than :data:`MAX_DEPTH`.
    """
    if not isinstance(text, str):
        raise TypeError(f"an expression is a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ParseError(f"expression longer than {MAX_LENGTH} characters", text[:60] + "...", 61)
    parser = _Parser(text, allowed)
    tree = parser.expression()
    return Expression(text, tree, frozenset(parser.names))


# ------------------------------------------------------------------ evaluation
#: Attribute of the math namespace implementing each whitelisted function (fixed
#: here, so no text read from a file is ever used to look up an attribute).
_ATTRIBUTES: dict[str, str] = {name: name for name in FUNCTIONS}

_BINARY = {"+": "add", "-": "sub", "*": "mul", "/": "div", "^": "pow"}


@dataclass(frozen=True)
class Program:
    """Expression trees compiled into one straight-line program.

    Identical subexpressions (``cos(theta)`` in several formulas) are computed
    once. Step ``i`` is ``(kind, payload, arguments)``: ``('number', value, ())``,
    ``('name', name, ())``, ``('neg', None, (a,))``, ``('add'|'sub'|'mul'|'div'|'pow',
    None, (a, b))`` or ``('call', function, (a, ...))``, where ``a, b`` index
    earlier steps.

    Attributes
    ----------
    steps : tuple of (str, object, tuple of int)
    outputs : tuple of int
        The step holding the value of each compiled tree.
    """

    steps: tuple[tuple[str, Any, tuple[int, ...]], ...]
    outputs: tuple[int, ...]

    def run(self, env: Mapping[str, Any], ops: Any) -> list:
        """Evaluate the program.

        Parameters
        ----------
        env : mapping
            Value of every name the program reads: numpy arrays of one common
            shape (e.g. (batch,)) or scalars for ``NumpyOps``, CasADi scalars
            (SX or MX) for ``CasadiOps``.
        ops : NumpyOps or CasadiOps
            Math namespace providing ``constant``, ``power`` and every function
            of :data:`FUNCTIONS` under its own name.

        Returns
        -------
        list
            One value per output, with the broadcast shape of the values it
            reads (a constant for an expression that reads none).
        """
        values: list = []
        for kind, payload, args in self.steps:
            if kind == "number":
                values.append(ops.constant(payload))
            elif kind == "name":
                values.append(env[payload])
            elif kind == "neg":
                values.append(-values[args[0]])
            elif kind == "add":
                values.append(values[args[0]] + values[args[1]])
            elif kind == "sub":
                values.append(values[args[0]] - values[args[1]])
            elif kind == "mul":
                values.append(values[args[0]] * values[args[1]])
            elif kind == "div":
                values.append(values[args[0]] / values[args[1]])
            elif kind == "pow":
                values.append(ops.power(values[args[0]], values[args[1]]))
            else:
                values.append(getattr(ops, _ATTRIBUTES[payload])(*(values[a] for a in args)))
        return [values[i] for i in self.outputs]


def compile_program(trees: Sequence[Node], substitutions: Mapping[str, Node] | None = None) -> Program:
    """Compile trees into one :class:`Program`, sharing common subexpressions.

    Parameters
    ----------
    trees : sequence of Node
        The outputs, in order.
    substitutions : mapping of str to Node, optional
        Names that stand for other trees: a :class:`Name` in ``trees`` with a
        key of this mapping is replaced by its tree, which is itself evaluated
        in the program's environment (not substituted again). Used to feed a
        feedback law's values into the dynamics.

    Returns
    -------
    Program
    """
    substitutions = dict(substitutions or {})
    table: dict[tuple, int] = {}
    steps: list[tuple[str, Any, tuple[int, ...]]] = []

    def emit(kind: str, payload: Any, args: tuple[int, ...]) -> int:
        key = (kind, payload, args)
        if key not in table:
            table[key] = len(steps)
            steps.append(key)
        return table[key]

    def visit(node: Node, substitute: bool) -> int:
        if isinstance(node, Number):
            return emit("number", node.value, ())
        if isinstance(node, Name):
            if substitute and node.name in substitutions:
                return visit(substitutions[node.name], False)
            return emit("name", node.name, ())
        if isinstance(node, Unary):
            operand = visit(node.operand, substitute)
            return operand if node.op == "+" else emit("neg", None, (operand,))
        if isinstance(node, Binary):
            return emit(_BINARY[node.op], None, (visit(node.left, substitute), visit(node.right, substitute)))
        return emit("call", node.function, tuple(visit(a, substitute) for a in node.arguments))

    outputs = tuple(visit(tree, True) for tree in trees)
    return Program(tuple(steps), outputs)


def evaluate(node: Node, env: Mapping[str, Any], ops: Any) -> Any:
    """Value of one expression tree (see :meth:`Program.run` for ``env`` and ``ops``)."""
    return compile_program([node]).run(env, ops)[0]


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot name a state, an input or a parameter, or None if it can."""
    if not IDENTIFIER.match(name):
        return f"{name!r} is not a name: expected letters, digits and '_', not starting with a digit"
    if name in RESERVED:
        return f"{name!r} is reserved (a function or a constant)"
    if name.startswith("ref_"):
        return f"{name!r} starts with 'ref_', which is reserved for the references of the states"
    return None
