"""Exceptions raised by cstsim.

Each subclasses a built-in exception as well, so callers can catch either the
cstsim class or the built-in one.  The command line prints them as one-line
messages and exits with status 2.
"""

from __future__ import annotations


class CstError(Exception):
    """Base class of all cstsim errors."""


class ParameterError(CstError, ValueError):
    """Invalid parameter set, scenario or override.

    ``problems`` holds every problem found, one string each, in the form
    ``"<file>: <key>: <reason>"``.
    """

    def __init__(self, problems: list[str] | str):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class ScenarioError(ParameterError):
    """Invalid or unknown scenario."""


class SolverError(CstError, RuntimeError):
    """The integration failed (step size underflow, non-finite state, ...)."""
