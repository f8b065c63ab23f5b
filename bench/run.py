"""``make bench``: one table of the solve and validate benchmarks, every ratio measured in the same run (issue #15).

Rows
----
* ``solve`` rows: ``erosion solve SCENARIO -o FILE`` run as a subprocess, from
  the YAML to the written HDF5 file (interpreter start-up, imports, contraction
  rate and tube, planning, transcription, the solver, the dense check, writing),
  for ``double_integrator_3d`` with IPOPT and with FATROP (the same scenario with
  ``solver.name: fatrop``), ``unicycle`` and ``swarm_20``, once with one joint
  tube for the 120 states and once with ``tube.split: agents`` (one tube per
  agent at δ/k). Each row is interleaved, repetition by repetition, with runs of
  the *baseline*: ``bench/baseline_ipopt.py`` on the paper's double integrator
  (issue #15's straightforward stage-wise CasADi Opti/IPOPT script: the three
  spheres, no box, N = 500, RK4, the same cost), also a subprocess, its spheres
  inflated at every node by the erosion of the tube of the first IPOPT
  ``erosion solve`` result of that scenario. Every ratio is against that one
  baseline, as the goals are. For the unicycle the same script is also run on
  its own scenario (its disks inflated by its tube; no box): the *same-problem
  script* column (not for the swarm: the script on its joint 120-state problem
  with 190 pairwise separations did not finish in 145 s at 2 GiB). A solve that does not end
  ``solved`` is not repeated; FATROP is stopped after a time limit.
* ``validate`` rows: ``validation.validate_file`` run in this process (read
  the file, prepare, start the workers, simulate, write ``/validation``) on the
  IPOPT result of the solve rows, interleaved with the *floor*: numpy's default
  generator drawing the same number of standard normals in the same chunks on
  the same number of already started worker processes (``bench/validate_bench.py``).

Columns
-------
scenario, task, solver
    The scenario, what is timed, and ``solver.name`` for a solve or the sampler
    (exact Ornstein–Uhlenbeck or Euler–Maruyama) for a validation.
iterations
    The solver's iterations summed over every solver call of ``erosion solve``
    (``/solver/iterations``), with the number of calls.
runs
    Repetitions (medians are over them).
time [s]
    Median wall time of the timed task.
baseline [s]
    Median wall time of the baseline over the runs interleaved with this row, and its iterations.
ratio (goal)
    time / baseline, and issue #15's goal for it.
same-problem script [s]
    Median wall time and iterations of ``bench/baseline_ipopt.py`` on this row's scenario.
paths, floor [s], MC ratio (goal)
    Monte-Carlo paths of a validation, the median wall time of its random-number floor, and
    validation time / floor with the goal.
peak memory [MiB]
    Solve: the largest resident set of the ``erosion solve`` process over the runs
    (``os.wait4``'s ``ru_maxrss``). Validate: the peak of this process plus the peak of
    every worker process (an upper bound on their peak together).

Below the table: the growth exponent of the swarm solve time in k (least
squares of log time on log k over ``swarm_2/5/10/20``), for the solve stages
alone (``/solver`` attributes ``time_setup_s`` + ``time_ocp_s``: from the
scenario to the plan, without start-up and writing) and for the end-to-end wall
time; the load average.

Then the swarm scaling table (issue #21), k = 2, 5, 10, 20, 50 (``--swarm-tube``: per-agent tubes by default):
states, NLP variables and constraints, the pair-node items with separation rows
in the last NLP against all of them (``/solver`` ``pair_rows``, ``pair_items``),
iterations and calls, the median wall time of ``erosion solve`` with its ratio to
k = 2's median in the same run and to the baseline's median (with ``--swarms-only`` the
baseline script runs once after each size; otherwise the IPOPT double-integrator row's
baseline runs), the solve stages, the peak memory and the status; swarm_50 is solved :data:`LARGE_RUNS` time(s). Then the validation of
swarm_50 with 1e4 paths: ``erosion validate --workers 1`` as a subprocess (one
process, so its peak resident set is the whole validation's), its wall time,
peak memory against 4 GiB, collisions (obstacles and separations together, at
the grid times) and tube exits. The status cell says how each plan was found
(``/solver`` ``decomposition``: ``sequential`` agent by agent, or ``joint``).

Run: ``python bench/run.py [--quick] [--markdown FILE] [--swarm-sizes 2,5,10]``;
``--quick``: one repetition, 1e4 paths, no swarm_20 or swarm_50, FATROP stopped
after 60 s (120 s otherwise).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import yaml

from erosion_cli.report.bench_table import HEADER

sys.path.insert(0, str(Path(__file__).resolve().parent))

import validate_bench  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EROSION = Path(sys.executable).with_name("erosion")
BASELINE = ROOT / "bench" / "baseline_ipopt.py"
#: The scenario of the baseline: the paper's double integrator.
PAPER = "double_integrator_3d"

#: Issue 15's goals for the solve time over the baseline's.
SOLVE_GOALS = {"double_integrator_3d": 1 / 2, "unicycle": 1.0, "swarm_20": 8.0}
#: Issue 15's goal for the growth exponent of the swarm solve time in k.
EXPONENT_GOAL = 1.3
SWARMS = (2, 5, 10, 20, 50)
#: The sizes the growth exponent is fitted to (issues 15 and 21).
EXPONENT_SIZES = (2, 5, 10, 20)
#: Swarms of at least this many agents are solved LARGE_RUNS time(s) (each takes many minutes).
LARGE = 50
LARGE_RUNS = 1
#: Wall time after which a solve from LARGE agents on is stopped and reported so, s (issue 21's goal for
#: swarm_50 is 180 s; today's solve takes hours, which would hold ``make bench`` that long).
LARGE_TIMEOUT = 900.0
#: Paths of the swarm_50 validation, and issue 21's memory goal for it (MiB).
SWARM_PATHS = 10_000
SWARM_MEMORY_GOAL_MIB = 4096.0
#: The ``/solver`` attributes that together time the solve from the scenario to the plan, s.
STAGES = ("time_setup_s", "time_ocp_s")
MIB = 1024.0  # ru_maxrss is in KiB on Linux


@dataclass
class Timed:
    """One benchmarked task: wall times and peak memory per repetition, and what the last run reported."""

    times: list[float] = field(default_factory=list)
    memory: list[float] = field(default_factory=list)
    iterations: int = 0
    calls: int = 0
    status: str = ""
    stages: list[float] = field(default_factory=list)
    variables: int = 0
    constraints: int = 0
    pair_rows: int = 0
    pair_items: int = 0
    decomposition: str = ""

    @property
    def median(self) -> float:
        return statistics.median(self.times)

    @property
    def ok(self) -> bool:
        return self.status in ("solved", "Solve_Succeeded")


@dataclass(frozen=True)
class Finished:
    """A finished (or stopped) subprocess: wall time (s), exit code (None when stopped), output, peak RSS (MiB)."""

    wall: float
    code: int | None
    stdout: str
    stderr: str
    peak_mib: float


def run_measured(command: list[str], timeout: float | None = None) -> Finished:
    """Run ``command``, timing it and reading its peak resident memory from ``os.wait4``.

    With a ``timeout`` the process is polled every 10 ms and killed when it runs out.
    """
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        start = time.perf_counter()
        process = subprocess.Popen(command, stdout=out, stderr=err, text=True)
        stopped = False
        if timeout is None:
            _, status, usage = os.wait4(process.pid, 0)
        else:
            while True:
                pid, status, usage = os.wait4(process.pid, os.WNOHANG)
                if pid:
                    break
                if time.perf_counter() - start > timeout:
                    process.kill()
                    _, status, usage = os.wait4(process.pid, 0)
                    stopped = True
                    break
                time.sleep(0.01)
        wall = time.perf_counter() - start
        process.returncode = os.waitstatus_to_exitcode(status)  # reaped here: Popen must not wait again
        out.seek(0)
        err.seek(0)
        return Finished(wall, None if stopped else process.returncode, out.read(), err.read(), usage.ru_maxrss / MIB)


def erosion_solve(scenario: Path, output: Path, timeout: float | None = None) -> tuple[Finished, dict]:
    """``erosion solve SCENARIO -o OUTPUT`` as a subprocess, and what the file says of it.

    Returns the finished process and a dict with ``status`` (``solved``, ``unverified``, ``failed``,
    ``stopped after T s`` when ``timeout`` ran out, or ``exit N: ...`` with the last line of its
    error output when it exited with another code than 0 or 3), ``iterations``, ``calls``, ``stages_s``
    (the solve stages' own timings, s), and from a written file the NLP's ``variables`` and
    ``constraints`` and the screened ``pair_rows`` and ``pair_items``.
    """
    run = run_measured([str(EROSION), "solve", str(scenario), "-o", str(output), "--overwrite"], timeout)
    if run.code is None:
        return run, {"status": f"stopped after {timeout:g} s", "iterations": 0, "calls": 0, "stages_s": float("nan")}
    if run.code not in (0, 3) or not output.exists():  # a crash is a row's status, not the end of the benchmark
        last = (run.stderr.strip().splitlines() or [""])[-1].replace("|", "/")[:100]
        say(f"erosion solve {scenario} exited with {run.code}:\n{run.stderr[-2000:]}")
        return run, {"status": f"exit {run.code}: {last}", "iterations": 0, "calls": 0, "stages_s": float("nan")}
    with h5py.File(output, "r") as f:
        solver = f["solver"].attrs
        return run, {"status": str(f.attrs["status"]), "iterations": int(solver["iterations"]),
                     "calls": int(solver["solves"]), "stages_s": sum(float(solver[k]) for k in STAGES),
                     "decomposition": str(solver.get("decomposition", "joint")),
                     **{k: int(solver.get(k, 0)) for k in ("variables", "constraints", "pair_rows", "pair_items")}}


def baseline_depths(result: Path, target: Path) -> None:
    """Write the baseline's depth file: per node t_k, the largest erosion depth of a sphere of the result.

    The depth of an obstacle at t_k is its ``erosion_scale`` times the tube radius r_P(t_k).
    """
    with h5py.File(result, "r") as f:
        radius = f["tube/radius"][()]
        scales = [float(o.attrs["erosion_scale"]) for o in f["obstacles"].values() if o.attrs["shape"] == "sphere"]
    np.savetxt(target, max(scales, default=0.0) * radius)


def baseline(scenario: Path, depths: Path) -> tuple[Finished, dict]:
    """``bench/baseline_ipopt.py SCENARIO DEPTHS`` as a subprocess, and its JSON report."""
    run = run_measured([sys.executable, str(BASELINE), str(scenario), str(depths)])
    if run.code != 0:
        raise RuntimeError(f"baseline on {scenario} exited with {run.code}:\n{run.stderr[-2000:]}")
    return run, json.loads(run.stdout.strip().splitlines()[-1])


def record(timed: Timed, run: Finished, report: dict) -> None:
    """Add one repetition to ``timed``."""
    timed.times.append(run.wall)
    timed.memory.append(run.peak_mib)
    timed.status = report["status"]
    timed.iterations = report["iterations"]
    timed.calls = report.get("calls", 1)
    timed.stages.append(report.get("stages_s", float("nan")))
    timed.decomposition = report.get("decomposition", "")
    for key in ("variables", "constraints", "pair_rows", "pair_items"):
        setattr(timed, key, report.get(key, 0))


def with_setting(scenario: Path, section: str, key: str, value: str, folder: Path) -> Path:
    """A copy of ``scenario`` with ``section.key: value`` (e.g. ``solver.name: fatrop``)."""
    data = yaml.safe_load(scenario.read_text())
    data.setdefault(section, {})[key] = value
    target = folder / f"{scenario.stem}_{key}_{value}.yaml"
    target.write_text(yaml.safe_dump(data, sort_keys=False))
    return target


def say(line: str) -> None:
    """Progress on stderr (the table goes to stdout)."""
    print(line, file=sys.stderr, flush=True)


@dataclass(frozen=True)
class Case:
    """One solve row: the scenario's name and file, the solver, repetitions, time limit, whether the
    baseline script is also run on the row's own scenario, and the tube's split (``tube.split``)."""

    name: str
    scenario: Path
    solver: str
    runs: int
    timeout: float | None = None
    own: bool = False
    split: str = "none"

    @property
    def label(self) -> str:
        """The row's scenario cell: the swarms say which tube they have."""
        if not self.name.startswith("swarm"):
            return self.name
        return f"{self.name} ({'joint tube' if self.split == 'none' else 'per-agent tubes'})"


def solve_row(case: Case, folder: Path, paper_depths: Path) -> dict:
    """Interleave ``erosion solve`` on the case with the baseline (and the same-problem script if ``case.own``)."""
    ours, base, own = Timed(), Timed(), Timed()
    result = folder / f"{case.scenario.stem}.h5"
    depths = paper_depths if case.name == PAPER else folder / f"{case.name}_depths.txt"
    for rep in range(case.runs):
        say(f"{case.name}: erosion solve ({case.solver}), run {rep + 1} of {case.runs}")
        record(ours, *erosion_solve(case.scenario, result, case.timeout))
        if rep == 0 and not depths.exists():
            baseline_depths(result, depths)
        say(f"{case.name}: baseline, run {rep + 1} of {case.runs}")
        record(base, *baseline(ROOT / "scenarios" / f"{PAPER}.yaml", paper_depths))
        if case.own:
            say(f"{case.name}: the same-problem script, run {rep + 1} of {case.runs}")
            record(own, *baseline(case.scenario, depths))
        if not (ours.ok and base.ok):  # a failure is not timed again
            break
    return {"scenario": case.name, "label": case.label, "split": case.split, "solver": case.solver,
            "ours": ours, "base": base,
            "own": own if case.own else None, "result": result}


def solve_rows(runs: int, swarm_runs: int, swarms: tuple[int, ...], fatrop_timeout: float,
               folder: Path, swarm_tube: str = "agents") -> tuple[list[dict], dict[int, Timed]]:
    """The solve rows and the swarm timings (with ``tube.split: swarm_tube``) the exponent is fitted to."""
    paper = ROOT / "scenarios" / f"{PAPER}.yaml"
    paper_depths = folder / f"{PAPER}_depths.txt"
    cases = [Case(PAPER, paper, "ipopt", runs),
             Case(PAPER, with_setting(paper, "solver", "name", "fatrop", folder), "fatrop", runs, fatrop_timeout),
             Case("unicycle", ROOT / "scenarios" / "unicycle.yaml", "ipopt", runs, own=True)]
    if 20 in swarms:
        swarm = ROOT / "scenarios" / "swarm_20.yaml"
        cases += [Case("swarm_20", swarm, "ipopt", swarm_runs),
                  Case("swarm_20", with_setting(swarm, "tube", "split", "agents", folder), "ipopt", swarm_runs,
                       split="agents")]
    rows = [solve_row(case, folder, paper_depths) for case in cases]
    same = next((r["ours"] for r in rows if r["scenario"] == "swarm_20" and r["split"] == swarm_tube), None)
    return rows, swarm_solves(swarm_runs, swarms, folder, {20: same} if same is not None else {}, split=swarm_tube)


def baseline_depth_file(folder: Path) -> Path:
    """The baseline's depth file from one ``erosion solve`` of the paper's double integrator (in ``folder``)."""
    result, depths = folder / f"{PAPER}.h5", folder / f"{PAPER}_depths.txt"
    run, report = erosion_solve(ROOT / "scenarios" / f"{PAPER}.yaml", result)
    if report["status"] != "solved":
        raise RuntimeError(f"erosion solve {PAPER} for the baseline's depths: {report['status']}")
    baseline_depths(result, depths)
    return depths


def swarm_solves(swarm_runs: int, swarms: tuple[int, ...], folder: Path,
                 known: dict[int, Timed] | None = None, base: Timed | None = None,
                 depths: Path | None = None, split: str = "none") -> dict[int, Timed]:
    """``erosion solve`` on ``scenarios/swarm_<k>.yaml`` for each k (``known`` sizes are taken as given),
    with ``tube.split: agents`` when ``split`` is ``agents`` (a copy of the scenario in ``folder``).

    Sizes from :data:`LARGE` on are solved :data:`LARGE_RUNS` time(s) and stopped after :data:`LARGE_TIMEOUT`
    (the row then says ``stopped after T s``); a failed solve is not repeated.
    The results are written to ``folder/swarm_<k>.h5``. With ``base`` and ``depths``, the baseline
    script runs once after each size (added to ``base``), so its median spans the same session.
    """
    swarm_times: dict[int, Timed] = {}
    for k in swarms:
        if known and k in known:
            swarm_times[k] = known[k]
            continue
        timed = Timed()
        repetitions = min(swarm_runs, LARGE_RUNS) if k >= LARGE else swarm_runs
        for rep in range(repetitions):
            say(f"swarm_{k}: erosion solve, run {rep + 1} of {repetitions}")
            scenario = ROOT / "scenarios" / f"swarm_{k}.yaml"
            if split == "agents":
                scenario = with_setting(scenario, "tube", "split", "agents", folder)
            record(timed, *erosion_solve(scenario, folder / f"swarm_{k}.h5", LARGE_TIMEOUT if k >= LARGE else None))
            if not timed.ok:  # a failure is not timed again
                break
        swarm_times[k] = timed
        if base is not None and depths is not None:
            say(f"baseline after swarm_{k}")
            record(base, *baseline(ROOT / "scenarios" / f"{PAPER}.yaml", depths))
    return swarm_times


def swarm_validation(result: Path, paths: int = SWARM_PATHS) -> dict:
    """``erosion validate RESULT --paths PATHS --workers 1`` as a subprocess: time, peak memory and counts.

    One worker, so the chunks are simulated in the process itself and its peak resident set
    (``ru_maxrss``) is the peak of the whole validation.
    """
    run = run_measured([str(EROSION), "validate", str(result), "--paths", str(paths), "--workers", "1",
                        "--overwrite", "--quiet"])
    row = {"paths": paths, "wall": run.wall, "peak_mib": run.peak_mib, "code": run.code}
    if run.code in (0, 4):
        with h5py.File(result, "r") as f:
            v = f["validation"].attrs
            row.update(collisions=int(v["collisions"]), tube_exits=int(v["tube_exits"]), verdict=str(v["verdict"]))
    else:
        say(f"erosion validate {result} exited with {run.code}:\n{run.stderr[-2000:]}")
    return row


def validate_rows(paths: int, runs: int, workers: int, solves: list[dict]) -> list[dict]:
    """The validation rows, on the IPOPT results of the solve rows."""
    rows = []
    for name in (PAPER, "unicycle"):
        source = next(r["result"] for r in solves if r["scenario"] == name and r["solver"] == "ipopt")
        say(f"{name}: validate {paths} paths against the floor, {runs} run(s)")
        rows.append(validate_bench.measure(validate_bench.Case(name, paths), runs, workers, source=source,
                                           generators=("default",)))
    return rows


def goal(value: float, bound: float) -> str:
    """``value (≤ bound: met)`` or ``NOT met``."""
    return f"{value:.2f} (≤ {bound:g}: {'met' if value <= bound else 'NOT met'})"


def exponent(ks: list[int], times: list[float]) -> float:
    """Least-squares slope of log time against log k."""
    return float(np.polyfit(np.log(ks), np.log(times), 1)[0])


def memory_cell(mib: float) -> str:
    """Peak memory against issue #15's 1 GiB."""
    return f"{mib:.0f} ({'below' if mib < validate_bench.MEMORY_GOAL_MIB else 'ABOVE'} 1 GiB)"


def solve_cells(r: dict) -> list[str]:
    """The cells of one solve row."""
    ours, base, own = r["ours"], r["base"], r["own"]
    if ours.ok and base.ok:
        ratio = goal(ours.median / base.median, SOLVE_GOALS[r["scenario"]])
    else:
        ratio = "– (" + (ours.status if not ours.ok else "baseline " + base.status) + ")"
    iterations = f"{ours.iterations} ({ours.calls} call{'s' * (ours.calls != 1)})" if ours.calls else "–"
    same = "" if own is None else f"{own.median:.2f} ({own.iterations} it.{', ' + own.status if not own.ok else ''})"
    return [r["label"], "solve", r["solver"], iterations, str(len(ours.times)), f"{ours.median:.2f}",
            f"{base.median:.2f} ({base.iterations} it.)", ratio, same, "", "", "", memory_cell(max(ours.memory))]


def validate_cells(v: dict) -> list[str]:
    """The cells of one validation row."""
    name, m = v["case"].name, v["median"]
    return [name, "validate", v["sampler"], "", str(len(v["per_run"])), f"{m['validate']:.2f}", "", "", "",
            f"{v['case'].paths:.0e}", f"{m['default']:.2f}", goal(v["ratio_default"], validate_bench.GOALS[name]),
            memory_cell(v["memory"])]


def table(solves: list[dict], validations: list[dict], swarm_times: dict[int, Timed], quick: bool,
          workers: int) -> list[str]:
    """The benchmark table and its notes (markdown lines)."""
    rows = [solve_cells(r) for r in solves] + [validate_cells(v) for v in validations]
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += ["| " + " | ".join(cells) + " |" for cells in rows]
    ks = sorted(swarm_times)
    if len(ks) >= 2:
        stages = [statistics.median(swarm_times[k].stages) for k in ks]
        walls = [swarm_times[k].median for k in ks]
        lines += [
            "",
            f"Swarm solve time against k = {', '.join(map(str, ks))} (joint tube): growth exponent "
            f"{goal(exponent(ks, stages), EXPONENT_GOAL)} for the solve stages "
            f"({', '.join(f'{t:.1f}' for t in stages)} s), {exponent(ks, walls):.2f} end to end "
            f"({', '.join(f'{t:.1f}' for t in walls)} s)" + (" (--quick: without swarm_20)" if quick else "") + ".",
        ]
    lines += [
        "",
        "Solve: `erosion solve` as a subprocess, YAML to HDF5. Baseline: `bench/baseline_ipopt.py` on the paper's double "
        "integrator (stage-wise CasADi Opti, RK4, IPOPT; the three spheres inflated by the same tube's erosion at each "
        "node; no box, workspace, region, between-node clearance, LMI, dense check or file) as a subprocess, "
        "interleaved run by run with each row; the same-problem script is that script on the row's own scenario. "
        "Validate: `validate_file` in this process against numpy's default generator drawing the same normals on the "
        f"same {workers} worker process(es), interleaved; medians. Load average {os.getloadavg()[0]:.1f} at the end "
        f"on {os.cpu_count()} cores shared with other work; {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}.",
    ]
    return lines


SCALING_HEADER = ("k", "states", "NLP variables", "constraints", "pair-node rows (of all)", "iterations", "runs",
                  "time [s]", "ratio to k = 2", "ratio to baseline", "solve stages [s]", "peak memory [MiB]", "status")


def scaling_table(swarm_times: dict[int, Timed], validation: dict | None, base_line: Timed | None = None) -> list[str]:
    """The swarm scaling table (issue #21) and the swarm_50 validation line (markdown lines).

    ``ratio to k = 2``: each size's median wall time over swarm_2's median in the same run;
    ``ratio to baseline``: over the median of ``base_line``, the stage-wise baseline script on the
    paper's double integrator run in the same session (issue #21's swarm_20 goal: ≤ 8).
    """
    ks = sorted(swarm_times)
    base = swarm_times[ks[0]].median if ks and ks[0] == 2 and swarm_times[2].ok else float("nan")
    script = base_line.median if base_line is not None and base_line.ok else float("nan")
    lines = ["| " + " | ".join(SCALING_HEADER) + " |", "|" + "---|" * len(SCALING_HEADER)]
    for k in ks:
        t = swarm_times[k]
        share = f"{t.pair_rows} of {t.pair_items} ({t.pair_rows / t.pair_items:.0%})" if t.pair_items else "–"
        ratio = f"{t.median / base:.1f}" if t.ok and np.isfinite(base) else "–"
        over = f"{t.median / script:.1f}" if t.ok and np.isfinite(script) else "–"
        if over != "–" and k == 20:
            over = goal(t.median / script, SOLVE_GOALS["swarm_20"])
        lines.append(f"| {k} | {6 * k} | {t.variables} | {t.constraints} | {share} | {t.iterations} ({t.calls} calls) "
                     f"| {len(t.times)} | {t.median:.1f} | {ratio} | {over} | {statistics.median(t.stages):.1f} "
                     f"| {max(t.memory):.0f} | {t.status}{f' ({t.decomposition})' if t.decomposition else ''} |")
    if base_line is not None:
        lines += ["", f"Baseline (bench/baseline_ipopt.py on {PAPER}, stage-wise IPOPT): median "
                      f"{script:.2f} s over {len(base_line.times)} run(s), {base_line.iterations} iterations, "
                      f"{base_line.status}."]
    solved = [k for k in ks if swarm_times[k].ok]
    fitted = [k for k in solved if k in EXPONENT_SIZES]
    if len(fitted) >= 2:
        note = (f"Growth exponent of the median wall time over k = {', '.join(map(str, fitted))}: "
                f"{goal(exponent(fitted, [swarm_times[k].median for k in fitted]), EXPONENT_GOAL)}")
        if len(solved) > len(fitted):
            note += f"; over k = {', '.join(map(str, solved))}: " \
                    f"{exponent(solved, [swarm_times[k].median for k in solved]):.2f}"
        lines += ["", note + "."]
    if validation is not None:
        v = validation
        if "collisions" in v:
            memory = (f"{v['peak_mib']:.0f} MiB ({'within' if v['peak_mib'] <= SWARM_MEMORY_GOAL_MIB else 'ABOVE'} "
                      f"4 GiB)")
            lines += ["", f"swarm_{LARGE} validation: {v['paths']} paths in {v['wall']:.1f} s on one worker, peak "
                          f"memory {memory}, {v['collisions']} collision(s) (obstacles and separations, at the grid "
                          f"times), {v['tube_exits']} tube exit(s), verdict {v['verdict']}."]
        else:
            lines += ["", f"swarm_{LARGE} validation: `erosion validate` exited with {v['code']}."]
    return lines


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark, print the table, and write it to ``--markdown`` if given."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="one repetition, 1e4 paths, no swarm_20 or swarm_50, FATROP stopped after 60 s")
    parser.add_argument("--swarms-only", action="store_true",
                        help="only the swarm scaling table and the swarm_50 validation (no solve or validate rows)")
    parser.add_argument("--swarm-sizes", type=lambda text: tuple(int(k) for k in text.split(",")), default=None,
                        help=f"swarm sizes of the scaling table, from {','.join(map(str, SWARMS))} "
                             "(default: all; --quick: 2,5,10)")
    parser.add_argument("--swarm-tube", choices=("agents", "none"), default="agents",
                        help="tube.split of the scaling table's swarms (default agents, as the README recommends; "
                             "none: the scenarios' joint tube)")
    parser.add_argument("--markdown", type=Path, help="also write the table to this file")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="validation worker processes")
    parser.add_argument("--swarm-runs", type=int, default=None,
                        help="repetitions of the swarm solves (default 3, 1 with --quick; each swarm_20 solve takes "
                             "minutes)")
    args = parser.parse_args(argv)
    if not EROSION.exists():
        sys.exit(f"{EROSION} not found: run bench/run.py with the virtual environment's python (make bench)")
    runs, swarm_runs, validate_runs = (1, 1, 1) if args.quick else (5, 3, 3)
    swarm_runs = args.swarm_runs or swarm_runs
    paths = 10_000 if args.quick else 100_000
    swarms = args.swarm_sizes or (SWARMS[:3] if args.quick else SWARMS)
    unknown = sorted(set(swarms) - set(SWARMS))
    if unknown:
        sys.exit(f"--swarm-sizes: no scenario for k = {unknown}; expected sizes from {SWARMS}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if args.swarms_only:
            say(f"{PAPER}: erosion solve for the baseline's depths")
            base = Timed()
            swarm_times = swarm_solves(swarm_runs, swarms, folder, None, base, baseline_depth_file(folder),
                                       args.swarm_tube)
            solves, validations = [], []
        else:
            solves, swarm_times = solve_rows(runs, swarm_runs, swarms, 60.0 if args.quick else 120.0, folder,
                                             args.swarm_tube)
            validations = validate_rows(paths, validate_runs, args.workers, solves)
            base = next(r["base"] for r in solves if r["scenario"] == PAPER and r["solver"] == "ipopt")
        large = folder / f"swarm_{LARGE}.h5"
        swarm_check = None
        if LARGE in swarm_times and swarm_times[LARGE].ok:
            say(f"swarm_{LARGE}: validate {SWARM_PATHS} paths on one worker")
            swarm_check = swarm_validation(large)
    exponent_times = {k: t for k, t in swarm_times.items() if k in EXPONENT_SIZES}
    lines = [] if args.swarms_only else table(solves, validations, exponent_times, args.quick, args.workers) + [""]
    tube = "per-agent tubes" if args.swarm_tube == "agents" else "joint tube"
    lines += ["## Swarm scaling (issue #21)", "", f"Tube: {tube}; the status says how the plan was found.", ""] \
        + scaling_table(swarm_times, swarm_check, base)
    if args.swarms_only:
        lines += ["", f"Load average {os.getloadavg()[0]:.1f} at the end on {os.cpu_count()} cores shared with other "
                      "work."]
    print("\n".join(lines))
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
