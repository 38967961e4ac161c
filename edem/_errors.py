"""Errors the user can act on: bad input, a refused time step, a simulation that blew up."""

from __future__ import annotations


class EdemError(Exception):
    """Base class of every error edem reports to the user."""


class CaseError(EdemError):
    """A case file (or a file it names) is invalid: names the file, the field and what is wrong."""

    def __init__(self, path, field: str, problem: str):
        self.path, self.field, self.problem = str(path), field, problem
        super().__init__(f"{self.path}: {field}: {problem}")


class UsageError(EdemError):
    """An option or an environment variable edem reads has a value it cannot use (exit status 2, as bad
    input); the message names it."""


class SimulationBlowUp(EdemError):
    """The run produced non-finite numbers or gained energy it has no source for."""


class EngineMissing(EdemError):
    """A reference engine is not installed; the message says how to install it."""


class EngineRefusal(EdemError):
    """An engine cannot run this case (outside what it models); the message says which part."""


class EngineFailure(EdemError):
    """A reference engine ran but failed (error, time-out); the message carries its own words."""
