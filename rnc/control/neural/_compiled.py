"""The compiled kernel: :func:`.kernel.control_step` and the law of :mod:`.law`, by numba.

Private; :mod:`.backend` imports it when numba imports (``rnc[fast]``), so the package
itself needs numpy alone. Nothing of the law is written here: numba compiles the functions
of :mod:`.law` and :func:`.kernel.control_step` themselves (``register_jitable``), once,
for a batch of arms (one arm is a batch of one: the same code and bits), and this module
adds only

- numba versions of the law's linear-algebra helpers (``law._mv`` and the like): plain
  loops over a batch (numba's own ``@`` and ``linalg.solve`` would need SciPy's BLAS, and
  cost more than their arithmetic at these sizes);
- the plumbing: the kernel's state and constants in three buffers (the kernel's
  attributes are views of them), the views the step takes and the stores of its results,
  and the one compiled entry point.

The entry point is compiled on its first call, once per machine: numba's disk cache
keeps it, keyed by a hash of the three source files, so that an edit of the law
recompiles and a later process only loads them; the cache is in a private folder that is
checked before anything is loaded from it (:mod:`._cache`: refused, the law runs on numpy;
a damaged file is deleted and compiled again). :func:`compile_report` tells what the first
call cost in this process. A failure to compile marks the module :data:`BROKEN` and the
kernels fall back to numpy (:meth:`CompiledKernel.build`). Built with ``background``
(the ``rnc`` command's ``auto``), a kernel not cached yet is not compiled here: the
process runs the numpy kernel (:data:`DEFERRED` says why) while a detached process,
:func:`warm`, compiles and caches the entry point for the next runs.

Against the numpy kernel, from the same state, a step agrees to 1e-12 (relative) in U,
U_NC, V and the estimates; the weight rates agree to the conditioning of J J^T (as two
correct routes do) and, at a saturated hidden neuron, to numpy's tanh, which differs from
the C library's (numba's) in the last bit on some CPUs (AVX-512), amplified by 1/(1-h^2).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Final

import numba
import numpy as np
from numba.core import types
from numba.extending import overload, register_jitable

from ...exceptions import ConfigError
from . import _cache, kernel, law
from .config import NeuralConfig
from .kernel import KernelFallbackWarning, NeuralKernel

#: Why the compiled kernel cannot run in this process (None: it can).
BROKEN: str | None = None
#: Why its disk cache was refused (None: it was not), then also in BROKEN.
CACHE_REFUSED: str | None = None
#: Why this process runs numpy while a background process compiles (None: it does not).
DEFERRED: str | None = None
#: numba's error model for everything compiled here: numpy's floating-point semantics (a
#: division by zero gives inf or NaN, as in the numpy kernel, instead of raising).
_ERRORS: Final = "numpy"

# --- numba versions of the law's helpers, over a batch (one leading dimension) ---
#
# numba compiles the law's functions once, for a batch of arms (one arm is a batch of one:
# the same code, so the same bits). The loops are written out over the arms, not a call of
# a one-arm loop per arm's view: with views the batched law of table1 took 630 ns per arm
# at N = 1000 instead of 260.


def _is_scalar(value: Any) -> bool:
    return isinstance(value, (types.Float, types.Integer))


def _ndims(*values: Any) -> tuple[int, ...] | None:
    """The arrays' ndim, or None when one is not an array."""
    if not all(isinstance(value, types.Array) for value in values):
        return None
    return tuple(value.ndim for value in values)


@overload(law._mv, jit_options={"error_model": _ERRORS})
def _mv(matrix, vector):
    if _ndims(matrix, vector) == (3, 2):
        def mv_batch(matrix, vector):  # pragma: no cover
            count, rows, cols = matrix.shape
            out = np.empty((count, rows))
            for b in range(count):
                for i in range(rows):
                    total = 0.0
                    for j in range(cols):
                        total += matrix[b, i, j] * vector[b, j]
                    out[b, i] = total
            return out
        return mv_batch
    return None


