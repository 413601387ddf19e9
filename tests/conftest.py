"""Shared fixtures."""

from __future__ import annotations

import numpy as np
import pytest

import lkm_pin


@pytest.fixture(scope="session")
def paper_knot() -> lkm_pin.LatticeKnot:
    return lkm_pin.trefoil(150, 100, 50)


@pytest.fixture(scope="session")
def paper_robot(paper_knot) -> lkm_pin.KnotManipulator:
    return lkm_pin.KnotManipulator(paper_knot, active="ABCJKL", fixed_link=0, end_effector_link=6)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)
