"""Compiled pointwise kernels: a generated :class:`~mbuq.model.kernels.Kernel` evaluated by
numba over a batch of points, for the intrusive schemes' hot loops (#15).

The Galerkin schemes evaluate Φ, Φ_u, Φ_v, γ and the outputs at every quadrature node of
every time step of a motion in each Newton iteration (and :mod:`mbuq.compiled.galerkin`
builds its iteration from the same generated functions). The numpy kernels
(``sympy.lambdify``) allocate one temporary array per operation of the expression tree;
the generated function here computes every entry of one point in registers, its common
subexpressions shared (``sympy.cse``), in one compiled loop over the points.

:class:`PointwiseKernel` has the calling convention of :meth:`Kernel.numpy
<mbuq.model.kernels.Kernel.numpy>` (batch first, trailing component axis, broadcasting)
and gives the same numbers to rounding. :class:`CompiledKernels` stands in for a problem's
:class:`~mbuq.model.kernels.KernelSet`: the kernels it was asked for are compiled, every
other attribute is the numpy kernel.

The source is printed from the sympy expressions of the symbolic model (never from file
text), with every argument renamed to a generated name (``g_p0``, ``g_p1``, …) and checked
to hold no other symbol; it is compiled and cached by :mod:`mbuq.compiled.loader` (a
private folder, files verified against their SHA-256), so a later process loads the
machine code instead of compiling it. Compiling takes about a second per kernel the first
time; :func:`compiled_kernels` says so on stderr when it takes longer than
:data:`~mbuq.compiled.loader.NOTICE_AFTER` seconds.
"""

from __future__ import annotations

import threading
import weakref

import numpy as np
import sympy

from ..errors import BackendError
from ..model.options import choose_backend
from ..model.staged import float_literals
from .codegen import NumbaPrinter, source_salt
from .loader import GeneratedSource, compiled_once, load, numba_array

__all__ = ["PointwiseKernel", "CompiledKernels", "compiled_kernels", "scheme_kernels",
           "pointwise_source", "pointwise_function"]

#: Part of every pointwise module's digest: bump when the generated code's shape changes.
POINTWISE_VERSION = "1"

_SETS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


def pointwise_source(kernels) -> str:
    """The numba source that evaluates ``kernels`` (:class:`~mbuq.model.kernels.Kernel`
    objects of the same argument groups) together, their common subexpressions shared:
    one function ``evaluate(group arrays…, out)``, each group array ``(rows_g, components)``
    and ``out`` ``(rows, total size)`` (the kernels' flat entries one after the other),
    where point ``r`` reads row ``r % rows_g`` of each group (a group that varies along
    fewer, trailing batch axes is not copied to the full batch).

    Raises
    ------
    BackendError
        When an expression cannot be printed for numba (an unsupported function).
    """
    lines = ["import math", "import numba", "", ""] + pointwise_function(kernels, "evaluate")
    return "\n".join(lines) + "\n"


