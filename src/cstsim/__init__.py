"""cstsim: simulator of Controlled Start Transmissions (CST).

The planetary gearbox, hydraulic wet clutch and separator-disc temperature of
a CST conveyor drive, after Martinsson (2015), with the physics in a C core.

    >>> import cstsim
    >>> result = cstsim.simulate("thermal-step")
    >>> result.summary["peak_disc_temperature"]   # degC
"""

from . import gearbox
from .errors import CstError, ParameterError, ScenarioError, SolverError
from .params import ParameterSet, builtin_sets, load_parameter_set
from .scenario import Scenario, builtin_scenarios, load_scenario
from .simulation import VERSION, Result, simulate

__version__ = VERSION

__all__ = [
    "simulate",
    "Result",
    "load_parameter_set",
    "load_scenario",
    "builtin_sets",
    "builtin_scenarios",
    "ParameterSet",
    "Scenario",
    "CstError",
    "ParameterError",
    "ScenarioError",
    "SolverError",
    "gearbox",
]
