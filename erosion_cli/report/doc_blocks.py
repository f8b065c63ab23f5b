"""The generated parts of docs/: the text between two marker lines of a document, replaced.

``scripts/update_results.py`` (the benchmark table of docs/results.md) and
``scripts/result_file_doc.py`` (the datasets table of docs/result-file.md) each own a
pair of markers; the splice is this one function.
"""

from __future__ import annotations


def replace_block(document: str, body: str, start: str, end: str) -> str:
    """``document`` with the lines between its one line ``start`` and its one line ``end`` replaced by ``body``.

    Parameters
    ----------
    document : str
        The whole document.
    body : str
        The new text between the markers (a final newline is added when it has none).
    start, end : str
        The marker lines, compared after stripping white space.

    Raises
    ------
    ValueError
        When the markers are missing, repeated or out of order.
    """
    lines = document.splitlines(keepends=True)
    starts = [i for i, line in enumerate(lines) if line.strip() == start]
    ends = [i for i, line in enumerate(lines) if line.strip() == end]
    if len(starts) != 1 or len(ends) != 1 or starts[0] > ends[0]:
        raise ValueError(f"expected one line {start!r} followed by one line {end!r}, found {len(starts)} "
                         f"and {len(ends)}" + (" in the wrong order" if starts and ends and starts[0] > ends[0] else ""))
    body = body if body.endswith("\n") else body + "\n"
    return "".join(lines[:starts[0] + 1]) + body + "".join(lines[ends[0]:])
