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

    ``implausible``: the plain numbers of the same input no CST could have, found beside
    the problems; a caller that refuses those (unless told to allow them) reports them
    with the rest, so that a file's faults come in one round.
    """

    def __init__(self, problems: list[str] | str, implausible: list[str] | None = None):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        self.implausible = list(implausible or [])
        super().__init__("\n".join(self.problems))


class ScenarioError(ParameterError):
    """Invalid or unknown scenario."""


class SolverError(CstError, RuntimeError):
    """The integration failed (step size underflow, non-finite state, ...)."""
