"""Fixtures of the planner tests: the paper arm, seeded generators, example requests."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hiika.robot import Robot, load_robot

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="session")
def robot() -> Robot:
    """The paper's arm (preset "paper-arm")."""
    return load_robot("paper-arm")


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every test is deterministic."""
    return np.random.default_rng(20261212)


def example_paths() -> list[Path]:
    """The request files shipped in examples/."""
    return sorted(EXAMPLES.glob("*.json"))


def load_example(name: str) -> dict:
    """One example request as a dict."""
    return json.loads((EXAMPLES / name).read_text())