@overload(law._vm, jit_options={"error_model": _ERRORS})
def _vm(vector, matrix):
    if _ndims(vector, matrix) == (2, 3):
        def vm_batch(vector, matrix):  # pragma: no cover
            count, rows, cols = matrix.shape
            out = np.empty((count, cols))
            for b in range(count):
                for j in range(cols):
                    total = 0.0
                    for i in range(rows):
                        total += vector[b, i] * matrix[b, i, j]
                    out[b, j] = total
            return out
        return vm_batch
    return None


@overload(law._dot, jit_options={"error_model": _ERRORS})
def _dot(a, b):
    if _ndims(a, b) == (2, 2):
        def dot_batch(a, b):  # pragma: no cover
            count, size = a.shape
            out = np.empty(count)
            for k in range(count):
                total = 0.0
                for i in range(size):
                    total += a[k, i] * b[k, i]
                out[k] = total
            return out
        return dot_batch
    return None


@overload(law._mm, jit_options={"error_model": _ERRORS})
def _mm(a, b):
    if _ndims(a, b) == (3, 3):
        def mm_batch(a, b):  # pragma: no cover
            count, rows, inner = a.shape
            cols = b.shape[2]
            out = np.empty((count, rows, cols))
            for n in range(count):
                for i in range(rows):
                    for j in range(cols):
                        total = 0.0
                        for k in range(inner):
                            total += a[n, i, k] * b[n, k, j]
                        out[n, i, j] = total
            return out
        return mm_batch
    return None


@overload(law._t, jit_options={"error_model": _ERRORS})
def _t(matrix):
    if _ndims(matrix) == (3,):
        return lambda matrix: np.transpose(matrix, (0, 2, 1))  # pragma: no cover
    return None


@overload(law._col, jit_options={"error_model": _ERRORS})
def _col(value):
    if _is_scalar(value):
        return lambda value: value  # pragma: no cover
    if _ndims(value) is not None:
        return lambda value: value[..., None]  # pragma: no cover
    return None


@overload(law._nan_if_zero, jit_options={"error_model": _ERRORS})
def _nan_if_zero(value):
    if _is_scalar(value):
        return lambda value: np.nan if value == 0.0 else value  # pragma: no cover
    if _ndims(value) == (1,):
        return lambda value: np.where(value == 0.0, np.nan, value)  # pragma: no cover
    return None


@register_jitable(error_model=_ERRORS)
def _eliminate(a, y):
    """Solve a z = y in place (z in y; a destroyed).

    Gaussian elimination with partial pivoting (LAPACK's gesv does the same); a zero
    pivot (an exactly singular matrix, where gesv fails) gives NaN, as law._solve.
    """
    size = y.shape[0]
    for k in range(size):
        pivot = k
        for i in range(k + 1, size):
            if abs(a[i, k]) > abs(a[pivot, k]):
                pivot = i
        if a[pivot, k] == 0.0:
            y[:] = np.nan
            return
        if pivot != k:
            for j in range(size):
                a[k, j], a[pivot, j] = a[pivot, j], a[k, j]
            y[k], y[pivot] = y[pivot], y[k]
        for i in range(k + 1, size):
            factor = a[i, k] / a[k, k]
            for j in range(k + 1, size):
                a[i, j] -= factor * a[k, j]
            y[i] -= factor * y[k]
    for k in range(size - 1, -1, -1):
        total = y[k]
        for j in range(k + 1, size):
            total -= a[k, j] * y[j]
        y[k] = total / a[k, k]


@overload(law._solve, jit_options={"error_model": _ERRORS})
def _solve(matrix, rhs):
    if _ndims(matrix, rhs) == (3, 2):
        def solve_batch(matrix, rhs):  # pragma: no cover
            a, y = matrix.copy(), rhs.copy()
            for k in range(y.shape[0]):
                _eliminate(a[k], y[k])
            return y
        return solve_batch
    return None


