"""Fixtures of the planner tests: the paper arm, seeded generators, example requests."""

from __future__ import annotations

import numpy as np
import pytest

from hiika import Robot, load_robot


@pytest.fixture(scope="session")
def robot() -> Robot:
    """The paper's arm (preset "paper-arm")."""
    return load_robot("paper-arm")


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every test is deterministic."""
    return np.random.default_rng(20261212)
