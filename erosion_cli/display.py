"""Short summaries of the API's objects for the console and notebooks: one line, or a small HTML table.

``Scenario``, ``Result`` and ``Validation`` give their ``__repr__`` and
``_repr_html_`` (what Jupyter shows) from rows of ``(label, value)``, so that
``print(result)`` says what the object holds without dumping its arrays.
"""

from __future__ import annotations

from html import escape


def html_table(title: str, rows: list[tuple[str, object]]) -> str:
    """A bold title over a two-column table of ``(label, value)`` rows, every text escaped."""
    cells = "".join(f"<tr><th style='text-align:left'>{escape(label)}</th>"
                    f"<td style='text-align:left'>{escape(str(value))}</td></tr>" for label, value in rows)
    return f"<b>{escape(title)}</b><table>{cells}</table>"
