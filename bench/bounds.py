"""Both tube bounds side by side on every linear scenario of ``scenarios/`` (issue 19, docs/results.md).

For each scenario this writes three copies with ``tube.bound`` set to ``theorem1``, ``gaussian``
and ``auto`` (the default), solves each through the ``erosion`` command line, measures the
tightness of the ``theorem1`` and ``auto`` tubes (``erosion tube --paths 20000``, each in its
own metric) and validates the ``auto`` plan with 1e5 paths (seed 0). It then prints one
markdown table read back from the commands' ``--json`` output and writes it to
``results/bounds.md``.

Usage::

    python bench/bounds.py [--out DIR] [--workers W] [--paths N] [--render-only] [SCENARIO ...]

``--render-only`` rebuilds the table from the JSON files a previous run left in ``--out``.
Every figure is a Monte-Carlo estimate or a solver's output for this machine's run; the tube
radii and erosions are the bounds the tool certifies.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
LINEAR = ["double_integrator_3d", "double_integrator_3d_applied", "double_integrator_3d_synth", "paper_fig1_stable",
          "paper_fig1_unstable", "swarm_2", "swarm_5", "swarm_10", "swarm_20"]
BOUNDS = ("theorem1", "gaussian", "auto")


def erosion(out: Path, name: str, *args: str) -> dict:
    """Run ``erosion ARGS --json``, keep its stdout in ``out/name.json`` and its stderr next to it; return the JSON."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "erosion_cli", *args, "--json"], cwd=ROOT, capture_output=True,
                          text=True)
    (out / f"{name}.json").write_text(done.stdout)
    (out / f"{name}.err").write_text(done.stderr)
    print(f"{name}: exit {done.returncode}, {time.perf_counter() - start:.0f} s", flush=True)
    return json.loads(done.stdout)


def measure(stem: str, out: Path, workers: int, paths: int) -> None:
    """Solve under the three bounds, measure two tightness ratios and validate the ``auto`` plan of one scenario."""
    data = yaml.safe_load((ROOT / "scenarios" / f"{stem}.yaml").read_text())
    for bound in BOUNDS:
        data["tube"]["bound"] = bound
        scenario = out / f"{stem}_{bound}.yaml"
        scenario.write_text(yaml.safe_dump(data, sort_keys=False))
        erosion(out, f"{stem}_{bound}_solve", "solve", str(scenario), "-o", str(out / f"{stem}_{bound}.h5"),
                "--overwrite")
    for bound in ("theorem1", "auto"):
        erosion(out, f"{stem}_{bound}_tube", "tube", str(out / f"{stem}_{bound}.yaml"), "--paths", "20000")
    erosion(out, f"{stem}_validate", "validate", str(out / f"{stem}_auto.h5"), "--paths", str(paths), "--seed", "0",
            "--workers", str(workers), "--overwrite")


HEADER = ["scenario", "bound used (auto)", "erosion theorem1", "erosion gaussian", "J_d theorem1", "J_d gaussian",
          "J_d auto", "tightness theorem1", "tightness auto", "auto: collisions / tube exits / applied-input exits / paths",
          "95 % CP upper (largest)", "verdict: collisions / tube"]


def row(stem: str, out: Path) -> list[str]:
    """One table row from the JSON files of :func:`measure`."""
    def load(name: str) -> dict:
        return json.loads((out / f"{name}.json").read_text())

    solves = {b: load(f"{stem}_{b}_solve") for b in BOUNDS}
    tubes = {b: load(f"{stem}_{b}_tube") for b in ("theorem1", "auto")}
    v = load(f"{stem}_validate")
    exits, applied = v["tube_exits"], v["applied_input_exits"]
    counts = [v["collisions"], exits] + ([applied] if applied else [])
    return [stem, solves["auto"]["tube"]["bound"],
            f"{solves['theorem1']['erosion']['max']:.4f}", f"{solves['gaussian']['erosion']['max']:.4f}",
            *(f"{solves[b]['objective']:.4f}" for b in BOUNDS),
            *(f"{tubes[b]['tightness']['ratio']:.3f}" for b in ("theorem1", "auto")),
            f"{v['collisions']['count']} / {exits['count']} / {applied['count'] if applied else 'no limits'} / "
            f"{v['paths']}",
            f"{max(c['cp_upper'] for c in counts):.2e}", f"{v['verdict']} / {exits['verdict']}"]


def markdown(rows: list[list[str]]) -> str:
    """A markdown table of the rows under :data:`HEADER`."""
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "|".join("---" for _ in HEADER) + "|"]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Measure (unless ``--render-only``) and print the table; exit code 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=LINEAR, help="Scenario stems (default: the linear ones).")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "bounds", help="Folder of the runs' files.")
    parser.add_argument("--workers", type=int, default=2, help="Worker processes of `erosion validate`.")
    parser.add_argument("--paths", type=int, default=100_000, help="Monte-Carlo paths of `erosion validate`.")
    parser.add_argument("--render-only", action="store_true", help="Only rebuild the table from --out.")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.render_only:
        for stem in args.scenarios:
            measure(stem, args.out, args.workers, args.paths)
    table = markdown([row(stem, args.out) for stem in args.scenarios])
    print(table)
    (ROOT / "results").mkdir(exist_ok=True)
    (ROOT / "results" / "bounds.md").write_text(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
