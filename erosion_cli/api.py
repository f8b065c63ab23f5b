"""The Python API: what the command line does, as functions on objects (see ``erosion_cli.__all__``).

Each command is one call here::

    erosion solve s.yaml -o r.h5       result = solve(load_scenario("s.yaml")); result.save("r.h5")
    erosion validate r.h5              validate(result); result.save("r.h5", overwrite=True)
    erosion plot r.h5 -o figures/      plot(result, "figures")

Errors are :class:`~erosion_cli.errors.InputError` (bad input, naming the
source and the field) and :class:`~erosion_cli.errors.OutputExists`, as on the
command line.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import yaml

from .errors import InputError
from .io.results import Result
from .scenario.schema import Origin, Scenario, parse_scenario
from .scenario.schema_errors import format_loc
from .scenario.schema import load_scenario as _load_file
from .simulate.validation_data import Validation


def load_scenario(source: str | Path | Mapping) -> Scenario:
    """A validated scenario from a file, a YAML text or a dict.

    Parameters
    ----------
    source : str, Path or mapping
        A :class:`~pathlib.Path` is a file. A ``str`` is a file name when it is
        one line ending in ``.yaml`` or ``.yml`` or naming an existing file, and
        YAML text otherwise. A mapping holds the scenario's sections as the
        file would (``{"name": ..., "model": {...}, ...}``); numpy arrays and
        scalars, and tuples, are accepted wherever the file has lists and numbers.

    Returns
    -------
    Scenario
        Validated against the schema and the model's dimensions; ``.text`` holds its YAML.

    Raises
    ------
    InputError
        For a missing file, invalid YAML or any schema error (with the field and, for text, the line).
    """
    if isinstance(source, Mapping):
        return parse_scenario(yaml.safe_dump(_yaml_ready(source), sort_keys=False), "<dict>")
    if isinstance(source, Path):
        return _load_file(source)
    if isinstance(source, str):
        one_line = "\n" not in source.strip()
        if one_line and (source.strip().endswith((".yaml", ".yml")) or Path(source).is_file()):
            return _load_file(source)
        return parse_scenario(source, "<text>")
    raise TypeError(f"load_scenario takes a path, YAML text or a dict, not {type(source).__name__}")


def _yaml_ready(value):
    """``value`` with numpy arrays and scalars as lists and numbers, tuples as lists, mappings as dicts (for YAML).

    Anything with ``tolist`` (numpy, and arrays of libraries that follow it) becomes what that returns.
    """
    if isinstance(value, Mapping):
        return {key: _yaml_ready(v) for key, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_yaml_ready(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars (a 0-d array's tolist is a number)
        return _yaml_ready(value.tolist())
    return value


def _is_named_list(value) -> bool:
    """A list of mappings that all have a ``name`` (the obstacles): overrides address its entries by name."""
    return isinstance(value, list) and all(isinstance(v, dict) and "name" in v for v in value)


def _merged(base: dict, changes: Mapping, loc: tuple, call: str) -> tuple[dict, dict]:
    """``base`` with ``changes`` merged in, and the location of every changed field -> ``call``.

    Mappings merge recursively; a mapping given for a list of named entries (``obstacles``) merges
    into the entries it names; anything else replaces the value.
    """
    out, changed = dict(base), {}
    for key, value in changes.items():
        here, old = loc + (key,), out.get(key)
        if isinstance(value, Mapping) and isinstance(old, dict):
            out[key], inner = _merged(old, value, here, call)
        elif isinstance(value, Mapping) and _is_named_list(old) and old:
            out[key], inner = _merged_by_name(old, value, here, call)
        else:
            out[key], inner = value, {here: call}
        changed.update(inner)
    return out, changed


def _merged_by_name(entries: list, changes: Mapping, loc: tuple, call: str) -> tuple[list, dict]:
    """Named entries (obstacles) with the changes of ``{name: {field: value}}`` merged into the entries named.

    Raises
    ------
    InputError
        For a name that no entry has (with the names there are, and the closest one), or a change
        that is not a mapping of fields.
    """
    import difflib

    names = [e["name"] for e in entries]
    out, changed = list(entries), {}
    for name, change in changes.items():
        if name not in names:
            close = difflib.get_close_matches(str(name), [str(n) for n in names], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(call, f"no entry named {name!r}{hint}; the names are {', '.join(map(repr, names))}",
                             field=format_loc(loc))
        if not isinstance(change, Mapping):
            raise InputError(call, f"{name!r}: expected a mapping of the fields to change, found "
                                   f"{type(change).__name__}", field=format_loc(loc))
        i = names.index(name)
        out[i], inner = _merged(entries[i], change, loc + (i,), call)
        changed.update(inner)
    return out, changed


def with_overrides(scenario: Scenario, **overrides) -> Scenario:
    """The scenario with some sections changed, validated again.

    Each keyword names a top-level section; a dict is merged into that section
    (recursively), any other value replaces it: ``with_overrides(s,
    horizon={"intervals": 100}, tube={"delta": 1e-4})``. Obstacles are changed
    by name: ``with_overrides(s, obstacles={"pillar": {"center": [1.0, 2.0]}})``
    (a list replaces them all). numpy arrays are accepted wherever lists are.

    Raises
    ------
    InputError
        When the changed scenario is not valid (an unknown section included). A problem in a
        changed field names the override (``lab.yaml, overridden by with_overrides(tube=...)``);
        one in a field the override left alone is reported at its line in the file.
    """
    data = (yaml.safe_load(scenario.text) if scenario.text.strip()
            else scenario.model_dump(mode="json", exclude_none=True))
    base = scenario.origin or Origin(scenario.source, scenario._root, {})
    changed_data, changed = dict(data), dict(base.changed)
    for key, value in overrides.items():
        changed_data, inner = _merged(changed_data, {key: _yaml_ready(value)}, (),
                                       f"{base.source}, overridden by with_overrides({key}=...)")
        changed.update(inner)
    origin = Origin(base.source, base.root, changed)
    return parse_scenario(yaml.safe_dump(changed_data, sort_keys=False),
                          f"{base.source} with overrides {', '.join(sorted(overrides))}", origin)


def solve(scenario: Scenario | str | Path | Mapping, *, warm_start: Result | str | Path | None = None,
          progress: bool | Callable[[str], None] | None = None, **overrides) -> Result:
    """Contraction rate, tube, eroded OCP and its solution: ``erosion solve`` without the file.

    Parameters
    ----------
    scenario : Scenario, or anything :func:`load_scenario` takes
    warm_start : Result, str or Path, optional
        Start the solver from this plan (same states and inputs; another grid is interpolated,
        another horizon stretched in time).
    progress : bool or callable, optional
        A callable is called with a short line as each stage starts; True prints those lines on stderr.
    **overrides
        Sections to change first, as in :func:`with_overrides`.

    Returns
    -------
    Result
        ``.status`` is ``'solved'`` only for a converged plan clear of every inflated set between
        nodes; otherwise the plan carries no guarantee and ``.diagnosis`` says why.
        ``.plan`` (``t``, ``x``, ``u``, ``x_ref``), ``.tube`` (``r_P(t)``), ``.contraction``,
        ``.objective``; ``.save(path)`` writes the HDF5 file.

    Raises
    ------
    InputError
        For a scenario that cannot be solved as stated (e.g. a start inside an inflated obstacle).
    """
    from .pipeline.solving import run_solve, warm_start_guess

    s = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if overrides:
        s = with_overrides(s, **overrides)
    warm = warm_start_guess(s, warm_start) if warm_start is not None else None
    notify = progress if callable(progress) else _print_line if progress else None
    return run_solve(s, warm, notify=notify)


def _print_line(line: str) -> None:
    """One progress line on stderr, at once (a notebook shows it while the cell runs)."""
    import sys

    print(line, file=sys.stderr, flush=True)


def mpc(scenario: Scenario | str | Path | Mapping, replan_every: int, runs: int = 200, seed: int = 0,
        substeps: int = 10, cold_runs: int = 1, progress: Callable[[str], None] | None = None,
        window: int | None = None):
    """Simulate receding-horizon replanning in closed loop (``erosion mpc``, docs/theory.md §15).

    Every ``replan_every`` intervals the sampled state starts a new plan to T: its first ``window``
    intervals (default ``2 replan_every``; 0: all) are re-solved warm from the previous plan on an NLP
    built once per plan, and the previous plan is followed after them; each plan is certified at δ/J
    by its own tube (J plans per run), a failed replan keeps the previous plan.
    ``cold_runs`` runs also solve every replan cold, for the warm-start gain.

    Returns
    -------
    (Result, RecedingRuns)
        The first plan (its tube at δ/J) and the runs; save them with
        :func:`erosion_cli.io.results.save_receding`.
    """
    from .pipeline.receding import run_mpc

    s = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    return run_mpc(s, replan_every, runs, seed, substeps, cold_runs, progress, window)


def validate(result: Result, paths: int | None = None, seed: int = 0, workers: int | None = None, *,
             substeps: int = 10, force: bool = False,
             progress: bool | Callable[[int, int], None] = False) -> Validation:
    """Monte-Carlo simulation of the stochastic closed loop with the plan; attached to the result.

    Parameters
    ----------
    result : Result
        From :func:`solve` or :func:`load_result`.
    paths : int, optional
        Simulated paths; by default enough to certify δ when none fails (about 3/δ).
    seed : int
        Seed of the random streams: the same seed gives the same counts.
    workers : int, optional
        Processes (default: all cores); 1 simulates in this process. They are
        spawned and each first re-runs the main script: call this under
        ``if __name__ == "__main__":`` in a script (an unguarded call is refused
        at once, naming its line). A script read from stdin is simulated in this
        process, with a notice. The results do not depend on ``workers``.
    substeps : int
        Fine simulation steps per control interval.
    force : bool
        Validate a plan whose status is not ``'solved'``.
    progress : bool or callable
        True: a bar on stderr when it is a terminal, else tqdm-style lines on stderr (a notebook, a
        log), one per tenth of the paths. A callable is called with ``(paths done, paths in all)``
        after each chunk of 2000 paths and nothing is printed.

    Returns
    -------
    Validation
        ``.paths``, ``.collisions`` and ``.tube_exits`` (``count``, ``rate``, ``cp_low``, ``cp_upper``,
        ``verdict``), ``.verdict`` (of the collisions), ``.cost``. Monte-Carlo estimates with 95 %
        confidence bounds, not proofs. Also set as ``result.validation``, so that ``result.save``
        writes it as ``/validation``.

    Raises
    ------
    InputError
        For a plan that is not ``'solved'`` (without ``force``), a bad option, or a call outside the
        ``__main__`` guard of a script that worker processes would re-run.
    WorkerStartError
        When worker processes die or do not start (the message says why).
    """
    from .pipeline.validation import ValidationOptions, run_validation

    options = ValidationOptions(paths=paths, seed=seed, workers=workers, substeps=substeps, force=force)
    result.validation = run_validation(result, options, progress)
    return result.validation


def plot(result: Result, out_dir: str | Path | None = None, *, which: str | list[str] | None = None,
         times=None, ax=None, style: str = "default", dpi: int = 150, overwrite: bool = False) -> dict:
    """The figures of a result, as matplotlib Figures; also written as PNG files to ``out_dir`` if given.

    Parameters
    ----------
    result : Result
        Validated or not: ``snapshots``, ``tube`` and ``cost`` need ``result.validation``.
    out_dir : str or Path, optional
        Folder for ``<name>.png`` (created if missing).
    which : str or list of str, optional
        The figures to draw, among ``scene``, ``snapshots``, ``tube``, ``cost`` and ``inputs``
        (default: every one the result can have).
    times : sequence of float, optional
        Snapshot times, seconds; a time given beyond the horizon T is drawn at T, with a warning
        (default: 1, 3 and 5 s, clipped to T).
    ax : matplotlib Axes, optional
        Draw the main panel of the one figure ``which`` names (``scene``: the plan in its first two
        drawn coordinates; ``tube``: deviations in P against r_P(t); ``cost``: the running cost) into
        this Axes instead of a new figure; not with ``out_dir`` (save ``ax.figure`` yourself).
    style : {'default', 'full', 'paper'}
        ``full``: a 3-D scene with all three projections (the default draws the one of the largest spread).
    dpi : int
        Resolution of the written files.
    overwrite : bool
        Replace existing figure files.

    Returns
    -------
    dict
        ``{name: matplotlib.figure.Figure}`` for the figures drawn (with ``ax``: ``{name: ax.figure}``);
        close the new ones when done.

    Raises
    ------
    InputError
        For an unknown or unavailable figure (naming why), bad times, or ``ax`` with other than one
        figure of ``scene``, ``tube``, ``cost``.
    OutputExists
        If a figure file exists and ``overwrite`` is False: checked before drawing, and again
        with the writes under the folder's write lock (another process may have written them meanwhile).
    """
    from .report.figures import figures_of

    return figures_of(result, out_dir, which, times, ax, style, dpi, overwrite)
