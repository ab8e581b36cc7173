"""Warnings for PCE results whose model is not smooth inside the support.

A polynomial chaos expansion converges spectrally for smooth quantities only. Where
an ``abs`` (or another non-smooth call, :mod:`mbuq.model.nonsmooth`) of a
problem's constraints, outputs, driven motion or parameter definitions changes
the sign of its argument between the nodes a PCE method solved at, at some
time, its kink lies inside the support, and the result says so in
:attr:`~mbuq.engine.result.PropagationResult.warnings`. A problem without such
calls (or a model that is not a kinematic chain) costs one look at its
expressions.
"""

from __future__ import annotations

import weakref

import numpy as np

from ..model.nonsmooth import NonSmoothSet

__all__ = ["kink_warnings"]

#: ``{problem: NonSmoothSet}``, so a problem's expressions are searched once.
_SETS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _nonsmooth(problem) -> NonSmoothSet | None:
    try:
        found = _SETS.get(problem)
        if found is None:
            found = _SETS[problem] = NonSmoothSet(problem)
    except TypeError:  # an unhashable or weakly unreferenceable definition
        found = NonSmoothSet(problem)
    return found


def kink_warnings(model, setup, solution) -> tuple:
    """Warnings (strings) for the non-smooth calls whose argument changes sign over the
    nodes of ``setup`` (a :class:`~mbuq.engine.spectral.SpectralSetup`) at some time,
    given the model's ``solution`` there; ``()`` when there are none.

    Only definitions with kinematic expressions (``symbolic``, ``coordinates``; not a
    closed loop's ``[dynamics]``) are searched. Dependent coordinates and their
    velocities are read from the solution's position and velocity levels by name.
    """
    problem = getattr(model, "problem", None)
    if problem is None or not hasattr(problem, "coordinates") or \
            getattr(problem, "is_control", True):
        return ()
    found = _nonsmooth(problem)
    if not found.terms:
        return ()
    names = list(model.quantities)
    values = solution.values or {}
    coordinates, velocities = {}, {}
    for level, into in (("position", coordinates), ("velocity", velocities)):
        if level in values:
            for j, name in enumerate(names):
                into[name] = values[level][j]
    times = model.times
    changes = found.sign_changes(setup.points, coordinates, velocities, times)
    warnings = []
    for term, where in zip(found.terms, changes):
        if not where.size:
            continue
        variables = found.randomness(term, model.random_variables)
        what = "its jump" if term.is_jump else "its kink"
        if term.function == "atan2":
            what = "its branch cut (a jump of 2 pi)"
        when = ""
        if times is not None:
            t = np.asarray(times)
            when = f" at t={t[where[0]]:.6g} s"
            if where.size > 1:
                when += f" (and at {where.size - 1} more of the {t.size} times)"
        warnings.append(
            f"{term.where} {term.key!r}: {term.text} has {what} inside the support of "
            f"{variables}{when}: PCE converges slowly there; compare with monte-carlo")
    return tuple(warnings)
