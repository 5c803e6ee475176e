"""hipmj's own error types.

Every error a user can trigger by bad input or by a failing run is one of these, with
the offending field and what to do about it, so that the CLI can print it and exit 2.
"""
from __future__ import annotations


class HipmjError(Exception):
    """Base class of every error hipmj raises on purpose."""


class ConfigError(HipmjError, ValueError):
    """A configuration value is missing, of the wrong type or non-physical."""

    def __init__(self, field: str, problem: str, fix: str = ""):
        self.field = field
        self.problem = problem
        self.fix = fix
        msg = f"{field}: {problem}"
        if fix:
            msg += f" (fix: {fix})"
        super().__init__(msg)


class GaitDataError(HipmjError, ValueError):
    """A gait table cannot be used as it is."""


class ModelError(HipmjError, ValueError):
    """The MJCF model lacks a body or joint hipmj needs."""


class SolverError(HipmjError, RuntimeError):
    """The film solver did not converge; carries its diagnostics."""

    def __init__(self, message: str, cycles: int = 0, residual: float = float("nan")):
        self.cycles = cycles
        self.residual = residual
        super().__init__(message)


class FilmRupture(HipmjError, RuntimeError):
    """The head reached the cup (|e| >= c): the film has no thickness left."""

    def __init__(self, message: str, time_s: float = float("nan"), state=None):
        self.time_s = time_s
        self.state = state
        super().__init__(message)
