"""Reading and validating TOML problem files (format: ``docs/problem-files.md``).

:func:`load` reads a file, :func:`loads` a string; both return a
:class:`~mbuq.model.problem.Problem` or raise
:class:`~mbuq.errors.ProblemFileError` (a ``ValueError``) whose message names
the file, the key and the offending value. Expressions are parsed by the
whitelisting parser of :mod:`mbuq.model.expressions`; nothing in a file is
ever executed.
"""

from __future__ import annotations

import keyword
import math
import tomllib
from pathlib import Path

import numpy as np
import sympy

from ..errors import DistributionError, ProblemFileError
from ..model.dynamics import Dynamics
from ..model.expressions import (
    RESERVED,
    differentiate,
    numeric_value,
    parse_expression,
    parse_value,
)
from ..model.options import OPTIONS, analysis_keys, methods_for
from ..model.problem import (
    MAX_TIME_STEPS,
    Coordinate,
    Equation,
    Parameter,
    Problem,
    RandomVariable,
    TimeGrid,
)
from ..pce.distributions import Normal, Uniform, distribution_from_dict
from ..pce.inputs import GaussianCopula, check_correlation
from .control_file import CONTROL_SECTIONS, check_mass_matrix, control_problem
from .data_file import measured
from .dynamics_file import energies, generalized_forces
from .robot_file import robot_problem
from .text_file import read_text

__all__ = ["load", "loads", "SECTIONS"]

#: Top-level keys a problem file may hold. Later analyses add their sections here.
SECTIONS = (
    "name",
    "description",
    "parameters",
    "germs",
    "correlation",
    "coordinates",
    "constraints",
    "outputs",
    "motion",
    "analysis",
    # dynamics (mbuq.io.dynamics_file) and control problems (mbuq.io.control_file)
    "bodies",
    "dynamics",
    "trajectory",
    "control",
    "time",
    # robots (mbuq.io.robot_file)
    "robot",
)

_GERM_SHORTHANDS = {"uniform": lambda: Uniform(-1.0, 1.0), "normal": lambda: Normal(0.0, 1.0)}
_DRIVEN_KEYS = ("driven", "value", "velocity", "acceleration")
_DEPENDENT_KEYS = ("driven", "guess")


#: Largest problem file accepted: far above any mechanism's text (the examples are ~2 KB).
MAX_FILE_BYTES = 10 * 2**20

#: Largest shape parameter (beta's alpha and beta, gamma's shape) accepted: beyond it the
#: distribution is numerically a normal one (write it as one), and the Jacobi/Laguerre
#: quadrature of its polynomial chaos degrades and then fails (overflow near 1e150).
MAX_SHAPE = 1e6
_SHAPE_KEYS = {"beta": ("alpha", "beta"), "gamma": ("shape",)}


def load(path) -> Problem:
    """Read and validate a TOML problem file.

    Parameters
    ----------
    path : str or os.PathLike
        The file. Messages name it as given.

    Returns
    -------
    Problem

    Raises
    ------
    ProblemFileError
        If the file cannot be read, is not TOML, or is invalid; the message
        names the file, key and value.

    Examples
    --------
    >>> import mbuq
    >>> problem = mbuq.load("examples/fourbar_1d.toml")   # from the repository's root
    >>> problem.kind, problem.random_variable_names, problem.dependent_names
    ('kinematic', ('L1',), ('theta2', 'theta3'))
    >>> mbuq.load("missing.toml")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    mbuq.errors.ProblemFileError: missing.toml: cannot read the problem file (No such file ...)
    """
    source = str(path)
    return loads(read_text(path, source, "problem file", MAX_FILE_BYTES), source=source)


