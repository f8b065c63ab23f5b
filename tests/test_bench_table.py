"""The benchmark table of ``bench/run.py`` and its updater of docs/results.md (no timing: fixed numbers in, text out)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from erosion_cli.report import bench_table

ROOT = Path(__file__).resolve().parents[1]


def load_script(path: Path):
    """The module of a script of ``bench/`` or ``scripts/``, loaded from its file (neither is a package)."""
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module  # its dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


run = load_script(ROOT / "bench" / "run.py")
validate_bench = run.validate_bench  # the module run.py itself imported
update_results = load_script(ROOT / "scripts" / "update_results.py")


def timed(times, status="solved", iterations=20, calls=1, stages=None, memory=300.0) -> run.Timed:
    return run.Timed(times=list(times), memory=[memory] * len(times), iterations=iterations, calls=calls,
                     status=status, stages=list(stages if stages is not None else times))


def example_table() -> list[str]:
    solves = [
        {"scenario": "double_integrator_3d", "label": "double_integrator_3d", "solver": "ipopt", "ours": timed([2.0, 1.0, 3.0], calls=2),
         "base": timed([4.0, 5.0, 6.0], status="Solve_Succeeded", iterations=28), "own": None},
        {"scenario": "double_integrator_3d", "label": "double_integrator_3d", "solver": "fatrop",
         "ours": timed([60.5], status="stopped after 60 s", iterations=0, calls=0),
         "base": timed([5.0], status="Solve_Succeeded"), "own": None},
        {"scenario": "unicycle", "label": "unicycle", "solver": "ipopt", "ours": timed([6.0, 6.0, 6.0]),
         "base": timed([4.0, 4.0, 4.0], status="Solve_Succeeded"), "own": timed([2.5, 2.0, 3.0], iterations=31)},
    ]
    validations = [{"case": validate_bench.Case("double_integrator_3d", 100_000), "sampler": "exact OU",
                    "median": {"validate": 36.0, "default": 30.0}, "ratio_default": 1.2, "per_run": [1.2, 1.1, 1.3],
                    "memory": 1500.0}]
    ks = (2, 5, 10)
    swarms = {k: timed([1.0 + k ** 1.5], stages=[0.5 * k ** 1.5]) for k in ks}
    return run.table(solves, validations, swarms, quick=True, workers=2)


def test_the_table_parses_back_with_its_header_and_ratios_of_medians():
    rows = bench_table.parse_table("\n".join(example_table()))
    assert [tuple(r) for r in rows] == [run.HEADER] * 4
    di, fatrop, uni, validation = rows
    assert (di["time [s]"], di["baseline [s]"], di["iterations"]) == ("2.00", "5.00 (28 it.)", "20 (2 calls)")
    assert di["ratio (goal)"] == "0.40 (≤ 0.5: met)"  # median 2 over median 5
    assert uni["ratio (goal)"] == "1.50 (≤ 1: NOT met)"
    assert uni["same-problem script [s]"] == "2.50 (31 it.)"
    assert fatrop["ratio (goal)"] == "– (stopped after 60 s)" and fatrop["iterations"] == "–"
    assert validation["MC ratio (goal)"] == "1.20 (≤ 1.2: met)"
    assert validation["peak memory [MiB]"] == "1500 (ABOVE 1 GiB)" and di["peak memory [MiB]"] == "300 (below 1 GiB)"


def test_a_swarm_row_names_its_tube():
    assert run.Case("swarm_20", Path("s.yaml"), "ipopt", 1, split="agents").label == "swarm_20 (per-agent tubes)"
    assert run.Case("swarm_20", Path("s.yaml"), "ipopt", 1).label == "swarm_20 (joint tube)"
    assert run.Case("unicycle", Path("u.yaml"), "ipopt", 1).label == "unicycle"


def test_the_swarm_exponent_is_the_power_law_slope():
    notes = [line for line in example_table() if line.startswith("Swarm")]
    assert "growth exponent 1.50 (≤ 1.3: NOT met) for the solve stages" in notes[0]
    assert run.exponent([1, 2, 4, 8], list(3.0 * np.array([1, 2, 4, 8]) ** 0.7)) == pytest.approx(0.7)


def test_a_text_without_a_table_parses_to_no_rows():
    assert bench_table.parse_table("no table here\n") == []


def test_the_updater_reads_the_table_bench_run_writes():
    # One definition: the benchmark writes with the package's header and the updater reads with its reader.
    assert run.HEADER is bench_table.HEADER
    text = "\n".join(example_table())
    assert [tuple(row) for row in bench_table.parse_table(text)] == [bench_table.HEADER] * 4
    assert bench_table.parse_table("no table here\n") == []


DOCUMENT = "# title\n\n## Performance\n\ntext\n\n<!-- bench:start -->\nold table\n<!-- bench:end -->\n\n## Next\n"


def test_the_bench_block_is_replaced_and_the_rest_kept():
    table = "\n".join(example_table()) + "\n"
    once = update_results.replace_block(DOCUMENT, table)
    assert once == DOCUMENT.replace("old table\n", table)
    assert update_results.replace_block(once, table) == once


@pytest.mark.parametrize("document", ["no markers\n", DOCUMENT + "<!-- bench:start -->\n",
                                      "<!-- bench:end -->\n<!-- bench:start -->\n"])
def test_missing_repeated_or_swapped_markers_are_refused(document):
    with pytest.raises(ValueError, match="bench:start"):
        update_results.replace_block(document, "| a |\n")


def test_the_updater_refuses_a_file_that_is_not_the_benchmark_table(tmp_path, capsys):
    document, table = tmp_path / "results.md", tmp_path / "bench.md"
    document.write_text(DOCUMENT)
    table.write_text("| a | b |\n|---|---|\n| 1 | 2 |\n")
    with pytest.raises(SystemExit) as exit_info:
        update_results.main([str(table), "--document", str(document)])
    assert exit_info.value.code == 2 and "bench.md" in capsys.readouterr().err
    assert document.read_text() == DOCUMENT
    table.write_text("\n".join(example_table()) + "\n")
    update_results.main([str(table), "--document", str(document)])
    assert document.read_text() == DOCUMENT.replace("old table\n", table.read_text())


def test_the_results_document_has_one_bench_block():
    text = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert update_results.replace_block(text, "x\n").count("x\n<!-- bench:end -->") == 1


def test_run_measured_reads_the_child_peak_memory_and_stops_at_the_timeout():
    grow = run.run_measured([sys.executable, "-c", "import numpy; a = numpy.ones(40_000_000); print(a.sum())"])
    assert grow.code == 0 and grow.stdout.strip() == "40000000.0"
    assert grow.peak_mib >= 40e6 * 8 / 2 ** 20  # the 305 MiB array was resident
    stopped = run.run_measured([sys.executable, "-c", "import time; time.sleep(60)"], timeout=0.5)
    assert stopped.code is None


def test_a_crashed_solve_is_a_status_of_its_row(tmp_path, monkeypatch):
    fake = tmp_path / "erosion"
    fake.write_text("#!/bin/sh\necho 'internal error: a | b' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setattr(run, "EROSION", fake)
    finished, report = run.erosion_solve(tmp_path / "s.yaml", tmp_path / "out.h5")
    assert finished.code == 1 and report["status"] == "exit 1: internal error: a / b" and report["calls"] == 0
    assert not timed([finished.wall], status=report["status"]).ok


def swarm_timed(k: int, wall: float, runs: int = 3, status: str = "solved") -> run.Timed:
    t = timed([wall] * runs, status=status, iterations=10 * k, calls=2, memory=100.0 * k)
    t.variables, t.constraints, t.pair_items = 2728 * k, 1000 * k, 161 * k * (k - 1) // 2
    t.pair_rows = t.pair_items // 4
    return t


def test_the_scaling_table_gives_ratios_to_k2_and_the_exponent_over_2_to_20():
    walls = {2: 4.0, 5: 10.0, 10: 20.0, 20: 40.0, 50: 400.0}  # linear up to 20, then a jump
    swarms = {k: swarm_timed(k, w, runs=1 if k == 50 else 3) for k, w in walls.items()}
    validation = {"paths": 10_000, "wall": 90.0, "peak_mib": 1500.0, "code": 0, "collisions": 0, "tube_exits": 0,
                  "verdict": "consistent"}
    lines = run.scaling_table(swarms, validation)
    rows = bench_table.parse_table("\n".join(lines))
    assert [r["k"] for r in rows] == ["2", "5", "10", "20", "50"]
    assert [r["ratio to k = 2"] for r in rows] == ["1.0", "2.5", "5.0", "10.0", "100.0"]
    assert rows[3]["pair-node rows (of all)"] == "7647 of 30590 (25%)" and rows[4]["runs"] == "1"
    assert rows[1]["iterations"] == "50 (2 calls)" and rows[4]["peak memory [MiB]"] == "5000"
    note = next(line for line in lines if line.startswith("Growth exponent"))
    assert "over k = 2, 5, 10, 20: 1.00 (≤ 1.3: met)" in note
    assert f"over k = 2, 5, 10, 20, 50: {run.exponent(list(walls), list(walls.values())):.2f}" in note
    check = next(line for line in lines if line.startswith("swarm_50 validation"))
    assert "1500 MiB (within 4 GiB)" in check and "0 collision(s)" in check


def test_a_failed_swarm_has_no_ratio_and_is_left_out_of_the_exponent():
    swarms = {2: swarm_timed(2, 4.0), 5: swarm_timed(5, 10.0), 10: swarm_timed(10, 30.0, status="failed")}
    lines = run.scaling_table(swarms, None)
    rows = bench_table.parse_table("\n".join(lines))
    assert rows[2]["ratio to k = 2"] == "–" and rows[2]["status"] == "failed"
    note = next(line for line in lines if line.startswith("Growth exponent"))
    assert "over k = 2, 5:" in note and not any(line.startswith("swarm_50") for line in lines)


def test_the_scaling_table_gives_ratios_to_the_baseline_with_the_swarm_20_goal():
    walls = {2: 4.0, 5: 10.0, 10: 20.0, 20: 40.0}
    swarms = {k: swarm_timed(k, w) for k, w in walls.items()}
    base = timed([4.0, 6.0, 5.0], status="Solve_Succeeded", iterations=28)  # median 5
    lines = run.scaling_table(swarms, None, base)
    rows = bench_table.parse_table("\n".join(lines))
    assert [r["ratio to baseline"] for r in rows] == ["0.8", "2.0", "4.0", "8.00 (≤ 8: met)"]
    note = next(line for line in lines if line.startswith("Baseline"))
    assert "median 5.00 s over 3 run(s), 28 iterations" in note
    swarms[20] = swarm_timed(20, 45.0)
    rows = bench_table.parse_table("\n".join(run.scaling_table(swarms, None, base)))
    assert rows[3]["ratio to baseline"] == "9.00 (≤ 8: NOT met)"


def test_without_a_baseline_the_scaling_table_has_no_baseline_ratio():
    rows = bench_table.parse_table("\n".join(run.scaling_table({2: swarm_timed(2, 4.0)}, None)))
    assert rows[0]["ratio to baseline"] == "–"
