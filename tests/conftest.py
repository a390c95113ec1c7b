import copy
import os

import pytest

from drake_vs.scenario import load_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def scenario_path(name: str) -> str:
    return os.path.join(ROOT, "diagrams", name)


@pytest.fixture(scope="session")
def _four_points():
    return load_scenario(scenario_path("ibvs_four_points.yaml"))


@pytest.fixture
def four_points(_four_points):
    """A fresh, mutable copy of diagrams/ibvs_four_points.yaml."""
    return copy.deepcopy(_four_points)
