"""Shared fixtures: the paper's platform, one compiled Kinematics per session, a seeded rng.

Other test files rely on the names ``platform``, ``kin`` and ``rng``; keep them stable.
"""
import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest

from stewart_plan.geometry import Platform
from stewart_plan.kinematics import Kinematics


@pytest.fixture
def platform() -> Platform:
    """``Platform.paper()`` (docs/design.md §2)."""
    return Platform.paper()


@pytest.fixture(scope="session")
def kin() -> Kinematics:
    """Kinematics of the paper's platform, built (and compiled) once per session."""
    return Kinematics(Platform.paper())


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh generator with a fixed seed, so failures reproduce."""
    return np.random.default_rng(20240611)
