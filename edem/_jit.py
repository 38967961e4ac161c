"""The core's numba decorators, its cache, and two small helpers every compiled module uses.

numba's cache checks only the source file of the function it caches, but the kernels inline the seed's test
(:mod:`edem._pencil`), Table 1 (:mod:`edem._conic`), the shape and space primitives (:mod:`edem._primitives`,
with the shape codes of :mod:`edem._shapes`), the contact geometry (:mod:`edem._geometry`), the followed pair
(:mod:`edem._follow`), the force law (:mod:`edem._forces`), the contact state (:mod:`edem._contacts`) and the
time step (:mod:`edem._integrator`) from other files. So the core's compiled
functions are cached with a stamp of all of those files together: an edit to any of them recompiles every
function that may inline it, and the kernels never run stale machine code.
"""

from __future__ import annotations

import hashlib
import math
import os
import types

import numba
from numba import njit
from numba.core.caching import CacheImpl, InTreeCacheLocator

_HERE = os.path.dirname(os.path.abspath(__file__))
COMPILED_MODULES = ("_jit", "_shapes", "_primitives", "_conic", "_pencil", "_geometry", "_follow",
                    "_forces", "_contacts", "_integrator", "_neighbors", "_kernels")
"""The modules holding compiled code; their sources make up the cache's stamp."""


def _stamp() -> str:
    digest = hashlib.sha256()
    for name in COMPILED_MODULES:
        with open(os.path.join(_HERE, f"{name}.py"), "rb") as source:
            digest.update(source.read())
    return digest.hexdigest()


class _CoreLocator(InTreeCacheLocator):
    """numba's in-tree cache for the core's modules, stale when any compiled module's source changes."""

    def get_source_stamp(self):
        return _stamp()

    @classmethod
    def from_function(cls, py_func, py_file):
        if os.path.dirname(os.path.abspath(py_file)) != _HERE:
            return None
        return super().from_function(py_func, py_file)


if _CoreLocator not in CacheImpl._locator_classes:
    CacheImpl._locator_classes.insert(0, _CoreLocator)

if "NUMBA_THREADING_LAYER" not in os.environ:
    # OpenMP first: numba's default prefers TBB, and with Debian 12's libtbb (installed with YADE) the
    # parallel loop's steps grew slower with every call (0.3 → 4.6 ms per step of a 600-body pour at 2
    # threads, against 0.06 ms with OpenMP and 0.19 ms on one thread).
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

kernel = njit(cache=True, error_model="numpy")
"""Decorator of the kernels: compiled once and cached; IEEE division (inf and NaN, no exceptions)."""
parallel_kernel = njit(cache=True, error_model="numpy", parallel=True)
"""The same, with its ``prange`` loops run on numba's threads (:func:`edem._kernels.advance_parallel`)."""
inline = njit(cache=True, error_model="numpy", inline="always")
"""Decorator of the small helpers, inlined into their callers (a call with many array arguments costs)."""


def parallel_twin(py_func, name: str, **calls):
    """``py_func`` compiled with :data:`parallel_kernel` under another ``name`` (numba caches a function by
    its qualified name, so one source compiled two ways needs two names), the compiled functions it calls
    replaced by ``calls`` (their parallel twins: numba cannot inline a function holding parallel loops)."""
    code = py_func.__code__.replace(co_name=name, co_qualname=name)
    twin = types.FunctionType(code, dict(py_func.__globals__, **calls), name, py_func.__defaults__)
    twin.__qualname__, twin.__module__, twin.__doc__ = name, py_func.__module__, py_func.__doc__
    return parallel_kernel(twin)


@inline
def hypot(x, y):
    """√(x² + y²) (libm's hypot guards against overflow at 8× the cost; lengths here are near 1)."""
    return math.sqrt(x * x + y * y)


@inline
def frame(ci, si, x, y):
    """(u, v): the vector (x, y) in the frame of axes (ci, si), (−si, ci)."""
    return x * ci + y * si, -x * si + y * ci
