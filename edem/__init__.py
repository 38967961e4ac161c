"""edem: a 2D discrete element method with true elliptical elements.

The public API is small: load a case, run it, read the result::

    from edem import load_case, run
    result = run(load_case("validation/cases/drop_ar20_mu00.toml"))
    result.impacts[0]["post"]
"""

__version__ = "0.1.0"
__all__ = ["Case", "load_case", "run", "__version__"]


def __getattr__(name):  # lazy, so that importing edem.case does not pull in the whole core
    if name in ("Case", "load_case"):
        from . import case

        return getattr(case, name)
    if name == "run":
        from .fast import run_fast

        return run_fast
    raise AttributeError(name)
