"""Shared fixtures: the paper's arm and path, a real arm from example-robot-data, and registry arms."""

from importlib.metadata import distribution
from pathlib import Path as FilePath

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from kinsmooth import Path, Robot
from kinsmooth.registry import load_robot

ROOT = FilePath(__file__).resolve().parent.parent
PLANAR3R = ROOT / "robots" / "planar3r.urdf"
PAPER_PATH = ROOT / "paths" / "paper_line.csv"


def erd_urdf(relative: str) -> FilePath:
    """A URDF shipped by the example-robot-data package."""
    return FilePath(distribution("example-robot-data").locate_file(
        f"cmeel.prefix/share/example-robot-data/robots/{relative}"))


UR5 = erd_urdf("ur_description/urdf/ur5_robot.urdf")


@pytest.fixture(scope="session")
def planar3r() -> Robot:
    return Robot.from_urdf(PLANAR3R)


@pytest.fixture(scope="session")
def paper_path() -> Path:
    return Path.from_csv(PAPER_PATH)


@pytest.fixture(scope="session")
def ur5() -> Robot:
    return Robot.from_urdf(UR5, frame="tool0")


@pytest.fixture(scope="session")
def robots():
    """A cache ``name -> Robot`` of registry arms."""
    cache = {}

    def get(name: str) -> Robot:
        if name not in cache:
            cache[name] = load_robot(name)
        return cache[name]

    return get


def random_coordinates(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """Joint coordinates drawn uniformly inside the limits; continuous joints in [-pi, pi) [rad or m]."""
    bounded = np.isfinite(robot.lower) & np.isfinite(robot.upper)
    return rng.uniform(np.where(bounded, robot.lower, -np.pi), np.where(bounded, robot.upper, np.pi))


# Hypothesis profiles of the fuzz tests: "ci" (the default) is derandomised (a fixed set of examples) and
# bounded; "long" (pytest --hypothesis-profile=long) tries thousands of inputs.
settings.register_profile("ci", max_examples=60, derandomize=True, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("long", max_examples=3000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.load_profile("ci")
