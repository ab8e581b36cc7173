"""Whether a problem's random inertials stay physical: shared by every model with masses."""

from __future__ import annotations

import numpy as np

from ..errors import NonPhysicalParameterError

__all__ = ["check_tails", "with_violations", "TAIL_PROBABILITY"]

#: Probability of each tail of an unbounded random variable that PCE methods check for
#: unphysical inertials (a normal mass): at most 1e-6 of the measure may be unphysical.
TAIL_PROBABILITY = 1e-6


def with_violations(problem, x, lines: list) -> list:
    """A failure message's per-sample ``lines`` (lists of strings, for samples ``x`` of
    shape ``(n_random, B)``) with what is unphysical in each sample's inertials."""
    parameters = problem.parameter_values(np.asarray(x, dtype=float).T)
    return [line + why for line, why in zip(lines, problem.dynamics_model.violations(parameters))]


def check_tails(problem) -> None:
    """Refuse an unbounded random variable that makes an inertial unphysical (a body's or a
    robot link's) with a probability above :data:`TAIL_PROBABILITY` (a normal mass of
    large std).

    The PCE methods screen their nodes and probes, which reach farther into a normal tail
    as the order grows: without this, a run at order 1 would accept what one at order 3
    refuses. One variable at a time, the others at their means.

    Raises
    ------
    NonPhysicalParameterError
        Naming the variable, the value reached and what is unphysical there.
    """
    means = problem.nominal_random
    for j, (name, d) in enumerate(zip(problem.random_variable_names, problem.distributions)):
        low, high = d.support
        ends = [p for p, end in ((TAIL_PROBABILITY, low), (1 - TAIL_PROBABILITY, high))
                if not np.isfinite(end)]
        if not ends:
            continue
        x = np.repeat(means[:, None], len(ends), axis=1)
        x[j] = [float(d.ppf(p)) for p in ends]
        parameters = problem.parameter_values(x.T)
        for column, why in enumerate(problem.dynamics_model.violations(parameters)):
            if why:
                raise NonPhysicalParameterError(
                    f"problem {problem.name!r}: {name} ~ {d!r} reaches unphysical values "
                    f"with a probability above {TAIL_PROBABILITY:g}: at {name}="
                    f"{x[j, column]:.6g}, {'; '.join(why)}; use a bounded distribution "
                    "(uniform, beta) or a smaller spread")
