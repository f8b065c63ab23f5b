"""Exceptions that the command-line layer turns into messages and exit codes.

Every error a user can cause carries enough context to be printed as one or a
few lines on stderr, without a traceback.
"""

from __future__ import annotations


class ErosionError(Exception):
    """Base class of all errors that are reported to the user as a message."""

    exit_code = 1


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


class SolveFailed(ErosionError):
    """The optimiser did not converge or the problem is infeasible (exit code 3)."""

    exit_code = 3


class OutputExists(ErosionError):
    """The output file exists and ``--overwrite`` was not given (exit code 2)."""

    exit_code = 2
