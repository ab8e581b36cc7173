"""The source of a problem's compiled Monte Carlo kernel, generated from its sympy expressions.

For every sample the kernel does what the lean numpy solver
(:mod:`mbuq.kinematics.batch`) does for a batch: Newton–Raphson on the
dependent coordinates from the file's guess (tolerance ``tol`` on the relative
update), then the velocity and acceleration systems at the solution, and the
outputs — and instead of returning the values it folds them into streaming
moments (:mod:`mbuq.compiled.runtime`). A sample that does not converge, meets a
singular Jacobian or gives a non-finite value is only *flagged*: the caller
re-solves the flagged samples with the numpy path, whose general solver
classifies every failure (:class:`~mbuq.kinematics.result.Status`), so the
compiled path reports exactly the same failures.

The expressions come from :class:`~mbuq.model.symbolic.SymbolicModel` (never
from file text) and are rewritten before printing:

* parameters, driven coordinates and, for one configuration, ``t = 0`` are
  substituted, so every constant folds (``cos(60 deg)`` becomes ``1/2``);
* like :mod:`mbuq.model.staged`, every subexpression is computed at the
  earliest stage where its symbols are known (``time``: per time step, once
  for all samples; ``sample``: per sample; ``newton``: per iteration;
  ``solution``, ``rates``, ``final``: once each at the converged position, the
  velocities, the accelerations), each stage with its common subexpressions
  shared (``sympy.cse``);
* ``sin``/``cos`` of an argument affine in the unknowns (``theta2``,
  ``theta3 + beta``) become *tracked* values: computed once at the start of a
  time step and then carried through the Newton updates by the angle-addition
  formulas, with the sine and cosine of the (small) change from a Taylor
  polynomial (exact to rounding for changes up to :data:`ROTATION_MAX`). A
  four-bar sample then needs no trigonometric call at all in its Newton loop;
  sines and cosines are most of the numpy path's time.

Small linear systems are written out (``k <= 2``, the same formulas and
singularity test as the numpy path) or solved by an in-kernel LU with partial
pivoting (``k >= 3``); singularity is the Hadamard ratio test of
:mod:`mbuq.kinematics.linalg` in every case.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import sympy
from sympy.printing.pycode import PythonCodePrinter

from ..errors import BackendError
from ..kinematics.continuation import CORRECTION_RATIO, MOVE_STEP
from ..model.quantities import QuantitySet
from ..model.staged import Hoister

__all__ = ["KernelCode", "generate", "NumbaPrinter", "source_salt", "ROTATION_MAX",
           "CODEGEN_VERSION"]

#: Largest change (rad) of a tracked angle carried by rotation; a larger Newton step
#: or warm-start jump evaluates ``sin``/``cos`` afresh.
ROTATION_MAX = 0.1
#: Part of every kernel's digest: bump when the generated code's shape changes.
CODEGEN_VERSION = "4"


class NumbaPrinter(PythonCodePrinter):
    """Python source for numba: ``math.*`` functions, floats that round-trip exactly,
    small integer powers as products (numba's ``**`` calls ``pow``)."""

    def __init__(self):
        super().__init__({"strict": True, "fully_qualified_modules": True})

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Integer(self, expr):
        # Floats throughout: numba then never unifies an int and a float variable.
        return repr(float(expr))

    def _print_Pow(self, expr, rational=False):
        exponent = expr.exp
        if exponent.is_Integer and 1 <= abs(int(exponent)) <= 4:
            base = f"({self._print(expr.base)})"
            product = "*".join([base] * abs(int(exponent)))
            return f"({product})" if exponent > 0 else f"(1.0/({product}))"
        return super()._print_Pow(expr, rational=rational)


def source_salt(runtime: bool = True) -> bytes:
    """What a generated module's digest covers beside its text
    (:class:`~mbuq.compiled.loader.GeneratedSource`): :data:`CODEGEN_VERSION` and, for a
    module that imports :mod:`mbuq.compiled.runtime`, that file's bytes."""
    salt = CODEGEN_VERSION.encode()
    return salt + (Path(__file__).parent / "runtime.py").read_bytes() if runtime else salt


class _Named(Hoister):
    """:class:`~mbuq.model.staged.Hoister` with plain, printable symbol names."""

    def symbol(self, expr):
        if expr not in self.table:
            self.table[expr] = sympy.Symbol(f"{self.prefix}{len(self.table)}", real=True)
        return self.table[expr]


def _symbols(prefix: str, count: int) -> list:
    return [sympy.Symbol(f"{prefix}{i}", real=True) for i in range(count)]


@dataclass(frozen=True)
class KernelCode:
    """A generated kernel module and the layout of what it accumulates.

    Attributes
    ----------
    source : str
        Python source of the module (functions ``time_table`` and ``run``).
    digest : str
        SHA-256 of the source, the runtime helpers and :data:`CODEGEN_VERSION`:
        names the module file, so a changed model or runtime never reuses a kernel.
    n_random, k, n_quantities, n_table : int
        Random variables, dependent coordinates, reported quantities per level,
        time-stage values per time step.
    timed : bool
        Whether the problem has a motion (otherwise one configuration at t = 0).
    tracked : int
        Number of tracked sine/cosine arguments.
    """

    source: str
    digest: str
    n_random: int
    k: int
    n_quantities: int
    n_table: int
    timed: bool
    tracked: int


class _Stage:
    """Print one stage: common subexpressions, then ``target = expression`` lines."""

    def __init__(self, printer, prefix):
        self.printer, self.prefix = printer, prefix

    def lines(self, targets, exprs) -> list:
        if not exprs:
            return []
        replacements, reduced = sympy.cse(list(exprs), symbols=sympy.numbered_symbols(
            self.prefix, cls=sympy.Symbol, real=True))
        out = [f"{s} = {self.printer.doprint(e)}" for s, e in replacements]
        out += [f"{t} = {self.printer.doprint(e)}" for t, e in zip(targets, reduced)]
        return out


def generate(problem) -> KernelCode:
    """Generate the kernel source of ``problem`` (a :class:`~mbuq.model.Problem`).

    Raises
    ------
    BackendError
        When an expression cannot be printed for numba, the constraints are not
        square in the dependent coordinates, or some output uses coordinate velocities.
    """
    try:
        return _generate(problem)
    except BackendError:
        raise
    except Exception as exc:  # printer gaps (an unsupported function) and the like
        raise BackendError(f"problem {problem.name!r}: cannot generate a compiled kernel "
                           f"({type(exc).__name__}: {exc})") from exc


def _generate(problem) -> KernelCode:
    sm = problem.symbolic
    quantities = QuantitySet.of(problem)
    timed = problem.time is not None
    k, r, n = len(sm.u_index), len(sm.v_index), len(sm.q)
    n_o, n_random = sm.psi.rows, len(sm.x)
    if sm.phi.rows != k:
        raise BackendError(f"problem {problem.name!r}: {sm.phi.rows} constraints for {k} "
                           "dependent coordinates; the compiled kernel needs a square system")
    if sm.velocity_outputs:
        raise BackendError(f"problem {problem.name!r}: outputs "
                           f"{list(sm.velocity_output_names)} use coordinate velocities, which "
                           "the compiled kernel does not support; use backend='numpy'")
    X, U, UD, UDD = (_symbols(p, c) for p, c in (("g_x", n_random), ("g_u", k),
                                                 ("g_ud", k), ("g_udd", k)))
    T = sympy.Symbol("g_t", real=True)

    # Substitute parameters (as functions of the random variables), time and the driven
    # coordinates: what is left are the random variables, t and the unknowns.
    values = {sm.x[i]: X[i] for i in range(n_random)}
    base = {s: sympy.sympify(e).xreplace(values) for s, e in zip(sm.s, sm.parameters)}
    base[sm.t] = T if timed else sympy.Integer(0)
    drive = [[sympy.sympify(sm.drive[row, c]).xreplace(base) for c in range(r)]
             for row in range(3)]
    q, qd, qdd = [None] * n, [None] * n, [None] * n
    for col, i in enumerate(sm.u_index):
        q[i], qd[i], qdd[i] = U[col], UD[col], UDD[col]
    for col, i in enumerate(sm.v_index):
        q[i], qd[i], qdd[i] = drive[0][col], drive[1][col], drive[2][col]
    full = dict(base)
    full.update({sm.q[i]: q[i] for i in range(n)})
    full.update({sm.qd[i]: qd[i] for i in range(n)})

    def sub(e):
        return sympy.sympify(e).xreplace(full)

    phi = [sub(e) for e in sm.phi]
    phi_u = [sub(sm.phi_u[i, j]) for i in range(k) for j in range(k)]
    phi_v = [[sub(sm.phi_v[i, c]) for c in range(r)] for i in range(k)]
    b_vel = [-sympy.Add(*(phi_v[i][c] * drive[1][c] for c in range(r))) for i in range(k)]
    b_acc = [-sub(sm.gamma[i]) - sympy.Add(*(phi_v[i][c] * drive[2][c] for c in range(r)))
             for i in range(k)]
    psi = [sub(e) for e in sm.psi]
    psi_q = [[sub(sm.psi_q[o, i]) for i in range(n)] for o in range(n_o)]
    zd = [sympy.Add(*(psi_q[o][i] * qd[i] for i in range(n))) for o in range(n_o)]
    zdd = [sympy.Add(*(psi_q[o][i] * qdd[i] for i in range(n))) + sub(sm.psi_gamma[o])
           for o in range(n_o)]
    guess = [sympy.sympify(g).xreplace(base) for g in sm.guess]
    index = [int(i) for i in quantities.coordinate_index]
    report = ([q[i] for i in index] + psi, [qd[i] for i in index] + zd,
              [qdd[i] for i in index] + zdd)
    n_q = len(index) + n_o

    newton = phi + phi_u
    # Φ_v beside Φ_u for the conditioning check of continuation (explicit for k <= 2).
    watched = [phi_v[i][c] for i in range(k) for c in range(r)] if timed and k <= 2 else []
    solution = list(phi_u) + b_vel + report[0] + watched
    rates = b_acc + report[1]
    final = list(report[2])

    # Tracked trigonometric arguments: affine in the unknowns.
    unknown = set(U)
    rates_and_up = unknown | set(UD) | set(UDD)
    found = set()
    for e in newton + solution + rates + final:
        found |= e.atoms(sympy.sin, sympy.cos)
    arguments = sorted({f.args[0] for f in found if f.args[0].free_symbols & unknown},
                       key=sympy.default_sort_key)
    tracked = []
    for a in arguments:
        coefficients = [sympy.diff(a, u) for u in U]
        if any(c.free_symbols & rates_and_up for c in coefficients):
            continue  # not affine in u: evaluated directly
        tracked.append((a, a.xreplace({u: sympy.S.Zero for u in U}), coefficients))
    S, C = _symbols("g_S", len(tracked)), _symbols("g_C", len(tracked))
    trig = {}
    for m, (a, _, _) in enumerate(tracked):
        trig[sympy.sin(a)] = S[m]
        trig[sympy.cos(a)] = C[m]
    if trig:
        newton, solution, rates, final = ([e.xreplace(trig) for e in stage]
                                          for stage in (newton, solution, rates, final))

    # Hoist every subexpression to the earliest stage where its symbols are known.
    hoist_final = _Named(UDD, "g_r")
    final = [hoist_final(e) for e in final]
    rates = rates + hoist_final.expressions
    rate_targets = ([f"r_b{i}" for i in range(k)] + [f"v_v{j}" for j in range(n_q)]
                    + [str(s) for s in hoist_final.symbols])
    hoist_rates = _Named(UD, "g_p")
    rates = [hoist_rates(e) for e in rates]
    solution = solution + hoist_rates.expressions
    solution_targets = ([f"s_a{i}_{j}" for i in range(k) for j in range(k)]
                        + [f"s_b{i}" for i in range(k)] + [f"v_p{j}" for j in range(n_q)]
                        + [f"s_v{i}_{c}" for i in range(k) for c in range(r) if watched]
                        + [str(s) for s in hoist_rates.symbols])
    hoist_position = _Named(U + S + C, "g_c")
    newton = [hoist_position(e) for e in newton]
    solution = [hoist_position(e) for e in solution]

    sample, sample_targets = list(hoist_position.expressions), \
        [str(s) for s in hoist_position.symbols]
    sample += guess
    sample_targets += [f"x_g{i}" for i in range(k)]
    at_guess = {u: g for u, g in zip(U, guess)}
    coefficient_code = []  # per tracked argument: list of (column, code of coefficient)
    for m, (a, offset, coefficients) in enumerate(tracked):
        sample += [offset, sympy.sin(a.xreplace(at_guess)), sympy.cos(a.xreplace(at_guess))]
        sample_targets += [f"x_a{m}", f"x_s{m}", f"x_c{m}"]
        terms = []
        for col, c in enumerate(coefficients):
            if c == 0:
                continue
            if c.is_Number:
                terms.append((col, repr(float(c))))
            else:
                sample.append(c)
                sample_targets.append(f"x_d{m}_{col}")
                terms.append((col, f"x_d{m}_{col}"))
        coefficient_code.append(terms)
    hoist_sample = _Named(X, "g_k")
    sample = [hoist_sample(e) for e in sample]
    table = hoist_sample.expressions
    table_names = [str(s) for s in hoist_sample.symbols]

    _only_generated_symbols(table + sample + newton + solution + rates + final)
    printer = NumbaPrinter()
    stages = {
        "time": _Stage(printer, "w_t").lines(table_names, table),
        "sample": _Stage(printer, "w_x").lines(sample_targets, sample),
        "newton": _Stage(printer, "w_n").lines(
            [f"n_f{i}" for i in range(k)] + [f"n_a{i}_{j}" for i in range(k) for j in range(k)],
            newton),
        "solution": _Stage(printer, "w_s").lines(solution_targets, solution),
        "rates": _Stage(printer, "w_r").lines(rate_targets, rates),
        "final": _Stage(printer, "w_f").lines([f"v_a{j}" for j in range(n_q)], final),
    }
    source = _assemble(problem, stages, table_names, k, n_random, n_q, timed,
                       coefficient_code, "g_t" in "\n".join(stages["sample"]),
                       r if watched else 0)
    runtime = (Path(__file__).parent / "runtime.py").read_bytes()
    digest = hashlib.sha256(source.encode() + runtime + CODEGEN_VERSION.encode()).hexdigest()
    return KernelCode(source=source, digest=digest, n_random=n_random, k=k, n_quantities=n_q,
                      n_table=len(table_names), timed=timed, tracked=len(tracked))


#: The names of the symbols this module creates (random variables, unknowns, time, hoisted
#: values); anything else reaching the printer would be text from the problem.
_GENERATED = re.compile(r"g_[A-Za-z]+\d*|x_d\d+_\d+")


def _only_generated_symbols(exprs) -> None:
    """Refuse to print an expression holding a symbol this module did not create."""
    names = {str(s) for e in exprs for s in sympy.sympify(e).free_symbols}
    foreign = sorted(n for n in names if not _GENERATED.fullmatch(n))
    if foreign:
        raise BackendError(f"internal error: {len(foreign)} symbol(s) of the problem were not "
                           "substituted before code generation; refusing to generate a kernel")


# -- assembling the module ------------------------------------------------------------
def _indent(lines, level: int) -> list:
    return ["    " * level + line for line in lines]


def _solve_lines(k: int, a: str, b: str, x: str, negate: bool, factor: bool = True) -> list:
    """Solve ``A x = b`` (``-b`` with ``negate``) for the names ``{a}{i}_{j}``, ``{b}{i}``,
    setting ``bad = True`` where A is singular (the numpy path's tests). For ``k >= 3``,
    ``factor=False`` reuses the LU factors left in ``wa`` by the previous solve."""
    sign = "-" if negate else ""
    if k == 1:
        return [f"inv = 1.0 / {a}0_0",
                f"if not (math.isfinite(inv) and {a}0_0 != 0.0):", "    bad = True",
                f"{x}0 = {sign}{b}0 * inv"]
    if k == 2:
        lines = [f"det = {a}0_0 * {a}1_1 - {a}0_1 * {a}1_0", "inv = 1.0 / det",
                 f"nrm = ({a}0_0 * {a}0_0 + {a}0_1 * {a}0_1) * "
                 f"({a}1_0 * {a}1_0 + {a}1_1 * {a}1_1)",
                 "if not (det * det >= singular_tol2 * nrm):", "    bad = True"]
        if negate:  # the numpy path's Newton step, written out
            return lines + [f"{x}0 = ({a}0_1 * {b}1 - {a}1_1 * {b}0) * inv",
                            f"{x}1 = ({a}1_0 * {b}0 - {a}0_0 * {b}1) * inv"]
        return lines + [f"{x}0 = ({a}1_1 * inv) * {b}0 + (-{a}0_1 * inv) * {b}1",
                        f"{x}1 = (-{a}1_0 * inv) * {b}0 + ({a}0_0 * inv) * {b}1"]
    lines = [f"wa[{i}, {j}] = {a}{i}_{j}" for i in range(k) for j in range(k)] if factor else []
    lines += [f"wb[{i}] = {sign}{b}{i}" for i in range(k)]
    if factor:
        lines += ["ratio = lu_factor(wa, piv)", "if not (abs(ratio) >= singular_tol):",
                  "    bad = True"]
    lines += ["lu_solve(wa, piv, wb)"]
    return lines + [f"{x}{i} = wb[{i}]" for i in range(k)]


def _watch_lines(k: int, r: int) -> list:
    """The continuation checks after the solution stage (k <= 2): the sign of det Φ_u
    must not change, and the scaled conditioning σ_min(Φ_u)/σ_max(Φ_q) must stay above
    the watch level (below it the numpy path searches for a singular passage)."""
    a = [[f"s_a{i}_{j}" for j in range(k)] for i in range(k)]
    rows = [a[i] + [f"s_v{i}_{c}" for c in range(r)] for i in range(k)]

    def dot(x, y):
        return " + ".join(f"{p} * {q}" for p, q in zip(x, y))

    if k == 1:
        lines = [f"det = {a[0][0]}", f"cond = abs(det) / math.sqrt({dot(rows[0], rows[0])})"]
    else:
        lines = [f"det = {a[0][0]} * {a[1][1]} - {a[0][1]} * {a[1][0]}",
                 f"tot = {dot(a[0] + a[1], a[0] + a[1])}",
                 "root = math.sqrt(max(tot * tot - 4.0 * det * det, 0.0))",
                 "smin2 = 2.0 * det * det / (tot + root)",
                 f"h00 = {dot(rows[0], rows[0])}", f"h11 = {dot(rows[1], rows[1])}",
                 f"h01 = {dot(rows[0], rows[1])}",
                 "lmax = 0.5 * (h00 + h11) + math.sqrt(0.25 * (h00 - h11) ** 2 + h01 * h01)",
                 "cond = math.sqrt(smin2 / lmax)"]
    return lines + ["if not (cond >= watch):", "    ok = False", "    break",
                    "if j > 0 and not (det * g_det > 0.0):", "    ok = False", "    break",
                    "g_det = det"]


def _assemble(problem, stages, table_names, k, n_random, n_q, timed, coefficient_code,
              sample_uses_t, watched) -> str:
    tracked = len(coefficient_code)
    head = [
        # No text of the problem (its name, file name or expressions) is written here: the
        # source holds only identifiers this module made and numbers.
        '"""A Monte Carlo kernel generated by mbuq.compiled.codegen from a symbolic model.',
        'Do not edit: regenerated whenever the model changes."""',
        "import math", "", "import numpy as np", "from numba import njit", "",
        "from mbuq.compiled.runtime import accumulate, lu_factor, lu_solve, rotate", "",
        "# contract: fused multiply-adds (rounding only; NaN and inf behave as in numpy).",
        "_JIT = dict(cache=True, nogil=True, error_model='numpy', fastmath={'contract'})", "",
        f"N_RANDOM, K, N_QUANTITIES, N_TABLE, TRACKED = {n_random}, {k}, {n_q}, "
        f"{len(table_names)}, {tracked}", "", "",
        "@njit(**_JIT)", "def time_table(times, tab):",
        '    """Time-stage values (shared by all samples), one row per time step."""',
        "    for j in range(times.shape[0]):", "        g_t = times[j]"]
    head += _indent(stages["time"], 2)
    head += _indent([f"tab[j, {m}] = {name}" for m, name in enumerate(table_names)], 2)
    head += ["    return 0", "", ""]

    load_table = [f"{name} = tab[j, {m}]" for m, name in enumerate(table_names)]
    body = ["@njit(**_JIT)",
            "def run(X, G, strides, grid, start, size, times, outputs, n_out, tab, tol, max_iter,",
            "        singular_tol, rotation_max, watch, shift, sums, counts, mom, vals, hard,",
            "        store):",
            '    """Solve samples ``start .. start + size`` and accumulate their moments (or,',
            "    when ``store`` has rows, write each sample's values to its row); returns how",
            "    many were flagged (their offsets in ``hard``).\"\"\"",
            "    keep = store.shape[0] > 0",
            "    singular_tol2 = singular_tol * singular_tol", "    n_t = times.shape[0]",
            "    n_hard = 0"]
    if k >= 3:
        body += [f"    wa = np.empty(({k}, {k}))", f"    wb = np.empty({k})",
                 f"    piv = np.empty({k}, dtype=np.int64)"]
    if not timed:
        body += ["    j = 0"] + _indent(load_table, 1)
    # The grid's index digits (first variable slowest) advance like an odometer: no
    # integer division per sample.
    body += ["    n_grid = G.shape[1]"]
    body += _indent([f"digit{v} = (start // strides[{v}]) % n_grid" for v in range(n_random)], 1)
    body += ["    for i in range(size):", "        if grid:"]
    carry, level = [], 0
    for v in range(n_random - 1, -1, -1):
        pad = "    " * level
        carry += [f"{pad}digit{v} += 1"]
        if v:
            carry += [f"{pad}if digit{v} == n_grid:", f"{pad}    digit{v} = 0"]
        level += 1
    body += _indent(["if i > 0:"] + _indent(carry, 1), 3)
    body += _indent([f"g_x{v} = G[{v}, digit{v}]" for v in range(n_random)], 3)
    body += ["        else:"] + _indent([f"g_x{v} = X[{v}, i]" for v in range(n_random)], 3)
    body += ["        ok = True"]
    if timed and k:  # defined before the predictor first reads them
        body += _indent([f"g_ud{i} = g_udd{i} = 0.0" for i in range(k)], 2)
        body += _indent([f"o{i} = p{i} = 0.0" for i in range(k)] + ["g_det = 0.0"], 2)
    body += ["        for j in range(n_t):"]
    inner = []
    if timed:
        inner += load_table
        if sample_uses_t:
            inner += ["g_t = times[j]"]
    inner += stages["sample"]

    def tracked_arguments():
        out = []
        for m, terms in enumerate(coefficient_code):
            arg = " + ".join([f"x_a{m}"] + [f"{c} * g_u{col}" for col, c in terms])
            out += [f"arg = {arg}", f"g_S{m} = math.sin(arg)", f"g_C{m} = math.cos(arg)"]
        return out

    start_guess = [f"g_u{i} = x_g{i}" for i in range(k)]
    start_guess += [f"g_S{m} = x_s{m}" for m in range(tracked)]
    start_guess += [f"g_C{m} = x_c{m}" for m in range(tracked)]
    if timed and k:
        inner += ["if j == 0:"] + _indent(start_guess, 1) + ["else:"]
        predictor = ["dt = times[j] - times[j - 1]"] + [f"o{i} = g_u{i}" for i in range(k)]
        predictor += [f"p{i} = g_u{i} + g_ud{i} * dt + 0.5 * g_udd{i} * dt**2" for i in range(k)]
        finite = " and ".join(f"math.isfinite(p{i})" for i in range(k))
        predictor += [f"if {finite}:"] + _indent([f"g_u{i} = p{i}" for i in range(k)], 1)
        inner += _indent(predictor + tracked_arguments(), 1)
    elif k:
        inner += start_guess
    if k:
        newton = list(stages["newton"])
        newton += ["bad = False"] + _solve_lines(k, "n_a", "n_f", "du", negate=True)
        newton += ["if bad:", "    break"]
        newton += [f"g_u{i} += du{i}" for i in range(k)]
        for m, terms in enumerate(coefficient_code):
            step = " + ".join(f"{c} * du{col}" for col, c in terms) or "0.0"
            arg = " + ".join([f"x_a{m}"] + [f"{c} * g_u{col}" for col, c in terms])
            newton += [f"d = {step}", "if abs(d) <= rotation_max:",
                       f"    g_S{m}, g_C{m} = rotate(g_S{m}, g_C{m}, d)", "else:",
                       f"    arg = {arg}", f"    g_S{m} = math.sin(arg)",
                       f"    g_C{m} = math.cos(arg)"]
        step, size = ("abs(du0)", "abs(g_u0)") if k == 1 else (
            "max(" + ", ".join(f"abs(du{i})" for i in range(k)) + ")",
            "max(" + ", ".join(f"abs(g_u{i})" for i in range(k)) + ")")
        newton += [f"if {step} <= tol * max(1.0, {size}):", "    converged = True", "    break"]
        inner += ["converged = False", "for it in range(max_iter):"] + _indent(newton, 1)
        inner += ["if not converged:", "    ok = False", "    break"]
        if timed:
            # Continuation's trust test (mbuq.kinematics.continuation.trusted): a step whose
            # correction is large against the step, or that moves far, goes to the numpy
            # path, which halves it.
            moved = "max(" + ", ".join(f"abs(g_u{i} - o{i})" for i in range(k)) + ", 0.0)"
            corrected = "max(" + ", ".join(f"abs(g_u{i} - p{i})" for i in range(k)) + ", 0.0)"
            inner += ["if j > 0:", f"    moved = {moved}", f"    corrected = {corrected}",
                      f"    if not (corrected <= {CORRECTION_RATIO!r} * moved + 1e3 * tol * "
                      f"max(1.0, {size}) and moved <= {MOVE_STEP!r}):",
                      "        ok = False", "        break"]
    inner += stages["solution"]
    if watched:
        inner += _watch_lines(k, watched)
    if k:
        inner += ["bad = False"] + _solve_lines(k, "s_a", "s_b", "g_ud", negate=False)
        inner += ["if bad:", "    ok = False", "    break"]
    if timed and k >= 3:
        # The sign of det Φ_u from the LU factors: a change goes to the numpy path.
        inner += ["if j > 0 and not (ratio * g_det > 0.0):", "    ok = False", "    break",
                  "g_det = ratio"]
    inner += stages["rates"]
    if k:
        inner += _solve_lines(k, "s_a", "r_b", "g_udd", negate=False, factor=False)
    inner += stages["final"]
    stores = []
    for level, name in enumerate(("v_p", "v_v", "v_a")):
        for j in range(n_q):
            at = f"{level * n_q + j} * n_out + slot" if timed else f"{level * n_q + j}"
            stores.append(f"vals[{at}] = {name}{j}")
    # Internal steps of the continuation are solved but not reported.
    inner += (["slot = outputs[j]", "if slot >= 0:"] + _indent(stores, 1)) if timed else stores
    body += _indent(inner, 3)
    body += ["        if ok and keep:", "            for p in range(vals.shape[0]):",
             "                if not math.isfinite(vals[p]):", "                    ok = False",
             "                store[i, p] = vals[p]",
             "        elif ok:", "            ok = accumulate(vals, shift, sums, counts, mom)",
             "        if not ok:", "            hard[n_hard] = i", "            n_hard += 1",
             "    return n_hard", ""]
    return "\n".join(head + body)