# The law's own functions and the step, compiled from their source as they are.
for _function in (law.network_output, law.control_torque, law.lyapunov, law.low_pass,
                  law.input_sensitivity, law.law_bracket, law.weight_rate, law._solve_gram,
                  kernel.control_step):
    register_jitable(error_model=_ERRORS)(_function)


# --- the state and the constants in three buffers ---------------------------------------
#
# Per arm, batch first: M (arms, 2n, m) holds W1 and its rate; D (arms, 2m + 4d, d) holds
# W2, its rate and the four gain matrices; V (arms, 5d + 6) the vectors and the scalars.
# Each field is a slice of rows, so that the compiled code takes views without reshaping
# (and a one-arm step passes three arrays, not twenty: numba's call costs ~60 ns each).
# _batch and CompiledKernel._pack lay them out alike.

#: V's vector fields, in order, and their lengths in units of d.
VECTORS = (("u_prev", 1), ("u_dot", 1), ("u_nc", 1), ("x_prev", 2), ("x_dot", 2))
#: V's scalar fields, in order, after the vectors.
SCALARS = ("lyapunov", "psi", "beta", "tau_u", "tau_x", "damping")
#: D's gain fields, in order, after W2 and its rate.
GAINS = ("lambda1", "lambda2", "phi_gain", "phi_gain_inv")


@register_jitable(error_model=_ERRORS)
def _batch(mw, dw, vw, effort, d, m, anti_windup, dt, first, q, v, q_ref, v_ref, previous,
           out):
    """:func:`.kernel.control_step` on all the arms at once (as numpy runs it)."""
    n = 2 * d
    w1, dw1 = mw[:, 0:n], mw[:, n:2 * n]
    w2, dw2 = dw[:, 0:m], dw[:, m:2 * m]
    at = 2 * m
    lambda1, lambda2 = dw[:, at:at + d], dw[:, at + d:at + 2 * d]
    phi_gain, phi_gain_inv = dw[:, at + 2 * d:at + 3 * d], dw[:, at + 3 * d:at + 4 * d]
    u_prev, u_dot, u_nc = vw[:, 0:d], vw[:, d:2 * d], vw[:, 2 * d:3 * d]
    x_prev, x_dot = vw[:, 3 * d:3 * d + n], vw[:, 3 * d + n:3 * d + 2 * n]
    at = 3 * d + 2 * n  # the scalars: V, psi, beta, tau_u, tau_x (as (N, 1)), damping (N,)
    (command, u, x, new_u_nc, new_u_dot, new_x_dot, new_dw1, new_dw2,
     lyapunov) = kernel.control_step(
        w1, w2, dw1, dw2, u_dot, x_dot, x_prev, previous, dt, first, q, v, q_ref, v_ref,
        lambda1, lambda2, phi_gain, phi_gain_inv, vw[:, at + 1:at + 2], vw[:, at + 2:at + 3],
        vw[:, at + 3:at + 4], vw[:, at + 4:at + 5], vw[:, at + 5], effort, anti_windup)
    out[:] = command
    u_prev[:] = u
    x_prev[:] = x
    u_nc[:] = new_u_nc
    u_dot[:] = new_u_dot
    x_dot[:] = new_x_dot
    dw1[:] = new_dw1
    dw2[:] = new_dw2
    vw[:, at] = lyapunov


@register_jitable(error_model=_ERRORS)
def _misshaped(array, count, d):
    """A batch's input is not (count, d)."""
    return array.shape[0] != count or array.shape[1] != d


def _entry_point(fingerprint: str) -> Any:
    """The compiled entry point: every arm of the buffers (one arm: a batch of one).

    numba's disk cache checks the source file of the function it caches, not those of the
    functions it calls; ``fingerprint`` is a closure variable, which numba puts in the
    cache key, so that an edit of the law or of the step recompiles.
    """

    def arms(mw, dw, vw, effort, d, m, anti_windup, dt, first, q, v, q_ref, v_ref,
             previous, out):  # pragma: no cover (compiled)
        """Every arm's step; 0: done, 1: an input is not shaped (arms, d).

        ``effort`` is always an array: inf where an arm has no limit
        (:meth:`CompiledKernel._pack`).
        """
        _ = fingerprint  # in the cache key (see _entry_point)
        count = out.shape[0]
        if (_misshaped(q, count, d) or _misshaped(v, count, d) or _misshaped(q_ref, count, d)
                or _misshaped(v_ref, count, d) or _misshaped(previous, count, d)
                or _misshaped(out, count, d) or _misshaped(effort, count, d)):
            return 1
        _batch(mw, dw, vw, effort, d, m, anti_windup, dt, first, q, v, q_ref, v_ref,
               previous, out)
        return 0

    return _jit(arms)


