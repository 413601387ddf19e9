"""Shared fixtures."""

from __future__ import annotations

import os

import numpy as np
import pytest

import lkm_pin
from lkm_pin import kernel


@pytest.fixture(scope="session")
def paper_knot() -> lkm_pin.LatticeKnot:
    return lkm_pin.trefoil(150, 100, 50)


@pytest.fixture(scope="session")
def paper_robot(paper_knot) -> lkm_pin.KnotManipulator:
    return lkm_pin.KnotManipulator(paper_knot, active="ABCJKL", fixed_link=0, end_effector_link=6)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


def kernel_required() -> bool:
    """CI demands the compiled kernels (LKM_REQUIRE_KERNEL=1): a missing build fails."""
    return os.environ.get("LKM_REQUIRE_KERNEL") == "1"


@pytest.fixture(params=["compiled", "python"])
def backend(request, monkeypatch) -> str:
    """Run a test on the compiled kernels and again on the Python implementation."""
    if request.param == "compiled" and not kernel.enabled():
        reason = f"compiled kernels unavailable: {kernel.unavailable_reason()}"
        if kernel_required():
            pytest.fail(reason)
        pytest.skip(reason)
    monkeypatch.setattr(kernel, "use", request.param == "compiled")
    return request.param
