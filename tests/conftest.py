"""Shared fixtures of the dsclab test suite."""

import numpy as np
import pytest


@pytest.fixture
def rng():
    """A freshly seeded generator, so every test draws the same points on every run."""
    return np.random.default_rng(12345)
