"""Write the table of datasets of docs/result-file.md from ``erosion_cli/io/file_format.py`` (``make docs``).

The table is generated, never edited by hand: every dataset the result file can hold,
with its axes (label and dimension scale), its units and its description, exactly as
:mod:`erosion_cli.io.file_format` gives them to the writer. It replaces whatever stands
between the lines ``<!-- datasets:start -->`` and ``<!-- datasets:end -->`` of the
document. ``--check`` writes nothing and exits 1 when the document's table is not the
generated one (the test suite runs the same comparison).

Run: ``python scripts/result_file_doc.py [--document docs/result-file.md] [--check]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from erosion_cli.report import doc_blocks
from erosion_cli.io.file_format import AGENT_AXES, AXES, DATASETS, MODEL_UNITS, SCALES

ROOT = Path(__file__).resolve().parents[1]
DOCUMENT = ROOT / "docs" / "result-file.md"
START, END = "<!-- datasets:start -->", "<!-- datasets:end -->"

#: How the units that depend on the file (a :class:`~erosion_cli.io.file_format.Context` property) read.
CONTEXT_UNITS = {
    "{x}": f"the states' units, column by column (`{MODEL_UNITS}` when the model declares none)",
    "{w}": f"the inputs' units, column by column (`{MODEL_UNITS}` when the model declares none)",
    "{sets}": "the units of the sets' coordinates",
}


def _axes(layout: tuple[tuple[str, str | None], ...]) -> str:
    """``t (/nominal/t), state``: the axis labels in order, each with the dimension scale attached to it."""
    return ", ".join(f"`{label}` (`/{scale}`)" if scale else f"`{label}`" for label, scale in layout)


def axes_cell(path: str) -> str:
    """The axes of the dataset at ``path``: its labelled axes, its per-agent layout, or that it is a scale."""
    cells = []
    if path in SCALES:
        cells.append(f"dimension scale `{SCALES[path]}`")
    if path in AXES:
        cells.append(_axes(AXES[path]))
    if path in AGENT_AXES:
        cells.append("with `tube.split: agents`: " + _axes(AGENT_AXES[path]))
    return "; ".join(cells) if cells else "–"


def _cell(text: str) -> str:
    """``text`` as one cell of a markdown table (a ``|`` of a norm would end the cell)."""
    return text.replace("|", "\\|")


def dataset_table() -> str:
    """The markdown table of every dataset of :data:`DATASETS`, in its order, ending with a newline."""
    lines = ["| dataset | axes (label, dimension scale) | units | description |", "|---|---|---|---|"]
    for path, (description, units) in DATASETS.items():
        shown = CONTEXT_UNITS[units] if units.startswith("{") else units
        lines.append(f"| `/{path}` | {axes_cell(path)} | {_cell(shown)} | {_cell(description)} |")
    return "\n".join(lines) + "\n"


def replace_block(document: str, table: str) -> str:
    """``document`` with the text between its dataset markers (:data:`START`, :data:`END`) replaced by ``table``
    (:func:`erosion_cli.report.doc_blocks.replace_block`; a ValueError when the markers are missing, repeated or
    out of order)."""
    return doc_blocks.replace_block(document, table, START, END)


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) the document's generated table; 0 when it is up to date."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--document", type=Path, default=DOCUMENT)
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 when the table is out of date")
    args = parser.parse_args(argv)
    text = args.document.read_text(encoding="utf-8")
    try:
        generated = replace_block(text, dataset_table())
    except ValueError as exc:
        print(f"{args.document}: {exc}", file=sys.stderr)
        return 2
    if args.check:
        if generated != text:
            print(f"{args.document}: the table of datasets is not the one generated from "
                  "erosion_cli/io/file_format.py; run `make docs`", file=sys.stderr)
            return 1
        return 0
    args.document.write_text(generated, encoding="utf-8")
    print(f"{args.document}: table of datasets written from erosion_cli/io/file_format.py")
    return 0


if __name__ == "__main__":
    sys.exit(main())
