"""lkm-pin: lattice knots as closed-loop revolute manipulators, analysed with Pinocchio."""

from .analysis.closure import ClosureResult
from .analysis.singularity import SingularityReport
from .analysis.velocity import Mobility
from .errors import (
    ActiveSetError,
    ClosureConditionError,
    ClosureError,
    InputError,
    KnotGeometryError,
    LKMError,
    NotClosedError,
    SingularActiveSetError,
    StopReason,
    TrackingError,
    URDFError,
    ViewerError,
)
from .knots import LatticeKnot, trefoil
from .manipulator import KnotManipulator, load_urdf
from .screws import Twist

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
    "StopReason",
    "TrackingError",
    "Twist",
    "URDFError",
    "ViewerError",
    "__version__",
    "load_urdf",
    "trefoil",
]
