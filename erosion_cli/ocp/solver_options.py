"""The solvers' settings and the options CasADi passes them (IPOPT with stage-wise derivatives, FATROP).

How a return status is read (:func:`classify`) is fixed here too: converged means the solver met its
own tolerance (:data:`CONVERGED`), not CasADi's ``success``, which is also true at IPOPT's acceptable
level (:data:`ACCEPTABLE`).
"""

from __future__ import annotations

from dataclasses import dataclass

from .transcription import Nlp

#: IPOPT options of a re-solve from a converged plan and its multipliers (screened pairs added).
WARM_START = {"warm_start_init_point": "yes", "mu_init": 1e-5, "warm_start_bound_push": 1e-6,
              "warm_start_bound_frac": 1e-6, "warm_start_slack_bound_push": 1e-6,
              "warm_start_slack_bound_frac": 1e-6, "warm_start_mult_bound_push": 1e-6}

#: Solvers the OCP can be given to.
SOLVERS = ("ipopt", "fatrop")

#: Return statuses that mean the solver met its own tolerance. FATROP reports a number, 0 when it
#: stops at its tolerance (or on a vanishing search direction at the smallest barrier parameter); its
#: acceptable-level exit, which also returns 0, is switched off (``acceptable_iter`` above ``max_iter``).
CONVERGED = {"ipopt": ("Solve_Succeeded",), "fatrop": ("0",)}

#: Return statuses of a solution at the solver's looser acceptable level: accepted only if every
#: premise re-checked on the plan holds with its full margin.
ACCEPTABLE = {"ipopt": ("Solved_To_Acceptable_Level",), "fatrop": ()}

#: FATROP relaxes the variable bounds by this factor (relative to ``max(1, |bound|)``) and returns the
#: relaxed point; the bounds it is given are shrunk by twice that so the returned inputs keep the true ones.
FATROP_BOUND_RELAX = 1e-8

#: Above this many NLP variables IPOPT's MUMPS uses METIS ordering (5), below it MUMPS's own choice (7).
METIS_ABOVE = 20_000


@dataclass(frozen=True)
class SolverSettings:
    """How to transcribe and solve.

    Attributes
    ----------
    name : {'ipopt', 'fatrop'}
    rk4_steps : int
        RK4 steps per interval for nonlinear closed loops (linear ones are discretised exactly).
    dense_substeps : int
        Fine steps per interval of the witness replay.
    max_iter : int
    tol : float
    print_level : int
        The solver's own output (0 = none).
    initial_guess : {'auto', 'straight', 'waypoints'}
    mumps_pivot_order : int or None
        IPOPT's MUMPS ordering; None chooses by size (:data:`METIS_ABOVE`).
    warm_start : bool
        IPOPT starts from the given primal and dual point with a small barrier parameter
        (:data:`WARM_START_OPTIONS`): for re-solves from a neighbouring solution (``erosion mpc``).
    decomposition : {'auto', 'joint'}
        ``auto``: a swarm whose agents are coupled only by their separations is solved agent by
        agent first (:mod:`erosion_cli.decomposition`); ``joint``: one NLP.
    """

    name: str = "ipopt"
    rk4_steps: int = 1
    dense_substeps: int = 10
    max_iter: int = 3000
    tol: float = 1e-8
    print_level: int = 0
    initial_guess: str = "auto"
    mumps_pivot_order: int | None = None
    warm_start: bool = False
    decomposition: str = "auto"


#: IPOPT options of a warm re-solve: start at the given primal-dual point, with IPOPT's default
#: pushes off the bounds and its adaptive barrier. A replan's start state and tube differ from the
#: previous plan's, so the shifted point violates some rows; pushes of 1e-8 with a monotone barrier
#: from mu = 1e-6 then take 23-26 iterations on the paper's double integrator (K = 50), these 15-18.
WARM_START_OPTIONS = {"warm_start_init_point": "yes"}


def solver_options(settings: SolverSettings, nlp: Nlp) -> tuple[str, dict]:
    """The CasADi plugin name and options of the chosen solver.

    IPOPT gets the derivatives assembled stage by stage (:mod:`erosion_cli.ocp.stagewise`);
    FATROP, which takes no user derivatives, has CasADi differentiate the whole problem.
    """
    common = {"print_time": False}
    if settings.name == "fatrop":
        return "fatrop", {**common, "expand": True, "structure_detection": "auto", "equality": nlp.equality,
                          "fatrop": {"max_iter": settings.max_iter, "tol": settings.tol,
                                     "acceptable_iter": settings.max_iter + 1,
                                     "print_level": settings.print_level}}
    order = settings.mumps_pivot_order
    if order is None:
        order = 5 if nlp.size > METIS_ABOVE else 7
    return "ipopt", {**common, "grad_f": nlp.nlp.grad_f, "jac_g": nlp.nlp.jac_g, "hess_lag": nlp.nlp.hess_lag,
                     "ipopt": {"max_iter": settings.max_iter, "tol": settings.tol,
                               "print_level": settings.print_level, "sb": "yes", "honor_original_bounds": "yes",
                               "mu_strategy": "adaptive", "mumps_pivot_order": order,
                               **(WARM_START_OPTIONS if settings.warm_start else {})}}


def classify(solver: str, status: str) -> tuple[bool, bool]:
    """``(converged, acceptable)`` of a return status of ``solver`` ('ipopt' or 'fatrop')."""
    return status in CONVERGED[solver], status in ACCEPTABLE[solver]
