import copy
import pytest

from drake_vs.app.scenario import load_scenario

from support import scenario_path


@pytest.fixture(scope="session")
def _four_points():
    return load_scenario(scenario_path("ibvs_four_points.yaml"))


@pytest.fixture
def four_points(_four_points):
    """A fresh, mutable copy of diagrams/ibvs_four_points.yaml."""
    return copy.deepcopy(_four_points)
