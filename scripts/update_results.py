"""Copy the benchmark table into the performance section of docs/results.md (``make bench-readme``).

The table is the file ``bench/run.py --markdown FILE`` wrote (``make bench``
writes ``results/bench.md``); it replaces whatever stands between the lines
``<!-- bench:start -->`` and ``<!-- bench:end -->`` of docs/results.md, so that the
document's numbers are the table's. A file whose first table does not have
``bench/run.py``'s header (:data:`erosion_cli.report.bench_table.HEADER`) is refused.

Run: ``python scripts/update_results.py [TABLE] [--document docs/results.md]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from erosion_cli.report import doc_blocks
from erosion_cli.report.bench_table import HEADER, parse_table

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- bench:start -->", "<!-- bench:end -->"


def replace_block(document: str, table: str) -> str:
    """``document`` with the text between its bench markers (:data:`START`, :data:`END`) replaced by ``table``
    (:func:`erosion_cli.report.doc_blocks.replace_block`; a ValueError when the markers are missing, repeated or
    out of order)."""
    return doc_blocks.replace_block(document, table, START, END)


def check_table(table: str) -> None:
    """Raise ValueError unless ``table`` holds a benchmark table with ``bench/run.py``'s header and rows."""
    rows = parse_table(table)
    if not rows or tuple(rows[0]) != HEADER:
        raise ValueError(f"expected a markdown table with the header {' | '.join(HEADER)} and at least one row")


def main(argv: list[str] | None = None) -> None:
    """Replace the bench block of docs/results.md by the table file's text."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", type=Path, nargs="?", default=ROOT / "results" / "bench.md")
    parser.add_argument("--document", type=Path, default=ROOT / "docs" / "results.md")
    args = parser.parse_args(argv)
    if not args.table.exists():
        print(f"{args.table}: no benchmark table; run `make bench` (bench/run.py --markdown {args.table}) first",
              file=sys.stderr)
        sys.exit(2)
    table = args.table.read_text(encoding="utf-8")
    try:
        check_table(table)
    except ValueError as exc:
        print(f"{args.table}: {exc}", file=sys.stderr)
        sys.exit(2)
    try:
        text = replace_block(args.document.read_text(encoding="utf-8"), table)
    except ValueError as exc:
        print(f"{args.document}: {exc}", file=sys.stderr)
        sys.exit(2)
    args.document.write_text(text, encoding="utf-8")
    print(f"{args.document}: performance section replaced by {args.table}")


if __name__ == "__main__":
    main()
