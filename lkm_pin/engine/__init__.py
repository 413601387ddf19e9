"""The closure engine: the compiled extension ``lkm_pin.engine._engine`` and its cache.

The loop-closure solve, the path tracker, the velocity analysis, the assembly
modes, the dynamics and the link clearance live once, in C++ on Pinocchio's
own headers and libraries from the ``pin`` wheel: the algorithms in
``include/lkm/*.hpp`` and ``src/*.cpp`` (plain C++, no Python; the program
``lkm-engine-check`` runs them alone), their Python face in
``bindings/expose-*.cpp``, bound with boost.python and eigenpy as Pinocchio's
own bindings are. An :class:`Engine` takes the ``pin.Model``,
``pin.FrameAnchorConstraintModel`` and ``pin.GeometryModel`` of a
:class:`~lkm_pin.model.LoopModel` (copied once, nothing rebuilt by hand) and
an :class:`~lkm_pin.model.Actuation`.

* :class:`Settings`: every constant of the solve and the tracker, by name
  (defaults in ``include/lkm/settings.hpp`` only; ``Settings()`` reads them).
* :class:`SolveStatus`, :class:`EngineStop`, :class:`StopCause`,
  :class:`BranchPath` and :class:`VelocityStatus`: enums of the outcomes;
  :class:`SolveResult`, :class:`TrackResult`, :class:`BranchResult`,
  :class:`VelocityResult` and :class:`BatchResult` the typed results.
* :class:`Dynamics`: the loop's SI model and weld constraint for the
  engine's ``simulate`` (RK4 chunks), ``inverse_rows`` and ``accelerations``
  (``include/lkm/dynamics.hpp``; :mod:`lkm_pin.analysis.dynamics` derives and
  drives them).
* :func:`neutral_kinematics` and :func:`neutral_clearance`: the joint
  placements and the capsules' clearance of a Pinocchio model at its neutral
  configuration, without a ``pin.Data``; the model layer checks each loop
  model it builds with them.
* Thread safety: an engine owns one Pinocchio data; a mutex serialises its
  calls, which release the GIL.

:func:`engine_for` keeps one engine per loop model and actuation. This package
imports Pinocchio alone, so that the model layer below the analyses can call it.
"""

from __future__ import annotations

import threading
import weakref
from collections import OrderedDict
from typing import TYPE_CHECKING

import pinocchio  # loads Pinocchio's libraries and Python converters before the extension

if TYPE_CHECKING:
    from ..model import Actuation, LoopModel

try:
    from ._engine import PINOCCHIO_VERSION as BUILT_AGAINST
    from ._engine import (
        BatchResult,
        BatchSolution,
        BranchBatch,
        BranchPath,
        BranchResult,
        Dynamics,
        Engine,
        InverseRows,
        LoopJacobian,
        Placements,
        Settings,
        SimChunk,
        SimStatus,
        SolveResult,
        SolveStatus,
        StopCause,
        Tracker,
        TrackResult,
        VelocityResult,
        VelocityStatus,
        neutral_clearance,
        neutral_kinematics,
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

#: The defaults, read from the engine (``lkm_pin.model.CLOSURE_TOLERANCE`` is
#: its ``closure_tolerance``). Read them, do not change them (the analyses read
#: some at import): for other constants, build an engine of your own with
#: ``build_engine(loop, actuation, settings)``.
DEFAULT_SETTINGS = Settings()

#: Engines kept per loop model (the most recently used active sets); each holds
#: its own copy of the Pinocchio model, data and capsules (about 0.3 MB for the
#: trefoil, 7 MB at 100 sticks, 90 MB at 400).
ENGINES_PER_LOOP = 8

_lock = threading.RLock()
#: Engines by id of the loop model, then by active set, least recently used first;
#: a loop model's entry goes with it.
_engines: dict[int, OrderedDict[tuple[int, ...], Engine]] = {}


def _forget(key: int) -> None:
    _engines.pop(key, None)  # atomic: safe even from a finalizer run inside engine_for


def build_engine(loop: LoopModel, actuation: Actuation, settings: Settings | None = None) -> Engine:
    """A new engine for a loop model and an actuation."""
    return Engine(
        loop.model,
        loop.weld,
        loop.geometry,
        list(loop.joint_ids),
        list(loop.capsule_links),
        loop.end_effector_frame,
        loop.scale,
        loop.limits,
        list(actuation.active),
        DEFAULT_SETTINGS if settings is None else settings,
    )


def engine_for(loop: LoopModel, actuation: Actuation) -> Engine:
    """The cached engine of a loop model and actuation (default settings)."""
    per_loop = _engines.get(id(loop))
    if per_loop is not None:
        engine = per_loop.get(actuation.active)
        if engine is not None:
            return engine
    with _lock:
        per_loop = _engines.get(id(loop))
        if per_loop is None:
            per_loop = _engines[id(loop)] = OrderedDict()
            weakref.finalize(loop, _forget, id(loop))
        engine = per_loop.get(actuation.active)
        if engine is None:
            engine = per_loop[actuation.active] = build_engine(loop, actuation)
            while len(per_loop) > ENGINES_PER_LOOP:
                per_loop.popitem(last=False)
        else:
            per_loop.move_to_end(actuation.active)
        return engine


__all__ = [
    "BUILT_AGAINST",
    "DEFAULT_SETTINGS",
    "ENGINES_PER_LOOP",
    "BatchResult",
    "BatchSolution",
    "BranchBatch",
    "BranchPath",
    "BranchResult",
    "Dynamics",
    "Engine",
    "EngineStop",
    "InverseRows",
    "LoopJacobian",
    "Placements",
    "Settings",
    "SimChunk",
    "SimStatus",
    "SolveResult",
    "SolveStatus",
    "StopCause",
    "TrackResult",
    "Tracker",
    "VelocityResult",
    "VelocityStatus",
    "build_engine",
    "engine_for",
    "neutral_clearance",
    "neutral_kinematics",
    "new_tracker",
]
