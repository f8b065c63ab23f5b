"""Exceptions that the command-line layer turns into messages and exit codes.

Every error a user can cause carries enough context to be printed as one or a
few lines on stderr, without a traceback.
"""

from __future__ import annotations


class ErosionError(Exception):
    """Base class of all errors that are reported to the user as a message."""

    exit_code = 1

    def messages(self) -> list[str]:
        """The report, one entry per problem (an entry may span lines)."""
        return [str(self)]


class InputError(ErosionError):
    """Bad input: a scenario or result file that cannot be used (exit code 2).

    Parameters
    ----------
    file : str
        The file the problem is in.
    message : str
        What was found and what was expected.
    field : str, optional
        Dotted path of the offending field, e.g. ``obstacles[2].radius``.
    line, column : int, optional
        1-based position in the file where known.
    """

    exit_code = 2

    def __init__(
        self,
        file: str,
        message: str,
        field: str | None = None,
        line: int | None = None,
        column: int | None = None,
    ) -> None:
        self.file = str(file)
        self.message = message
        self.field = field
        self.line = line
        self.column = column
        super().__init__(self.render())

    def render(self) -> str:
        """One-line ``file:line:column: field: message`` rendering."""
        where = self.file
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        if self.field:
            return f"{where}: {self.field}: {self.message}"
        return f"{where}: {self.message}"


class InputErrors(InputError):
    """Several problems in one input, reported together, one per line (exit code 2).

    Its ``file``, ``message``, ``field``, ``line`` and ``column`` are those of the first problem.

    Parameters
    ----------
    problems : list of InputError
        At least two, in the order they are reported.
    """

    #: How many problems are printed; the rest are counted.
    limit = 20

    def __init__(self, problems: list[InputError]) -> None:
        self.problems = tuple(problems)
        first = self.problems[0]
        super().__init__(first.file, first.message, first.field, first.line, first.column)

    def messages(self) -> list[str]:
        """One ``file:line:column: field: message`` entry per problem, the first :attr:`limit` of them."""
        out = [p.render() for p in self.problems[: self.limit]]
        if len(self.problems) > self.limit:
            out.append(f"{self.file}: ... and {len(self.problems) - self.limit} more problems")
        return out

    def render(self) -> str:
        """The entries of :meth:`messages`, one per line."""
        return "\n".join(self.messages())


def combine(problems: list[InputError]) -> InputError:
    """One error for all problems of an input, in the order of their position in the file.

    Parameters
    ----------
    problems : list of InputError
        At least one.

    Returns
    -------
    InputError
        The problem itself when there is one, else an :class:`InputErrors`.
    """
    ordered = sorted(problems, key=lambda p: (p.line is None, p.line or 0, p.column or 0))
    return ordered[0] if len(ordered) == 1 else InputErrors(ordered)


class InternalError(ErosionError):
    """A check of the tool's own reasoning failed, e.g. a certified bound below a value attained (exit code 1).

    Nothing is certified then; the message says what disagreed and asks for a report.
    """

    def messages(self) -> list[str]:
        """The report, marked as an internal error."""
        return [f"internal error: {self}"]


class OutputExists(ErosionError):
    """The output file exists and ``--overwrite`` was not given (exit code 2)."""

    exit_code = 2