def _jit(function: Any) -> Any:
    """``function`` compiled on its first call, cached in rnc's checked folder (:mod:`._cache`)."""
    dispatcher = numba.njit(error_model=_ERRORS)(function)
    try:
        dispatcher._cache = _cache.TrustedCache(  # type: ignore[attr-defined]
            dispatcher.py_func)
    except (RuntimeError, OSError) as error:  # no writable cache folder: compile each time
        warnings.warn(f"the compiled neural kernel cannot be cached on disk ({error}); "
                      "set NUMBA_CACHE_DIR to a writable directory", KernelFallbackWarning,
                      stacklevel=2)
        dispatcher._cache = _cache.NoCache()  # type: ignore[attr-defined]
    return dispatcher


def _summary(error: Exception) -> str:
    """The error's type and first lines, without numba's terminal colours."""
    lines = [line.strip() for line in re.sub(r"\x1b\[[0-9;]*m", "", str(error)).splitlines()]
    text = " ".join(line for line in lines if line)
    return f"{type(error).__name__}: {text[:300]}{'...' if len(text) > 300 else ''}"


def _fingerprint() -> str:
    """A hash of the sources the entry points compile: in their cache key."""
    digest = hashlib.sha256()
    for path in (law.__file__, kernel.__file__, __file__):
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


_ARMS = _entry_point(_fingerprint())


def _say_compiling() -> None:
    _cache._say(f"rnc: compiling the neural law with numba; once per machine, then cached "
                f"in {_cache.cache_root()} (about a minute)")

#: The name of the one compiled variant in :func:`compile_report`: every kernel, one arm
#: or a batch, with effort limits or without (inf), calls the same signature.
VARIANT: Final = "neural law"
#: The first call of the entry point in this process: seconds, and cache hit.
_FIRST_CALLS: dict[str, dict[str, Any]] = {}
#: Whether the kernel being built leaves a cache miss to a background process.
_DEFER = [False]


def _start_warming() -> str:
    """Start :func:`warm` in a detached process; why this one runs numpy meanwhile."""
    package = Path(__file__).resolve().parents[3]  # the folder holding this rnc
    # The same sources as this process (the cache key is their hash): this rnc first.
    env = {**os.environ, "RNC_NEURAL_KERNEL": "numba",
           "PYTHONPATH": os.pathsep.join(
               filter(None, (str(package), os.environ.get("PYTHONPATH"))))}
    command = [sys.executable, "-c", "from rnc.control.neural._compiled import warm; "
               f"raise SystemExit(warm(after={os.getpid()}))"]
    try:
        return _cache.compile_in_background(command, package, env)
    except OSError as error:
        return (f"numba could not be started in the background ({error.strerror}: "
                f"{error.filename}); RNC_NEURAL_KERNEL=numba compiles it in the foreground")


def warm(after: int | None = None) -> int:
    """Compile and cache the entry point (the background compile).

    Runs at the lowest priority, and once process ``after`` (the command that needed the
    law, when given) has ended, so that the command keeps its cores.

    Returns:
        The exit status: 0 when it is cached, 1 when it failed (said).
    """
    with contextlib.suppress(OSError):
        os.nice(19)
    status = 0
    try:
        if after is not None:
            _cache.wait_for(after)
        # Any arm: one signature for every kernel.
        if CompiledKernel.build(2, NeuralConfig(), False, None) is None:
            print(f"rnc: compiling the neural law failed: {BROKEN}", file=sys.stderr)
            status = 1
    finally:
        _cache.release()
    return status


