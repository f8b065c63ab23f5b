"""``make bench``: every benchmark, medians and ratios measured in one run."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import solve_bench  # noqa: E402


def main() -> None:
    """Run the solve benchmark, then the validation benchmark when it is present."""
    solve_bench.main()
    try:
        import validate_bench
    except ImportError:
        return
    validate_bench.main()


if __name__ == "__main__":
    main()
