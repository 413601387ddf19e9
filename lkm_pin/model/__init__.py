"""The model layer: the loop model built once from URDF text, the actuation, and the URDF edge."""

from .actuation import Actuation
from .layout import TreeLayout, default_cut
from .loop import CLOSURE_TOLERANCE, LoopModel
from .urdf import build_urdf, read_loop

__all__ = [
    "CLOSURE_TOLERANCE",
    "Actuation",
    "LoopModel",
    "TreeLayout",
    "build_urdf",
    "default_cut",
    "read_loop",
]