def pointwise_function(kernels, function: str) -> list:
    """The source lines of the numba function ``function`` of :func:`pointwise_source` (for
    modules that hold several; they import ``math`` and ``numba``)."""
    first = kernels[0]
    if any(len(k.groups) != len(first.groups) or
           any(a != b for (_, a), (_, b) in zip(k.groups, first.groups)) for k in kernels):
        raise BackendError("internal error: kernels compiled together need the same arguments")
    rename, reads = {}, []
    for g, (_, syms) in enumerate(first.groups):
        members = [syms] if isinstance(syms, sympy.Symbol) else list(syms)
        for c, symbol in enumerate(members):
            name = f"g_p{len(rename)}"
            rename[symbol] = sympy.Symbol(name, real=True)
            reads.append(f"{name} = a{g}[row % n{g}, {c}]")
    assignments = []
    for kernel in kernels:
        for symbol, e in kernel.assignments:
            if symbol in rename:
                continue
            target = sympy.Symbol(f"g_a{len(assignments)}", real=True)
            assignments.append((target, float_literals(sympy.sympify(e)).xreplace(rename)))
            rename[symbol] = target
    # Row-major, as each kernel's flat layout.
    entries = [float_literals(sympy.sympify(e)).xreplace(rename)
               for kernel in kernels for e in kernel.expr]
    foreign = sorted({str(s) for e in entries + [e for _, e in assignments]
                      for s in e.free_symbols} - {str(s) for s in rename.values()})
    if foreign:
        raise BackendError(f"internal error: {len(foreign)} symbol(s) of the kernels are not "
                           "their arguments; refusing to generate code")
    printer = NumbaPrinter()
    body = [f"{t} = {printer.doprint(e)}" for t, e in assignments]
    replacements, reduced = sympy.cse(entries, symbols=sympy.numbered_symbols(
        "w", cls=sympy.Symbol, real=True)) if entries else ([], [])
    body += [f"{s} = {printer.doprint(e)}" for s, e in replacements]
    body += [f"out[row, {i}] = {printer.doprint(e)}" for i, e in enumerate(reduced)]
    groups = [f"a{g}" for g in range(len(first.groups))]
    lines = ["@numba.njit(cache=True, nogil=True, error_model=\"numpy\")",
             f"def {function}({', '.join(groups + ['out'])}):",
             "    rows = out.shape[0]"]
    lines += [f"    n{g} = max(1, a{g}.shape[0])" for g in range(len(groups))]
    lines += ["    for row in range(rows):"]
    lines += ["        " + line for line in reads + body]
    if not reads and not body:
        lines += ["        pass"]
    return lines + ["", ""]


class PointwiseKernel:
    """Kernels compiled together for points (:func:`pointwise_source`).

    :meth:`numpy` (one kernel) is :meth:`Kernel.numpy <mbuq.model.kernels.Kernel.numpy>`;
    :meth:`values` returns every kernel's array.

    Parameters
    ----------
    kernels : sequence of mbuq.model.kernels.Kernel
        The numpy kernels whose expressions are compiled, of the same argument groups.
    """

    def __init__(self, kernels):
        self.kernels = tuple(kernels)
        first = self.kernels[0]
        self.name = "+".join(k.name for k in self.kernels)
        self.shape = first.shape
        self._layout = tuple((g, None if isinstance(syms, sympy.Symbol) else len(syms))
                             for g, syms in first.groups)
        self._sizes = [int(np.prod(k.shape, dtype=int)) for k in self.kernels]
        try:
            source = pointwise_source(self.kernels)
        except BackendError:
            raise
        except Exception as exc:  # printer gaps (an unsupported function) and the like
            raise BackendError(f"kernel {self.name}: cannot generate compiled code "
                               f"({type(exc).__name__}: {exc})") from exc
        self.code = GeneratedSource(source, source_salt(runtime=False)
                                    + POINTWISE_VERSION.encode())
        self._function = load(self.code, prefix="mbuq_pw").evaluate

    def compile(self) -> None:
        """Compile now (or load numba's cache): one call on a single point."""
        self.values(*(np.zeros(()) if count is None else np.zeros(count)
                      for _, count in self._layout))

    def numpy(self, *arrays) -> np.ndarray:
        """The first kernel's values, batch first: shape ``batch + kernel.shape``."""
        return self.values(*arrays)[0]

    def values(self, *arrays) -> list:
        """Every kernel's values at the points, batch first (``batch + kernel.shape`` each);
        arguments as :meth:`Kernel.numpy <mbuq.model.kernels.Kernel.numpy>`."""
        if len(arrays) != len(self._layout):
            return [self.kernels[0].numpy(*arrays)]  # raises the arity error
        given, shapes = [], []
        for (group, count), value in zip(self._layout, arrays):
            a = np.asarray(value, dtype=float)
            if count is None:
                given.append(a[..., None])
                shapes.append(a.shape)
                continue
            if not a.shape or a.shape[-1] != count:
                raise ValueError(f"kernel {self.name}: group {group!r} needs a trailing axis "
                                 f"of length {count}, got shape {a.shape}")
            given.append(a)
            shapes.append(a.shape[:-1])
        batch = shapes[0] if all(s == shapes[0] for s in shapes) else \
            np.broadcast_shapes(*shapes)
        rows = int(np.prod(batch, dtype=int))
        flat = []
        for a, shape in zip(given, shapes):
            trimmed = shape[next((i for i, d in enumerate(shape) if d != 1), len(shape)):]
            if len(trimmed) > len(batch) or batch[len(batch) - len(trimmed):] != trimmed:
                a = np.broadcast_to(a, batch + a.shape[-1:])
            flat.append(numba_array(a.reshape(-1, a.shape[-1])))
        out = np.empty((rows, sum(self._sizes)))
        if rows and out.shape[1]:
            self._function(*flat, out)
        parts, start = [], 0
        for kernel, size in zip(self.kernels, self._sizes):
            parts.append(out[:, start:start + size].reshape(batch + kernel.shape))
            start += size
        return parts

    def __repr__(self) -> str:
        return f"PointwiseKernel({self.name})"


