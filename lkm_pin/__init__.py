"""lkm-pin: lattice knots as closed-loop revolute manipulators, analysed with Pinocchio."""

from .errors import (
    ActiveSetError,
    ClosureConditionError,
    InputError,
    KnotGeometryError,
    LKMError,
    NotClosedError,
    SingularActiveSetError,
    URDFError,
)
from .lattice import LatticeKnot, trefoil
from .manipulator import KnotManipulator, load_urdf
from .screws import Twist
from .velocity import Mobility, admissible_active_sets

__version__ = "0.1.0"

__all__ = [
    "ActiveSetError",
    "ClosureConditionError",
    "InputError",
    "KnotGeometryError",
    "KnotManipulator",
    "LKMError",
    "LatticeKnot",
    "Mobility",
    "NotClosedError",
    "SingularActiveSetError",
    "Twist",
    "URDFError",
    "__version__",
    "admissible_active_sets",
    "load_urdf",
    "trefoil",
]
