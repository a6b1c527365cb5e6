"""Shared fixtures of the tests; the shared small scenes are tests/scenes.py."""
import numpy as np
import pytest



@pytest.fixture
def rng():
    return np.random.default_rng(2024)
