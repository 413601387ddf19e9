"""The closure engine: the compiled extension ``lkm_pin.engine._engine`` and its cache.

The loop-closure solve, the path tracker, the velocity analysis and the link
clearance live once, in C++ (``_engine.cpp``) on Pinocchio's own headers and
libraries from the ``pin`` wheel, bound with boost.python and eigenpy as
Pinocchio's own bindings are. An :class:`Engine` takes the ``pin.Model``,
``pin.FrameAnchorConstraintModel`` and ``pin.GeometryModel`` of a
:class:`~lkm_pin.model.LoopModel` (copied once, nothing rebuilt by hand) and
an :class:`~lkm_pin.model.Actuation`.

* :class:`Settings`: every constant of the solve and the tracker, by name
  (defaults in ``_engine.cpp`` only; ``Settings()`` reads them).
* :class:`SolveStatus`, :class:`EngineStop`, :class:`StopCause` and
  :class:`VelocityStatus`: enums of the outcomes; :class:`SolveResult`,
  :class:`TrackResult`, :class:`VelocityResult` and :class:`BatchResult` the
  typed results.
* Thread safety: an engine owns one Pinocchio data; a mutex serialises its
  calls, which release the GIL.

:func:`engine_for` keeps one engine per loop model and actuation.
"""

from __future__ import annotations

import threading
import weakref

import pinocchio  # loads Pinocchio's libraries and Python converters before the extension

from ..model import CLOSURE_TOLERANCE, Actuation, LoopModel

try:
    from ._engine import PINOCCHIO_VERSION as BUILT_AGAINST
    from ._engine import (
        BatchResult,
        Engine,
        Settings,
        SolveResult,
        SolveStatus,
        StopCause,
        Tracker,
        TrackResult,
        VelocityResult,
        VelocityStatus,
    )
    from ._engine import StopReason as EngineStop
    from ._engine import tracker as new_tracker
except ImportError as exc:  # pragma: no cover - a broken install
    raise ImportError(
        f"lkm-pin's compiled engine lkm_pin.engine._engine cannot be loaded ({exc}); "
        "reinstall the package (pip install -e .), which builds it with CMake and a C++17 compiler"
    ) from None

if BUILT_AGAINST != pinocchio.__version__:  # pragma: no cover - a stale build
    raise ImportError(
        f"lkm-pin's engine was built against Pinocchio {BUILT_AGAINST} but "
        f"Pinocchio {pinocchio.__version__} is installed; reinstall lkm-pin (pip install -e .)"
    )

#: The defaults, read from the engine; the closure tolerance is the model's.
DEFAULT_SETTINGS = Settings()
DEFAULT_SETTINGS.closure_tolerance = CLOSURE_TOLERANCE

_lock = threading.Lock()
#: Engines by (id of the loop model, active set); an entry goes with its loop model.
_engines: dict[tuple[int, tuple[int, ...]], Engine] = {}


def _forget(key: int) -> None:
    with _lock:
        for k in [k for k in _engines if k[0] == key]:
            del _engines[k]


def build_engine(loop: LoopModel, actuation: Actuation, settings: Settings | None = None) -> Engine:
    """A new engine for a loop model and an actuation."""
    return Engine(
        loop.model,
        loop.weld,
        loop.geometry,
        list(loop.joint_ids),
        [list(pair) for pair in loop.pair_links],
        loop.end_effector_frame,
        loop.scale,
        loop.limits,
        list(actuation.active),
        DEFAULT_SETTINGS if settings is None else settings,
    )


def engine_for(loop: LoopModel, actuation: Actuation) -> Engine:
    """The cached engine of a loop model and actuation (default settings)."""
    key = (id(loop), actuation.active)
    engine = _engines.get(key)
    if engine is None:
        with _lock:
            engine = _engines.get(key)
            if engine is None:
                if not any(k[0] == key[0] for k in _engines):
                    weakref.finalize(loop, _forget, key[0])
                engine = _engines[key] = build_engine(loop, actuation)
    return engine


__all__ = [
    "BUILT_AGAINST",
    "DEFAULT_SETTINGS",
    "BatchResult",
    "Engine",
    "EngineStop",
    "Settings",
    "SolveResult",
    "SolveStatus",
    "StopCause",
    "TrackResult",
    "Tracker",
    "VelocityResult",
    "VelocityStatus",
    "build_engine",
    "engine_for",
    "new_tracker",
]
