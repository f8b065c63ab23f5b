"""Initial guesses of the eroded OCP: the straight line, waypoints, a stored plan, a planned path.

An initial guess is a state trajectory at the nodes with inputs and
references; it only decides where the solver starts, never what is accepted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.sets import moves, workspace_of
from .planner import plan_path
from .planner_records import Keepout


@dataclass(frozen=True)
class InitialGuess:
    """Where the solver starts.

    Attributes
    ----------
    label : str
        How it was made, for the report.
    x : ndarray, shape (N+1, n)
    u : ndarray, shape (N, p)
    x_ref : ndarray, shape (N, n)
    """

    label: str
    x: np.ndarray
    u: np.ndarray
    x_ref: np.ndarray


def straight(t: np.ndarray, start: np.ndarray, goal: np.ndarray, p: int) -> InitialGuess:
    """The straight line from start to goal at constant speed, zero input, reference on the line."""
    tau = (t - t[0]) / (t[-1] - t[0])
    x = start[None, :] + tau[:, None] * (goal - start)[None, :]
    return InitialGuess("straight line", x, np.zeros((t.size - 1, p)), x[:-1].copy())


def held(t: np.ndarray, start: np.ndarray, p: int) -> InitialGuess:
    """The start held for the whole horizon (a guess for goals that need not be reached)."""
    x = np.repeat(start[None, :], t.size, axis=0)
    return InitialGuess("start held", x, np.zeros((t.size - 1, p)), x[:-1].copy())


def through(t: np.ndarray, start: np.ndarray, goal: np.ndarray, p: int, axes: tuple[int, ...],
            points: np.ndarray, label: str) -> InitialGuess:
    """The straight-line guess with the coordinates ``axes`` replaced by a polyline through ``points``.

    The polyline (start, points..., goal in those coordinates) is run through at
    constant speed along its arc length, so its time profile matches the
    straight line's; the other coordinates keep the straight line.

    Parameters
    ----------
    t : ndarray, shape (N+1,)
    start, goal : ndarray, shape (n,)
    p : int
        Number of inputs.
    axes : tuple of int
        State components of the polyline.
    points : ndarray, shape (m, d)
        Intermediate points in those components.
    label : str
    """
    base = straight(t, start, goal, p)
    vertices = np.vstack([start[list(axes)], np.asarray(points, float).reshape(-1, len(axes)), goal[list(axes)]])
    lengths = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    tau = (t - t[0]) / (t[-1] - t[0]) * arc[-1]
    x = base.x.copy()
    for j, i in enumerate(axes):
        x[:, i] = np.interp(tau, arc, vertices[:, j])
    return InitialGuess(label, x, base.u, x[:-1].copy())


def from_plan(label: str, t: np.ndarray, plan_t: np.ndarray, x: np.ndarray, u: np.ndarray,
              x_ref: np.ndarray) -> InitialGuess:
    """A stored plan (e.g. ``--warm-start RESULT.h5``), interpolated onto the node times t."""
    if plan_t.size == t.size and np.allclose(plan_t, t):
        return InitialGuess(label, x, u, x_ref)
    mids = 0.5 * (t[:-1] + t[1:])
    held = np.clip(np.searchsorted(plan_t, mids, side="right") - 1, 0, u.shape[0] - 1)
    xs = np.column_stack([np.interp(t, plan_t, x[:, i]) for i in range(x.shape[1])])
    return InitialGuess(label, xs, u[held], x_ref[held])


@dataclass(frozen=True)
class PlannedGuess:
    """What the geometric planner found for the initial guess.

    Attributes
    ----------
    guess : InitialGuess or None
        The straight-line guess with every blocked coordinate group replaced by a planned
        path; None when the straight line is clear in every group (or nothing could be planned).
    blocked : tuple of str
        Proofs that no plan exists: for a group, no passage even at the erosion of t = 0,
        the smallest of the horizon (one sentence each).
    notes : tuple of str
        How each blocked group was planned (the erosion fraction it fits).
    complete : bool
        Every blocked group was planned at the largest erosion; otherwise the path is a
        compromise (a smaller erosion) and another guess may lead to a better plan.
    """

    guess: InitialGuess | None
    blocked: tuple[str, ...]
    notes: tuple[str, ...]
    complete: bool


#: Erosion fractions between the smallest (t = 0) and the largest (t = T) that the planner tries.
PLANNING_STEPS = 6


def _group_keepouts(sets: list, axes: tuple[int, ...], depth: dict[str, float], factor: float) -> list[Keepout]:
    """Fixed obstacles of a coordinate group as keep-outs; an obstacle that moves is left to the optimiser."""
    return [Keepout(st.name, st.distance, depth[st.name] * factor) for st in sets
            if st.axes == axes and st.solid and not moves(st)]


def _coordinate_groups(sets: list) -> list[tuple[int, ...]]:
    """The coordinate groups (state indices, at most 3) of the obstacles, in order of first appearance."""
    groups: list[tuple[int, ...]] = []
    for st in sets:
        if st.solid and st.axes not in groups and len(st.axes) <= 3:
            groups.append(st.axes)
    return groups


def _planning_box(sets: list, axes: tuple[int, ...], z: np.ndarray, workspace, depth: dict[str, float]
                  ) -> tuple[np.ndarray, np.ndarray, float]:
    """The planner's box in the coordinates ``axes`` and the depth of its walls: the workspace eroded by its
    depth, or (``workspace`` None) a box with room around the straight line ``z`` (d, N+1) and the group's sets,
    whose faces are no constraint."""
    if workspace is not None:
        return workspace.lower, workspace.upper, depth[workspace.name]
    points = np.hstack([z] + [np.column_stack(st.bounding_box()) for st in sets if st.axes == axes and st.solid])
    room = np.maximum(1.0, 0.5 * (points.max(axis=1) - points.min(axis=1)))
    return points.min(axis=1) - room, points.max(axis=1) + room, 0.0


def _first_path(sets: list, axes: tuple[int, ...], depth: dict[str, float], smallest: float, lower: np.ndarray,
                upper: np.ndarray, z: np.ndarray, wall: float):
    """The first path the planner finds from the largest erosion down to ``smallest`` of it, the fraction it
    was found at, and the last planning (whose obstruction says why when there is no path: path None)."""
    for factor in np.geomspace(1.0, max(smallest, 1e-6), PLANNING_STEPS):
        planning = plan_path(_group_keepouts(sets, axes, depth, factor), lower, upper, z[:, 0], z[:, -1],
                             wall * factor)
        if planning.path is not None:
            return planning.path, factor, planning
    return None, None, planning


def planned(t: np.ndarray, start: np.ndarray, goal: np.ndarray, fixed: tuple[int, ...], p: int, sets: list,
            depth: dict[str, float], smallest: float, state_names: tuple[str, ...]) -> PlannedGuess:
    """Plan a path around the inflated obstacles in every coordinate group where the straight line is blocked.

    Parameters
    ----------
    t : ndarray, shape (N+1,)
    start, goal : ndarray, shape (n,)
    fixed : tuple of int
        The goal components imposed by equality.
    p : int
        Number of inputs.
    sets : list of ConstraintSet
        Obstacles, separations (ignored) and the workspace.
    depth : dict
        The largest erosion depth (at T) of every set, by name.
    smallest : float
        The erosion at t = 0 as a fraction of the largest (the radius is non-decreasing).
    state_names : tuple of str
        For the sentences.

    Notes
    -----
    The erosion grows along the horizon, but the planner takes one clearance: it
    tries the largest erosion first and, where that leaves no passage, smaller
    fractions down to the erosion at t = 0. A path found at a fraction is only a
    guess. No passage even at t = 0's erosion proves that no plan exists when
    the wall is closed by the obstacles alone or with the workspace's faces (a
    box drawn around the scene is no constraint, so a wall that ends on its
    faces proves nothing) and the goal is imposed in every coordinate of the
    group (otherwise the plan need not get past the wall).
    """
    groups = _coordinate_groups(sets)
    workspace = workspace_of(sets)
    line = straight(t, start, goal, p)
    x = line.x.copy()
    changed, blocked, notes, complete = False, [], [], True
    for axes in groups:
        names = [state_names[i] for i in axes]
        z = line.x[:, list(axes)].T
        keep = _group_keepouts(sets, axes, depth, 1.0)
        if all(np.all(k.distance(z) >= k.clearance) for k in keep):
            continue
        bounded = workspace is not None and workspace.axes == axes
        lower, upper, wall = _planning_box(sets, axes, z, workspace if bounded else None, depth)
        found, fraction, planning = _first_path(sets, axes, depth, smallest, lower, upper, z, wall)
        if found is None:
            wall = planning.obstruction
            # A wall closed by the faces of a box drawn around the scene proves nothing; one that the
            # obstacles close alone (a ring), or with the workspace's faces, does.
            proof = (bounded or not wall.faces) and all(i in fixed for i in axes)
            if proof and wall.kind in ("separated", "empty"):
                blocked.append(f"in ({', '.join(names)}): " + wall.describe(names) + " even at the erosion of t = 0")
            continue
        x[:, list(axes)] = found.sample((t - t[0]) / (t[-1] - t[0])).T
        changed, complete = True, complete and fraction == 1.0
        notes.append(f"in ({', '.join(names)}) a path planned around the obstacles inflated by "
                     f"{fraction:.0%} of the largest erosion")
    guess = InitialGuess("planned path", x, line.u, x[:-1].copy()) if changed else None
    return PlannedGuess(guess, tuple(blocked), tuple(notes), complete)
