"""The checks of ``edem validate``, one module (or sub-package) each, every one a
:class:`edem_validation.check.Check` named ``CHECK`` in its module.

:data:`NAMES` is the registry: its order is the report's (its sections, the rows of results.csv, the lines of
the case × engine matrix, the failures) and the pool's among checks of one priority. A new check is its
module here and its name added to :data:`NAMES` (docs/architecture.md, "Adding a check").
"""

from __future__ import annotations

from importlib import import_module

NAMES = ("claims", "case_tables", "convergence", "frontier", "mass_models", "ensembles", "chung_ooi",
         "silo")
CHECKS = tuple(import_module(f"{__name__}.{name}").CHECK for name in NAMES)