class CompiledKernels:
    """A problem's kernels with some of them compiled (:class:`PointwiseKernel`), alone or
    together; any other attribute is the problem's own numpy kernel
    (:class:`~mbuq.model.kernels.KernelSet`)."""

    def __init__(self, kernels, compiled: dict, together: dict):
        # Weakly: the set is kept for the problem the kernels belong to, and a strong
        # reference back would keep that problem alive in the cache for ever.
        self._kernels = weakref.ref(kernels)
        self._compiled = compiled
        self._together = together

    def __getattr__(self, name):
        compiled = self.__dict__.get("_compiled", {})
        if name in compiled:
            return compiled[name]
        return getattr(self.__dict__["_kernels"](), name)

    def together(self, names, *arrays) -> list:
        """The values of kernels ``names`` at the same arguments (batch first), in one
        compiled pass when they were compiled together."""
        fused = self._together.get(tuple(names))
        if fused is not None:
            return fused.values(*arrays)
        return [getattr(self, name).numpy(*arrays) for name in names]


def compiled_kernels(owner, kernels, names, label: str, together=()) -> CompiledKernels:
    """:class:`CompiledKernels` of ``kernels`` with ``names`` compiled, and each tuple of
    names in ``together`` compiled as one pass (:meth:`CompiledKernels.together`); kept
    for ``owner`` (the problem) and compiled now, so that timed runs exclude it.

    Parameters
    ----------
    owner : object
        What the compiled set is kept for (weakly): the problem.
    kernels : object
        Where the numpy kernels are read (``getattr``): a
        :class:`~mbuq.model.kernels.KernelSet` or any object with Kernel attributes.
    names : sequence of str
    label : str
        What the kernels are for, in the message printed on stderr when compiling takes
        longer than :data:`~mbuq.compiled.loader.NOTICE_AFTER` seconds.
    together : sequence of tuple of str

    Raises
    ------
    MissingDependencyError
        numba is not installed.
    BackendError
        A kernel that cannot be generated or compiled.
    """
    together = tuple(tuple(group) for group in together)

    def build():
        compiled = {name: PointwiseKernel([getattr(kernels, name)]) for name in names}
        fused = {group: PointwiseKernel([getattr(kernels, name) for name in group])
                 for group in together}
        for kernel in (*compiled.values(), *fused.values()):
            kernel.compile()
        return CompiledKernels(kernels, compiled, fused)

    with _LOCK:
        sets = _SETS.setdefault(owner, {})
    return compiled_once(sets, (id(kernels), tuple(names), together), label, build)


def scheme_kernels(owner, kernels, backend: str, names, label: str, together=()) -> tuple:
    """``(kernels, backend name, note)`` for an intrusive scheme's ``backend`` option:
    ``"numpy"`` gives ``kernels`` themselves; ``"numba"`` their compiled set
    (:func:`compiled_kernels`; kernels of no entries stay numpy), raising what it raises;
    ``"auto"`` the compiled set when numba is installed and the kernels compile, else
    ``kernels`` with the reason as ``note``."""
    names = [n for n in names if int(np.prod(getattr(kernels, n).shape, dtype=int))]
    found, name, note = choose_backend(
        backend, lambda: compiled_kernels(owner, kernels, names, label, together))
    return (kernels if found is None else found), name, note
