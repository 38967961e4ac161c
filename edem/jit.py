"""The core's numba decorators, its cache, and two small helpers every compiled module uses.

numba's cache checks only the source file of the function it caches, but the kernels inline the seed's test
(:mod:`edem.pencil`), Table 1 (:mod:`edem.conic`), the contact geometry (:mod:`edem.geometry`), the followed
pair (:mod:`edem.follow`) and the force law (:mod:`edem.forces`) from other files. So the core's compiled
functions are cached with a stamp of all of those files together: an edit to any of them recompiles every
function that may inline it, and the kernels never run stale machine code.
"""

from __future__ import annotations

import hashlib
import math
import os

from numba import njit
from numba.core.caching import CacheImpl, InTreeCacheLocator

_HERE = os.path.dirname(os.path.abspath(__file__))
COMPILED_MODULES = ("jit", "conic", "pencil", "geometry", "follow", "forces", "neighbors", "kernels")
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

kernel = njit(cache=True, error_model="numpy")
"""Decorator of the kernels: compiled once and cached; IEEE division (inf and NaN, no exceptions)."""
inline = njit(cache=True, error_model="numpy", inline="always")
"""Decorator of the small helpers, inlined into their callers (a call with many array arguments costs)."""


@inline
def hypot(x, y):
    """√(x² + y²) (libm's hypot guards against overflow at 8× the cost; lengths here are near 1)."""
    return math.sqrt(x * x + y * y)


@inline
def frame(ci, si, x, y):
    """(u, v): the vector (x, y) in the frame of axes (ci, si), (−si, ci)."""
    return x * ci + y * si, -x * si + y * ci
