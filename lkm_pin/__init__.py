"""lkm-pin: lattice knots as closed-loop revolute manipulators, analysed with Pinocchio."""

from .closure import ClosureResult, SingularityReport
from .errors import (
    ActiveSetError,
    ClosureConditionError,
    ClosureError,
    InputError,
    KnotGeometryError,
    LKMError,
    NotClosedError,
    SingularActiveSetError,
    TrackingError,
    URDFError,
    ViewerError,
)
from .lattice import LatticeKnot, trefoil
from .manipulator import KnotManipulator, load_urdf
from .screws import Twist
from .velocity import Mobility, admissible_active_sets

__version__ = "0.1.0"

__all__ = [
    "ActiveSetError",
    "ClosureConditionError",
    "ClosureError",
    "ClosureResult",
    "InputError",
    "KnotGeometryError",
    "KnotManipulator",
    "LKMError",
    "LatticeKnot",
    "Mobility",
    "NotClosedError",
    "SingularActiveSetError",
    "SingularityReport",
    "TrackingError",
    "Twist",
    "URDFError",
    "ViewerError",
    "__version__",
    "admissible_active_sets",
    "load_urdf",
    "trefoil",
]
