"""erosion: trajectory optimisation of stochastic systems under trajectory-level chance constraints by set erosion.

The Python API (the command line is a thin layer over it)::

    import erosion_cli as er

    scenario = er.load_scenario("scenarios/double_integrator_3d.yaml")   # or YAML text, or a dict
    result = er.solve(scenario, horizon={"intervals": 200})             # overrides merge into sections
    result.status, result.objective, result.plan.x                      # 'solved', J_d, states (N+1, n)
    validation = er.validate(result, paths=20_000, seed=0)              # attached as result.validation
    validation.collisions.count, validation.collisions.cp_upper, validation.verdict
    result.save("result.h5")                                            # with /validation
    figures = er.plot(result)                                           # {name: matplotlib Figure}
    first, runs = er.mpc(scenario, replan_every=50, runs=20)            # receding horizon in closed loop

Names are imported on first use, so that ``import erosion_cli`` (and the command
line's start-up) does not load CasADi or matplotlib.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: Public name -> module that defines it.
_EXPORTS = {
    "load_scenario": "api",
    "with_overrides": "api",
    "solve": "api",
    "validate": "api",
    "plot": "api",
    "mpc": "api",
    "save_receding": "io.results",
    "load_result": "io.results",
    "Result": "io.results",
    "Scenario": "scenario.schema",
    "Validation": "simulate.validation_data",
    "InputError": "errors",
    "OutputExists": "errors",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