def loads(text: str, source: str = "<string>") -> Problem:
    """Parse and validate a problem given as TOML text; ``source`` names it in messages.

    Files the text names (a measured input's ``file``, a robot's ``urdf``) are relative to
    the directory of ``source`` when it is a path, else (``"<string>"``) to the current
    directory.

    Examples
    --------
    >>> import mbuq
    >>> text = '''
    ... [parameters]
    ... L = { distribution = "normal", mean = 1.0, std = 0.01 }
    ... [coordinates]
    ... phi = { driven = true, value = "30 deg" }
    ... [outputs]
    ... x = "L*sin(phi)"
    ... '''
    >>> x = mbuq.propagate(mbuq.loads(text), "nisp", order=1)["position"]["x"]
    >>> print(f"{x.mean:.4f} {x.std:.4f}")   # L sin 30 deg: 0.5 and 0.01 * 0.5
    0.5000 0.0050
    >>> mbuq.loads(text + "[analysis]\\nnodez = 3\\n", source="p.toml")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    mbuq.errors.ProblemFileError: p.toml: analysis.nodez: unknown key for a kinematic problem; ...
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(f"{source}: not valid TOML: {exc}") from None
    return _Loader(data, source).problem()


class _Loader:
    def __init__(self, data: dict, source: str):
        self.data, self.source = data, source
        self.symbols: dict[str, sympy.Symbol] = {"t": sympy.Symbol("t", real=True)}
        self.declared: dict[str, str] = {}  # name -> section, to refuse duplicates
        self.means: dict[sympy.Symbol, float] = {}  # random variable -> mean (the nominal)

    # -- helpers ---------------------------------------------------------------
    def err(self, key: str, value, reason: str) -> ProblemFileError:
        shown = f" = {value!r}" if value is not None else ""
        return ProblemFileError(f"{self.source}: {key}{shown}: {reason}")

    def where(self, key: str) -> str:
        return f"{self.source}: {key}"

    def table(self, name: str, required: bool = False) -> dict:
        value = self.data.get(name)
        if value is None:
            if required:
                raise self.err(f"[{name}]", None, "this section is required")
            return {}
        if not isinstance(value, dict):
            raise self.err(name, value, f"expected a table [{name}]")
        return value

    def declare(self, section: str, name: str) -> sympy.Symbol:
        key = f"{section}.{name}"
        if not name.isidentifier() or not name.isascii() or keyword.iskeyword(name):
            raise self.err(key, None, f"{name!r} is not a valid name (letters, digits and _, "
                                      "not starting with a digit, not a Python keyword)")
        if name in RESERVED:
            raise self.err(key, None, f"{name!r} is reserved (functions, pi and the time t)")
        if name in self.declared:
            raise self.err(key, None, f"{name!r} is already declared in [{self.declared[name]}]")
        self.declared[name] = section
        self.symbols[name] = sympy.Symbol(name, real=True)
        return self.symbols[name]

    def names(self, *sections: str, time: bool = False) -> dict:
        names = {n: self.symbols[n] for n, sec in self.declared.items() if sec in sections}
        if time:
            names["t"] = self.symbols["t"]
        return names

    def forbidden(self, allowed: tuple, time: bool, context: str) -> dict:
        reasons = {
            "germs": "germs may only appear in [parameters]; define a parameter from the germ",
            "coordinates": f"{context} may not depend on coordinates",
            "velocities": f"{context} may not depend on velocities",
            "parameters": f"{context} may not depend on parameters",
            "robot": "URDF quantities are not names of expressions",
        }
        out = {n: reasons[s] for n, s in self.declared.items() if s not in allowed}
        if not time:
            # [motion] (kinematics) and [time] (control) are the two sections defining t.
            has_time = self.data.get("motion") or self.data.get("time")
            out["t"] = (f"{context} may not depend on the time t" if has_time
                        else "the time t is only defined when the file has a [motion] section")
        return out

    def constant(self, key: str, value, names=None) -> float:
        """A number, or a constant expression such as ``"30 deg"`` or ``"pi/6"``
        (``names``: named numbers it may use, ``{name: sympy.Float}``)."""
        expr = parse_value(value, names or {}, where=self.where(key))
        if expr.free_symbols:
            raise self.err(key, value, "expected a constant")
        number = numeric_value(expr)
        if not math.isfinite(number):
            raise self.err(key, value, "expected a finite real number")
        return number

    def distribution(self, key: str, spec: dict, names=None):
        if spec.get("distribution") == "data":  # measured values: mbuq.io.data_file
            return measured(self, key, spec, names)
        numbers = {}
        for k, v in spec.items():
            if k == "distribution":
                numbers[k] = v
            else:
                numbers[k] = self.constant(f"{key}.{k}", v, names)
        for k in _SHAPE_KEYS.get(numbers.get("distribution"), ()):
            if k in numbers and abs(numbers[k]) > MAX_SHAPE:
                raise self.err(f"{key}.{k}", spec[k],
                               f"shape parameter above {MAX_SHAPE:g}: the distribution is then "
                               "numerically a normal one (write it as a normal distribution), "
                               "and its polynomial chaos cannot be computed in floating point")
        try:
            dist = distribution_from_dict(numbers)
        except DistributionError as exc:
            raise self.err(key, spec, str(exc)) from None
        except (ArithmeticError, ValueError, TypeError) as exc:
            raise self.err(key, spec, f"the distribution cannot be built in floating point "
                                      f"({type(exc).__name__}: {exc})") from None
        # The statistics every method uses must exist in floating point: a beta with
        # alpha = beta = 1e300, a normal with std = 1e300 overflow its variance.
        try:
            with np.errstate(all="ignore"):
                stats = {"mean": dist.mean, "variance": dist.var, "support": dist.support}
        except (ArithmeticError, ValueError, TypeError) as exc:
            raise self.err(key, spec, "its mean and variance cannot be computed in floating point "
                                      f"({type(exc).__name__}: {exc}); rescale the "
                                      "parameter (e.g. other units)") from None
        mean, variance = stats["mean"], stats["variance"]
        if any(math.isnan(b) for b in stats["support"]) or not (
                math.isfinite(mean) and math.isfinite(variance) and variance > 0):
            raise self.err(key, spec, "its mean and variance must be finite, the variance "
                                      f"positive, in floating point; got mean {mean:g}, "
                                      f"variance {variance:g}, support {stats['support']}; "
                                      "rescale the parameter (e.g. other units)")
        return dist

    # -- sections ------------------------------------------------------------
    def problem(self) -> Problem:
        unknown = [k for k in self.data if k not in SECTIONS]
        if unknown:
            raise self.err(unknown[0], None,
                           f"unknown top-level key; expected one of {list(SECTIONS)}")
        name = self.data.get("name", Path(self.source).stem)
        if not isinstance(name, str):
            raise self.err("name", name, "expected a string")
        description = self.data.get("description", "")
        if not isinstance(description, str):
            raise self.err("description", description, "expected a string")
        if "robot" in self.data:
            return robot_problem(self, name, description)
        if any(section in self.data for section in CONTROL_SECTIONS):
            return control_problem(self, name, description)

        random_variables = self.germs()
        parameters, param_rvs = self.parameters()
        random_variables += param_rvs
        coordinates = self.coordinates()
        velocities = self.velocities([c.name for c in coordinates])
        constraints = self.equations("constraints", "constraints")
        outputs = self.equations("outputs", "outputs")
        self.check_structure(coordinates, constraints)
        dynamics = self.dynamics(coordinates, velocities, constraints, outputs, parameters)
        problem = Problem(
            name=name,
            source=self.source,
            symbols=dict(self.symbols),
            parameters=tuple(parameters),
            random_variables=tuple(random_variables),
            coordinates=tuple(coordinates),
            constraints=tuple(constraints),
            outputs=tuple(outputs),
            motion=self.motion(),
            analysis=self.analysis(),
            description=description,
            dynamics=dynamics,
            correlation=self.correlation(random_variables),
        )
        if dynamics is not None:
            check_mass_matrix(self, problem)
        return problem

    def dynamics(self, coordinates, velocities, constraints, outputs, parameters):
        """The masses of a kinematic file (``[bodies]`` or ``[dynamics]``), or None: with
        them it also reports the driving forces and the constraint reactions."""
        if "bodies" not in self.data and "dynamics" not in self.data:
            return None
        q = [self.symbols[c.name] for c in coordinates]
        names = [c.name for c in coordinates]
        kinetic, potential, bodies = energies(self, q, velocities, parameters)
        forces = generalized_forces(self, names)
        taken = {c.name: "[coordinates]" for c in coordinates}
        taken.update({e.name: "[outputs]" for e in outputs})
        for e in constraints:
            if e.name in taken:
                raise self.err(f"constraints.{e.name}", None, f"{e.name!r} names a quantity "
                               f"of {taken[e.name]}; with dynamics, each constraint's "
                               "reaction is reported under its name: rename it")
        return Dynamics(kinetic, potential, tuple(forces), tuple(velocities), (), bodies)

    def germs(self) -> list:
        out = []
        for name, spec in self.table("germs").items():
            key = f"germs.{name}"
            self.declare("germs", name)
            if isinstance(spec, str):
                make = _GERM_SHORTHANDS.get(spec.lower())
                if make is None:
                    raise self.err(key, spec, f"expected {sorted(_GERM_SHORTHANDS)} or a "
                                              "distribution table")
                dist = make()
            elif isinstance(spec, dict):
                dist = self.distribution(key, spec)
            else:
                raise self.err(key, spec, "expected 'uniform', 'normal' or a distribution table")
            out.append(RandomVariable(name, dist, "germs"))
            self.means[self.symbols[name]] = dist.mean
        return out

    def correlation(self, random_variables) -> tuple:
        """The Gaussian copulas of ``[correlation]``: one table (``variables``, ``matrix``)
        or an array of tables ``[[correlation]]``, one per group of coupled variables."""
        raw = self.data.get("correlation")
        if raw is None:
            return ()
        tables = raw if isinstance(raw, list) else [raw]
        names = [rv.name for rv in random_variables]
        copulas, group_of = [], {}
        for i, table in enumerate(tables):
            key = f"correlation[{i}]" if isinstance(raw, list) else "correlation"
            if not isinstance(table, dict):
                raise self.err(key, table, "expected a table with 'variables' (names of random "
                                           "variables) and 'matrix' (their correlation)")
            unknown = sorted(set(table) - {"variables", "matrix"})
            if unknown:
                raise self.err(f"{key}.{unknown[0]}", table[unknown[0]],
                               "unknown key; expected 'variables' and 'matrix'")
            for required in ("variables", "matrix"):
                if required not in table:
                    raise self.err(f"[{key}]", None, f"'{required}' is required")
            variables = table["variables"]
            if not isinstance(variables, list) or len(variables) < 2 or \
                    not all(isinstance(v, str) for v in variables):
                raise self.err(f"{key}.variables", variables, "expected a list of at least two "
                                                              "names of random variables")
            for v in variables:
                if v not in names:
                    what = (f"{v!r} is declared in [{self.declared[v]}] but is not random"
                            if v in self.declared else f"{v!r} is not declared")
                    raise self.err(f"{key}.variables", variables,
                                   f"{what}; a copula couples random variables (parameters "
                                   f"with a distribution, germs): {names}")
                if variables.count(v) > 1:
                    raise self.err(f"{key}.variables", variables, f"{v!r} is named twice")
                if v in group_of:
                    raise self.err(f"{key}.variables", variables,
                                   f"{v!r} is already coupled by {group_of[v]}; a variable "
                                   "belongs to one copula (merge the two into one matrix)")
                group_of[v] = key
            matrix = table["matrix"]
            if not isinstance(matrix, list) or not all(
                    isinstance(row, list) and all(isinstance(x, (int, float))
                                                  and not isinstance(x, bool) for x in row)
                    for row in matrix):
                raise self.err(f"{key}.matrix", matrix, f"expected a list of {len(variables)} "
                                                        f"rows of {len(variables)} numbers")
            try:
                check_correlation(matrix, len(variables))
            except ValueError as exc:
                raise self.err(f"{key}.matrix", matrix,
                               f"the correlation of {variables}: {exc}") from None
            copulas.append(GaussianCopula(tuple(variables), tuple(map(tuple, matrix))))
        return tuple(copulas)

    def parameters(self):
        raw = self.table("parameters")
        for name in raw:
            self.declare("parameters", name)
        names = self.names("germs", "parameters")
        forbidden = self.forbidden(("germs", "parameters"), time=False,
                                   context="parameters")
        definitions, kinds, dists, rvs = {}, {}, {}, []
        for name, value in raw.items():
            key = f"parameters.{name}"
            if isinstance(value, dict):
                dists[name] = self.distribution(key, value)
                definitions[name], kinds[name] = self.symbols[name], "distribution"
                rvs.append(RandomVariable(name, dists[name], "parameters"))
            else:
                expr = parse_value(value, names, where=self.where(key), forbidden=forbidden)
                definitions[name] = expr
                kinds[name] = "expression" if expr.free_symbols else "number"
        for name, dist in dists.items():
            self.means[self.symbols[name]] = dist.mean
        resolved = self.resolve(definitions, kinds, raw)
        params = [Parameter(n, kinds[n], definitions[n], resolved[n], dists.get(n)) for n in raw]
        return params, rvs

    def resolve(self, definitions: dict, kinds: dict, raw: dict) -> dict:
        """Each parameter as an expression of the random variables; refuse cycles, and
        parameters whose nominal value (random variables at their means) is not finite.

        Definitions are visited in dependency order (iteratively: a chain of thousands
        of parameters is fine) and substituted unevaluated, so that a chain
        ``p_i = p_{i-1} + sin(p_{i-1})/1000`` shares ``p_{i-1}`` instead of copying it,
        and no number is computed exactly (``A**1000`` of ``A = 10**299``). The kernels
        compute parameters from the definitions (``SymbolicModel.parameter_assignments``).
        """
        psyms = {self.symbols[n]: n for n in definitions}
        order: list[str] = []
        state: dict[str, str] = {}

        def deps(name: str) -> list:
            if kinds[name] == "distribution":
                return []
            return sorted(psyms[s] for s in definitions[name].free_symbols if s in psyms)

        for root in definitions:
            stack = [(root, False, [root])]
            while stack:
                name, expanded, path = stack.pop()
                if state.get(name) == "done":
                    continue
                if expanded:
                    state[name] = "done"
                    order.append(name)
                    continue
                state[name] = "visiting"
                stack.append((name, True, path))
                for dep in reversed(deps(name)):
                    if state.get(dep) == "visiting":
                        cycle = path[path.index(dep):] + [dep]
                        raise self.err(f"parameters.{cycle[0]}", None,
                                       f"circular definition: {' -> '.join(cycle)}")
                    if state.get(dep) != "done":
                        stack.append((dep, False, path + [dep]))

        resolved: dict[str, sympy.Expr] = {}
        nominal = dict(self.means)
        for name in order:
            expr = definitions[name]
            used = deps(name)
            if used:
                with sympy.evaluate(False):
                    expr = expr.xreplace({self.symbols[d]: resolved[d] for d in used})
            resolved[name] = expr
            if kinds[name] != "distribution":
                value = numeric_value(definitions[name], nominal)
                if not math.isfinite(value):
                    what = "infinite" if math.isinf(value) else "not a finite real number"
                    shown = ", ".join(f"{d} = {nominal[self.symbols[d]]:.6g}" for d in used)
                    raise self.err(f"parameters.{name}", raw[name],
                                   f"its nominal value (random variables at their means"
                                   f"{'; ' + shown if shown else ''}) is {what} ({value}) in "
                                   "floating point")
                nominal[self.symbols[name]] = value
        return resolved

    def coordinates(self) -> list:
        raw = self.table("coordinates", required=True)
        if not raw:
            raise self.err("[coordinates]", None, "declare at least one coordinate")
        for name in raw:
            self.declare("coordinates", name)
        has_motion = bool(self.data.get("motion"))
        t = self.symbols["t"]
        out = []
        for name, spec in raw.items():
            key = f"coordinates.{name}"
            if not isinstance(spec, dict):
                raise self.err(key, spec, "expected a table, e.g. { driven = true, value = 0.0 } "
                                          "or { guess = 0.0 }")
            driven = spec.get("driven", False)
            if not isinstance(driven, bool):
                raise self.err(f"{key}.driven", driven, "expected true or false")
            allowed = _DRIVEN_KEYS if driven else _DEPENDENT_KEYS
            extra = [k for k in spec if k not in allowed]
            if extra:
                kind = "a driven" if driven else "a dependent"
                raise self.err(f"{key}.{extra[0]}", None,
                               f"unknown key for {kind} coordinate; expected {list(allowed)}")
            if driven:
                if "value" not in spec:
                    raise self.err(key, spec, "a driven coordinate needs a 'value'")
                names = self.names("parameters", time=has_motion)
                forb = self.forbidden(("parameters",), time=has_motion,
                                      context="driven motions")

                def parse(k, names=names, forb=forb, key=key, spec=spec):
                    return parse_value(spec[k], names, where=self.where(f"{key}.{k}"),
                                       forbidden=forb)

                value = parse("value")
                # Derivatives of abs(...) are taken away from the kink: no Dirac deltas.
                velocity = (parse("velocity") if "velocity" in spec
                            else differentiate(value, t))
                acceleration = (parse("acceleration") if "acceleration" in spec
                                else differentiate(velocity, t))
                out.append(Coordinate(name, True, value, velocity, acceleration))
            else:
                if "guess" not in spec:
                    raise self.err(key, spec, "a dependent coordinate needs a 'guess' (the "
                                              "initial guess that selects the assembly branch); "
                                              "or set driven = true")
                guess = parse_value(
                    spec["guess"], self.names("parameters"), where=self.where(f"{key}.guess"),
                    forbidden=self.forbidden(("parameters",), time=False, context="guesses"))
                out.append(Coordinate(name, False, guess=guess))
        return out

    def velocities(self, names: list, usable: str = "usable in [outputs]") -> list:
        """Declare ``<coordinate>_dot`` for every coordinate name: its velocity (``usable``
        says where); refuse a declared name that collides with one. Returns the symbols."""
        out = []
        for name in names:
            velocity = f"{name}_dot"
            if velocity in self.declared:
                raise self.err(f"{self.declared[velocity]}.{velocity}", None,
                               f"{velocity!r} is the velocity of coordinate {name!r} "
                               f"({usable}); choose another name")
            out.append(self.declare("velocities", velocity))
        return out

    def equations(self, section: str, context: str) -> list:
        raw = self.table(section)
        # Outputs may use the velocities (Z = Ψ(q, q̇; s)); constraints may not.
        allowed = ("coordinates", "parameters") + (("velocities",) if section == "outputs"
                                                   else ())
        names = self.names(*allowed)
        forb = self.forbidden(allowed, time=False, context=context)
        out = []
        for name, text in raw.items():
            key = f"{section}.{name}"
            if not isinstance(name, str) or not name.isidentifier() or not name.isascii():
                raise self.err(key, None, f"{name!r} is not a valid name")
            if section == "outputs" and self.declared.get(name) == "velocities":
                raise self.err(key, None, f"output name {name!r} is the velocity of coordinate "
                                          f"{name[:-len('_dot')]!r}; choose another name")
            if section == "outputs" and name in self.declared:
                raise self.err(key, None, f"output name {name!r} is already declared in "
                                          f"[{self.declared[name]}]")
            if not isinstance(text, str):
                raise self.err(key, text, "expected an expression string")
            out.append(Equation(name, text, parse_expression(text, names, where=self.where(key),
                                                             forbidden=forb)))
        return out

    def check_structure(self, coordinates: list, constraints: list) -> None:
        dependent = [c.name for c in coordinates if not c.driven]
        if not constraints:
            if dependent:
                raise self.err(f"coordinates.{dependent[0]}", None,
                               "a file without [constraints] is an open chain: every coordinate "
                               f"must be driven, but {dependent} are not")
            return
        if len(constraints) < len(dependent):
            raise self.err("[constraints]", None,
                           f"{len(constraints)} constraint(s) {[e.name for e in constraints]} "
                           f"but {len(dependent)} dependent coordinate(s) {dependent}; fewer "
                           "equations than unknowns leave the mechanism undetermined: drive "
                           "more coordinates or add constraints")
        used = set().union(*(e.expr.free_symbols for e in constraints))
        for name in dependent:
            if self.symbols[name] not in used:
                raise self.err(f"coordinates.{name}", None,
                               "this dependent coordinate appears in no constraint")

    def motion(self):
        raw = self.data.get("motion")
        if raw is None:
            return None
        if not isinstance(raw, dict):
            raise self.err("motion", raw, "expected a table [motion]")
        extra = [k for k in raw if k != "t"]
        if extra:
            raise self.err(f"motion.{extra[0]}", None, "unknown key; expected only 't'")
        grid = raw.get("t")
        if not isinstance(grid, dict):
            raise self.err("motion.t", grid,
                           "expected a table { start = ..., stop = ..., steps = ... }")
        return self.time_grid("motion.t", grid)

    def time_grid(self, key: str, grid: dict) -> TimeGrid:
        """A ``{start, stop, steps}`` table (s; steps counts both ends), validated."""
        extra = [k for k in grid if k not in ("start", "stop", "steps")]
        missing = [k for k in ("start", "stop", "steps") if k not in grid]
        if extra or missing:
            raise self.err(key, grid, "expected exactly the keys start, stop, steps")
        start = self.constant(f"{key}.start", grid["start"])
        stop = self.constant(f"{key}.stop", grid["stop"])
        steps = grid["steps"]
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 2:
            raise self.err(f"{key}.steps", steps, "expected an integer >= 2 (number of time "
                                                  "points, both ends included)")
        if steps > MAX_TIME_STEPS:
            raise self.err(f"{key}.steps", steps, f"at most {MAX_TIME_STEPS} time points "
                                                  "are accepted")
        if not stop > start:
            raise self.err(key, grid, f"stop must exceed start, got start={start}, "
                                      f"stop={stop}")
        return TimeGrid(start, stop, steps)

    def analysis(self, kind: str = "kinematic") -> dict:
        """The ``[analysis]`` defaults of a problem of ``kind``: keys that apply to it
        only, each value checked by its option."""
        raw = self.table("analysis")
        keys, methods = analysis_keys(kind), methods_for(kind)
        for key, value in raw.items():
            if key == "method":
                if value not in methods:
                    raise self.err("analysis.method", value,
                                   f"expected one of {list(methods)} for a {kind} problem")
            elif key not in keys:
                raise self.err(f"analysis.{key}", None, f"unknown key for a {kind} problem; "
                               "expected one of " + ", ".join(sorted(keys)))
            else:
                try:
                    OPTIONS[key].check(value)
                except ValueError as exc:
                    raise self.err(f"analysis.{key}", value, str(exc)) from None
        return dict(raw)
