"""Meshcat views of knot manipulators, served to a browser from a local server."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .viewer import Viewer, find_chromium, snapshot, wait_forever

__all__ = ["Viewer", "find_chromium", "snapshot", "wait_forever"]


def __getattr__(name: str) -> object:
    # Imported on first use, so that ``python -m lkm_pin.view.meshcat_server``
    # starts without loading meshcat and Pinocchio's visualisers.
    if name in __all__:
        return getattr(importlib.import_module(".viewer", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
