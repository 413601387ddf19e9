"""lkm-pin: lattice knots as closed-loop revolute manipulators, analysed with Pinocchio.

The names below are imported on first use (PEP 562), so that ``import
lkm_pin`` and the ``lkm`` command start without loading Pinocchio: the
command line handles Ctrl-C from its first instant, and errors come before
the heavy imports.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Public name -> module that defines it.
_EXPORTS = {
    "ClosureResult": ".analysis.closure",
    "InverseDynamics": ".analysis.dynamics",
    "MassProperties": ".analysis.dynamics",
    "Simulation": ".analysis.dynamics",
    "Mode": ".analysis.modes",
    "ModeSet": ".analysis.modes",
    "PathModes": ".analysis.modes",
    "SingularityReport": ".analysis.singularity",
    "Mobility": ".analysis.velocity",
    "ActiveSetError": ".errors",
    "BranchError": ".errors",
    "ClosureConditionError": ".errors",
    "ClosureError": ".errors",
    "InputError": ".errors",
    "Interrupted": ".errors",
    "KnotGeometryError": ".errors",
    "LKMError": ".errors",
    "NotClosedError": ".errors",
    "SimulationError": ".errors",
    "SingularActiveSetError": ".errors",
    "StopReason": ".errors",
    "SweepError": ".errors",
    "TrackingError": ".errors",
    "URDFError": ".errors",
    "ViewerError": ".errors",
    "LatticeKnot": ".knots",
    "trefoil": ".knots",
    "KnotManipulator": ".manipulator",
    "load_urdf": ".manipulator",
    "Twist": ".screws",
}

__all__ = [
    "ActiveSetError",
    "BranchError",
    "ClosureConditionError",
    "ClosureError",
    "ClosureResult",
    "InputError",
    "Interrupted",
    "InverseDynamics",
    "KnotGeometryError",
    "KnotManipulator",
    "LKMError",
    "LatticeKnot",
    "MassProperties",
    "Mobility",
    "Mode",
    "ModeSet",
    "NotClosedError",
    "PathModes",
    "Simulation",
    "SimulationError",
    "SingularActiveSetError",
    "SingularityReport",
    "StopReason",
    "SweepError",
    "TrackingError",
    "Twist",
    "URDFError",
    "ViewerError",
    "__version__",
    "actuation",
    "dynamics",
    "load_urdf",
    "trefoil",
]


#: Public submodules, imported on first use as attributes.
_SUBMODULES = frozenset(("actuation", "dynamics"))


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS, *_SUBMODULES])


if TYPE_CHECKING:
    from . import actuation, dynamics
    from .analysis.closure import ClosureResult
    from .analysis.dynamics import InverseDynamics, MassProperties, Simulation
    from .analysis.modes import Mode, ModeSet, PathModes
    from .analysis.singularity import SingularityReport
    from .analysis.velocity import Mobility
    from .errors import (
        ActiveSetError,
        BranchError,
        ClosureConditionError,
        ClosureError,
        InputError,
        Interrupted,
        KnotGeometryError,
        LKMError,
        NotClosedError,
        SimulationError,
        SingularActiveSetError,
        StopReason,
        SweepError,
        TrackingError,
        URDFError,
        ViewerError,
    )
    from .knots import LatticeKnot, trefoil
    from .manipulator import KnotManipulator, load_urdf
    from .screws import Twist
