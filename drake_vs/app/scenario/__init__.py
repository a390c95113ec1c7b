"""Scenario files, read and checked (this subpackage reads configuration and builds nothing):
the schema (:mod:`.schema`), the loader (:mod:`.loader`) and the value ranges (:mod:`.ranges`).

The loader's public names (its ``__all__``: the schema's classes, :func:`load_scenario`,
:func:`parse_scenario`, :func:`validate`, ...) are re-exported here, so
``from drake_vs.app.scenario import Scenario, load_scenario`` works."""
from drake_vs.app.scenario.loader import *  # noqa: F401,F403  (re-exported)
from drake_vs.app.scenario.loader import __all__  # noqa: F401