def compile_report() -> dict[str, dict[str, Any]]:
    """What the first call of the compiled entry point cost in this process.

    One key, :data:`VARIANT`, once a kernel was built; its value holds ``seconds``
    (compiling, or loading numba's disk cache) and ``cache`` (``hit``: loaded; ``miss``:
    compiled, then saved).
    """
    return {name: dict(entry) for name, entry in _FIRST_CALLS.items()}


class CompiledKernel(NeuralKernel):
    """:class:`NeuralKernel` whose step runs compiled (numba); the same law and state.

    The state (weights, rates, estimates, the previous U and X, U_NC and V) lives in one
    buffer and the constants in another, batch first (one arm: a batch of one); the
    attributes of :class:`NeuralKernel` are views of them, updated in place by each step
    (``u_nc`` too: copy it to keep it). The entry point accepts exactly the argument types
    it was compiled for (float64 arrays of two dimensions); other inputs are converted.
    """

    name = "numba"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if BROKEN is not None:
            raise RuntimeError(f"the compiled kernel cannot run: {BROKEN}")
        self._pack()
        self._first_call()

    @classmethod
    def build(cls, dof: int, configs: Any, strict: bool,
              effort_limit: np.ndarray | None,
              background: bool = False) -> CompiledKernel | None:
        """The compiled kernel, or None (warned once) when numba cannot compile it.

        ``background``: if the kernel is not cached yet, None (numpy) for this and every
        later ``background`` build of this process, said once on stderr, while a detached
        process compiles it for the next runs (:func:`warm`).
        """
        global BROKEN, DEFERRED
        if BROKEN is not None or (background and DEFERRED is not None):
            return None
        _DEFER[0] = background
        try:
            made = cls.from_configs(dof, configs, strict, effort_limit)
        except _cache.Deferred:
            DEFERRED = _start_warming()
            _cache._say(f"rnc: the neural law runs on numpy this time: {DEFERRED}")
            return None
        except _cache.UntrustedCacheError as error:  # refused before anything was loaded
            global CACHE_REFUSED
            BROKEN = CACHE_REFUSED = str(error)
            _cache._say(f"rnc: {error}; the neural law runs on numpy")
            return None
        except ConfigError:  # the caller's mistake, not the compiler's
            raise
        except Exception as error:
            BROKEN = _summary(error)
            warnings.warn(f"numba could not compile the neural law ({BROKEN}); it runs on "
                          "numpy", KernelFallbackWarning, stacklevel=3)
            return None
        finally:
            _DEFER[0] = False
        assert isinstance(made, CompiledKernel)
        return made

    def _pack(self) -> None:
        """Move the state and the constants into the buffers; the attributes become views."""
        d, m = self.w2.shape[-1], self.w2.shape[-2]
        n = 2 * d
        batch = self.w1.shape[:-2]
        if len(batch) > 1:
            raise ValueError(f"one batch dimension at most, got weights {self.w1.shape}")
        arms = batch[0] if batch else 1
        self._d, self._m, self._batched = d, m, bool(batch)
        self._shape = (arms, d)
        mw = np.zeros((arms, 2 * n, m))
        dw = np.zeros((arms, 2 * m + 4 * d, d))
        vw = np.zeros((arms, 3 * d + 2 * n + len(SCALARS)))
        fields = {"w1": mw[:, :n], "dw1": mw[:, n:], "w2": dw[:, :m], "dw2": dw[:, m:2 * m]}
        at = 2 * m
        for name in GAINS:
            fields[name], at = dw[:, at:at + d], at + d
        at = 0
        for name, size in VECTORS:
            fields[name], at = vw[:, at:at + size * d], at + size * d
        for name in SCALARS:
            fields[name], at = vw[:, at], at + 1
        for name, view in fields.items():
            value = np.asarray(getattr(self, name), dtype=float)
            if name in SCALARS:  # per-arm scalars: floats, (N, 1) or (N,)
                value = value.reshape(-1)
            view[...] = np.broadcast_to(value, view.shape)
            if name in SCALARS[1:]:  # the constants stay as they are
                continue
            if not batch:  # one arm: its views (V: a 0-d one)
                view = view[0] if name != "lyapunov" else vw[0, -len(SCALARS):][:1].reshape(())
            setattr(self, name, view)
        self._buffers = (mw, dw, vw)
        # Without limits, inf: the clip is then the identity (the same bits), and every
        # kernel calls one compiled signature (a None would compile a second, 27 s more).
        # A copy: a broadcast view is read-only, which numba types as another signature.
        self._effort = np.array(np.broadcast_to(
            np.inf if self.effort_limit is None else np.asarray(self.effort_limit, dtype=float),
            (arms, d)))
        # The entry point's leading arguments, the same at every step.
        self._head = (mw, dw, vw, self._effort, d, m, self.anti_windup)

    def _first_call(self) -> None:
        """Compile (or load) this kernel's variant, and time it.

        The entry point then compiles nothing more: a call with other argument types
        raises TypeError (:meth:`step` converts its inputs then).
        """
        if VARIANT in _FIRST_CALLS:
            return
        hits = sum(_ARMS.stats.cache_hits.values())
        # The inputs compile as read-only strided arrays, which take any float64 array of
        # two dimensions (a reference's read-only rows, a strided view, one arm's [None]).
        # Typed from a (1, 2) strided template, so that the signature is the same whatever
        # the arm's joints: a (N, 1) array is contiguous, and would be typed otherwise.
        template = np.zeros((1, 4))[:, ::2]
        template.flags.writeable = False
        signature = tuple(numba.typeof(value) for value in (
            *self._buffers, self._effort, self._d, self._m, self.anti_windup, 0.0, True,
            *(template,) * 5, np.empty(self._shape)))
        _ARMS.disable_compile(False)
        # Loading the disk cache takes a fraction of a second; compiling about a minute,
        # once per machine: the cache says when it is that (a miss), rather than hang.
        removed = len(_cache.REMOVED)
        # Without a disk cache a background compile would be lost: compile here.
        defer = _DEFER[0] and not isinstance(_ARMS._cache, _cache.NoCache)

        def compiling() -> None:
            if defer:  # leave it to a background process (build): nothing is compiled here
                raise _cache.Deferred(VARIANT)
            if len(_cache.REMOVED) == removed:  # else the removal's notice said it
                _say_compiling()

        _cache.on_miss = compiling
        start = time.perf_counter()
        try:
            _ARMS.compile(signature)
        finally:
            _cache.on_miss = _cache.nothing
            if _ARMS.signatures:
                _ARMS.disable_compile()
        seconds = time.perf_counter() - start
        hit = sum(_ARMS.stats.cache_hits.values()) > hits
        _FIRST_CALLS[VARIANT] = {"seconds": seconds, "cache": "hit" if hit else "miss"}

    def _advance(self, dt: float, first: bool, q: np.ndarray, v: np.ndarray,
                 q_ref: np.ndarray, v_ref: np.ndarray, previous: np.ndarray) -> np.ndarray:
        """See :meth:`NeuralKernel._advance`: the compiled step on the buffers."""
        out = np.empty(self._shape)
        head = (*self._head, float(dt), first)  # one compiled signature, whatever dt's type
        inputs: tuple[np.ndarray, ...] = (q, v, q_ref, v_ref, previous)
        if not self._batched:  # one arm: a batch of one, the same code
            inputs = tuple((x if isinstance(x, np.ndarray) else np.asarray(x, dtype=float))[None]
                           for x in inputs)
        try:
            status = _ARMS(*head, *inputs, out)
        except TypeError:  # not the compiled types: convert
            status = _ARMS(*head, *(np.asarray(x, dtype=float) for x in inputs), out)
        if status:
            raise ValueError(f"the step's inputs must each be shaped {self._shape}")
        return out if self._batched else out[0]
