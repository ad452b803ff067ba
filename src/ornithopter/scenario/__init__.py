"""Flight scenarios: what to fly, described in a TOML file or built in Python.

A scenario names the vehicle, the flight condition, the stroke, the held
joints, the aerodynamic model, the control law, the trim problem and the
integration settings. Its schema (:mod:`ornithopter.scenario.schema`) holds
every key, rule and default in one place; the defaults are the paper's case, so
a file holding only

.. code-block:: toml

    [scenario]
    name = "paper"

flies it, as does ``Scenario("paper")``. The trim parameters a scenario may
free are listed by the registry :data:`TRIM_PARAMETERS`
(:mod:`ornithopter.scenario.parameters`). Packaged scenarios (``data/`` in
this package, :func:`packaged_scenarios`) load by name. See
``docs/scenarios.md`` for the file layout.

>>> from ornithopter.scenario import Scenario, default_scenario
>>> default_scenario() == Scenario("paper_level_flight")
True
"""

from .core import (DEFAULT_SCENARIO_FILE, PRESETS, SCENARIO_FOLDER, Scenario, default_scenario, load_scenario,
                   loads_scenario, packaged_scenarios, scenario_from_dict)
from .parameters import TRIM_PARAMETERS, TrimParameter, trim_parameter
from .schema import ScenarioDocument, validate_document
from .setup import FlightSetup

__all__ = ["Scenario", "FlightSetup", "load_scenario", "loads_scenario", "scenario_from_dict", "default_scenario",
           "packaged_scenarios", "TRIM_PARAMETERS", "TrimParameter", "ScenarioDocument"]
