"""The columns of ``make bench``'s table and its reader, shared by the benchmark and the document updater.

``bench/run.py`` writes the table (one row per timed task, the columns of
:data:`HEADER`); ``scripts/update_results.py`` refuses to copy into docs/results.md
a file whose first table does not have these columns.
"""

from __future__ import annotations

#: The columns of the benchmark table, in order.
HEADER = ("scenario", "task", "solver", "iterations", "runs", "time [s]", "baseline [s]", "ratio (goal)",
          "same-problem script [s]", "paths", "floor [s]", "MC ratio (goal)", "peak memory [MiB]")


def parse_table(text: str) -> list[dict[str, str]]:
    """The rows of the table in ``text`` (its lines starting with ``|``, after the header and the rule), keyed by the header."""
    lines = [line for line in text.splitlines() if line.startswith("|")]
    if len(lines) < 2:
        return []
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    return [dict(zip(header, (cell.strip() for cell in line.strip("|").split("|")))) for line in lines[2:]]
