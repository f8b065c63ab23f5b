"""The sets of a result file: each stored shape name and the class that rebuilds the set from its attributes.

The writer stores ``shape`` and ``attributes()`` of every set (io/hdf5_write.py); the reader gives them
back here, so that only geometry/ knows which class a shape name stands for.
"""

from __future__ import annotations

from collections.abc import Mapping

from .motion import Motion
from .sets import Box, Obstacle, PairSeparation, Polytope, Sphere


def _sphere(name: str, axes: tuple[int, ...], attrs: Mapping) -> Sphere:
    return Sphere(name, axes, attrs["center"], float(attrs["radius"]), Motion.from_attributes(dict(attrs)))


def _box(name: str, axes: tuple[int, ...], attrs: Mapping) -> Box:
    return Box(name, axes, attrs["lower"], attrs["upper"], Motion.from_attributes(dict(attrs)))


def _separation(name: str, axes: tuple[int, ...], attrs: Mapping) -> PairSeparation:
    return PairSeparation(name, axes, float(attrs["distance"]))


def _polytope(name: str, axes: tuple[int, ...], attrs: Mapping) -> Polytope:
    return Polytope(name, axes, attrs["G"], attrs["h"], Motion.from_attributes(dict(attrs)))


#: The class behind each stored shape name, as a builder from ``(name, axes, attributes)``.
_BUILDERS = {"sphere": _sphere, "box": _box, "separation": _separation, "polytope": _polytope}


def set_from_attributes(name: str, shape: str, axes: tuple[int, ...], attrs: Mapping) -> Obstacle:
    """The obstacle or separation a result file stores under ``name``.

    Parameters
    ----------
    name : str
        The set's name.
    shape : str
        Its stored shape name (``sphere``, ``box``, ``separation`` or ``polytope``).
    axes : tuple of int
        Its state coordinates.
    attrs : mapping
        Its stored attributes (``attributes()`` of the set, and of its motion if it has one).

    Raises
    ------
    ValueError
        For a shape name no set class has.
    """
    if shape not in _BUILDERS:
        raise ValueError(f"obstacle {name!r} has unknown shape {shape!r}")
    return _BUILDERS[shape](name, axes, attrs)
