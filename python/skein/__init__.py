"""skein: joint anchor-free localization and formation navigation of UAV swarms.

The Python face of the C++ library (docs/python.md): scenarios, the anchor-free CRLB, the snapshot
localizer, the EKF and the closed loop step by step — with estimators and controllers written in
Python — and the Monte Carlo simulation. Positions are float64 arrays of shape (D, M), one column
per node, column 0 the user.
"""
import json as _json

from ._skein import *  # noqa: F401,F403  (the compiled module: every public name)
from ._skein import __version__, parse_scenario
from .sweeps import SweepResult, sweep  # noqa: F401  (skein.sweep(...): docs/sweeps.md)


def _plain(value):
    """json.dumps' fallback: numpy arrays and scalars as lists and numbers."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not a scenario value")


def scenario_from_dict(data, source="<dict>"):
    """A Scenario from a dict with the keys of a scenario file (docs/scenario-format.md).

    The dict goes through JSON text into the YAML reader (JSON is YAML), so it is validated as a
    file is and a bad value raises InputError with the same message, `source` naming it.
    """
    return parse_scenario(_json.dumps(data, default=_plain), source)
