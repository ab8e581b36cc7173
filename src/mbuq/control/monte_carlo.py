"""Monte Carlo for computed torque control: the closed loop at random parameter samples.

Samples of the random variables are drawn with ``numpy.random.default_rng(seed)``
in chunks; each chunk's closed loop is integrated as one batch
(:func:`~mbuq.control.simulate.simulate`), and the statistics of position,
velocity, error and force at every time point are merged across chunks with
:class:`~mbuq.uq.statistics.RunningMoments` (exact pairwise merges, so memory
is bounded and the result does not depend on the chunk size). Standard errors
of mean and std come with the result.

In the ``plant`` setting ``motion="closed-form"`` skips the integration: the
motion is the same for every sample, and each sample only costs the inverse
dynamics along it (the way the thesis's Monte Carlo can be read). The default,
``motion="integrate"``, solves the closed loop per sample.
"""

from __future__ import annotations

import time

import numpy as np

from ..uq.statistics import RunningMoments
from .closed_form import plant_motion
from .result import CONTROL_LEVELS, moments_result
from .simulate import simulate

__all__ = ["monte_carlo", "DEFAULT_SAMPLES", "DEFAULT_CHUNK"]

#: Default number of samples.
DEFAULT_SAMPLES = 10_000
#: Samples integrated together as one batch.
DEFAULT_CHUNK = 2_000


def _draw(problem, n: int, rng) -> np.ndarray:
    return np.column_stack([d.sample(n, rng) for d in problem.distributions])


def inverse_dynamics(problem, parameters: np.ndarray, motion: dict) -> np.ndarray:
    """f = M(q; s) q̈ + N(q, q̇; s) along one motion for a batch of parameter sets.

    Parameters
    ----------
    parameters : ndarray, shape (B, m)
    motion : dict
        ``q``, ``qd``, ``qdd`` of shape ``(n_t, n)``.

    Returns
    -------
    ndarray, shape (B, n_t, n)
    """
    model = problem.dynamics_model
    s = parameters[:, None, :]
    mass = model.mass.numpy(motion["q"], s)
    return (np.einsum("btij,tj->bti", mass, motion["qdd"])
            + model.bias.numpy(motion["q"], motion["qd"], s))


def monte_carlo(problem, *, samples=None, seed=None, grid=None, chunk: int = DEFAULT_CHUNK,
                controller_model=None, motion: str = "integrate", solver=None, **unused):
    """Monte Carlo propagation through the closed loop; see the module docstring.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A control problem.
    samples : int, optional
        Number of parameter samples; with ``grid=True`` the number of values
        per variable. Default: the file's ``[analysis] samples``, else
        :data:`DEFAULT_SAMPLES`.
    seed : int, optional
        Seed of the generator (default: the file's ``[analysis] seed``, else
        drawn from fresh entropy; reported either way).
    grid : bool, optional
        The thesis's design: ``samples`` random values per variable and all
        ``samples ** N_u`` combinations (default: ``[analysis] grid``, else False).
    chunk : int
        Samples per integrated batch.
    controller_model : {"plant", "nominal"}, optional
        Overrides the file's setting.
    motion : {"integrate", "closed-form"}
        ``"closed-form"`` (plant setting only) reuses the exact motion.
    solver : dict, optional
        ``solve_ivp`` settings overriding :data:`~mbuq.control.simulate.SOLVER`.

    Returns
    -------
    PropagationResult
    """
    start = time.perf_counter()
    analysis = problem.analysis
    samples = analysis.get("samples", DEFAULT_SAMPLES) if samples is None else samples
    seed = analysis.get("seed") if seed is None else seed
    grid = bool(analysis.get("grid", False) if grid is None else grid)
    setting = controller_model or problem.control.controller_model
    if setting not in ("plant", "nominal"):
        raise ValueError(f"unknown controller_model {setting!r}; expected 'plant' or 'nominal'")
    if motion not in ("integrate", "closed-form"):
        raise ValueError(f"unknown motion {motion!r}; expected 'integrate' or 'closed-form'")
    if motion == "closed-form" and setting != "plant":
        raise ValueError("motion='closed-form' holds only for controller_model='plant'")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or \
            samples < (1 if grid else 2):
        raise ValueError(f"samples must be an integer >= 2, got {samples!r}")
    if isinstance(chunk, bool) or int(chunk) != chunk or chunk < 1:
        raise ValueError(f"chunk must be a positive integer, got {chunk!r}")
    if not problem.random_variables:
        raise ValueError(f"problem {problem.name!r} has no random variables")
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % 2**32)
    rng = np.random.default_rng(seed)
    per_variable = None
    if grid:
        # Full factorial: every combination of the drawn values (first variable slowest).
        per_variable = _draw(problem, int(samples), rng)
        samples = int(samples) ** per_variable.shape[1]
    controller = None if setting == "plant" else problem.nominal_parameters
    exact = plant_motion(problem) if motion == "closed-form" else None
    moments = {level: RunningMoments() for level in CONTROL_LEVELS}
    nfev = 0
    done = 0
    while done < samples:
        count = min(int(chunk), int(samples) - done)
        if per_variable is None:
            random = _draw(problem, count, rng)
        else:
            index = np.unravel_index(np.arange(done, done + count),
                                     (per_variable.shape[0],) * per_variable.shape[1])
            random = np.column_stack([per_variable[i, j] for j, i in enumerate(index)])
        parameters = problem.parameter_values(random)
        if exact is None:
            loop = simulate(problem, parameters, controller, solver=solver)
            levels = loop.levels()
            nfev += loop.nfev
        else:
            shape = (count,) + exact["q"].shape
            levels = {"position": np.broadcast_to(exact["q"], shape),
                      "velocity": np.broadcast_to(exact["qd"], shape),
                      "error": np.broadcast_to(exact["error"], shape),
                      "force": inverse_dynamics(problem, parameters, exact)}
        for level in CONTROL_LEVELS:
            moments[level] = moments[level].update(levels[level])
        done += count
    wall = time.perf_counter() - start
    return moments_result(problem, moments, "monte-carlo", wall, samples=int(samples),
                          seed=seed, extra={"controller_model": setting, "motion": motion,
                                            "nfev": nfev, "chunk": int(chunk), "grid": grid,
                                            "samples_per_variable": None if per_variable is None
                                            else int(per_variable.shape[0])})
