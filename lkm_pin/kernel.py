"""The compiled closure kernels (``_kernel.cpp``): loading and the Python face.

The closure solve and the path tracker of :mod:`lkm_pin.closure` exist twice:
in Python (the reference, readable line by line) and compiled, on
Pinocchio's own C++ kinematics, constraint and SE(3) log, where the
interpreter's cost per call (about 1 us for each Pinocchio or numpy call,
which would dominate a 12-joint problem) is gone. The compiled one is used
when the extension was built at install time; the tests run both and compare
them. Set the environment variable ``LKM_PIN_KERNEL=0`` to use the Python
implementation, and see :func:`enabled`.

The extension is a plain shared library driven through ctypes: arrays of
doubles in and out, no Python objects. Each :class:`KernelProblem` rebuilds
the manipulator's Pinocchio model joint by joint in C++ from the Python one
(the joint types, placements and axes, and the weld constraint), so the two
compute the same kinematics; a test checks the closure error and its
derivative against the Python model's.
"""

from __future__ import annotations

import ctypes
import math
import os
from collections.abc import Callable, Sequence
from importlib import util
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .closure import ClosureProblem

_P = ctypes.c_void_p
_I = ctypes.c_int
_D = ctypes.c_double
#: Signature of the clearance callback: q_pin -> capsule distance.
CLEARANCE_CALLBACK = ctypes.CFUNCTYPE(_D, ctypes.POINTER(_D))

#: The C interface this module drives (LKM_KERNEL_VERSION in _kernel.cpp).
KERNEL_VERSION = 2

_SIGNATURES: dict[str, tuple[object, list[object]]] = {
    "lkm_kernel_version": (_I, []),
    "lkm_pinocchio_version": (ctypes.c_char_p, []),
    "lkm_problem_new": (_P, [_I, _P, _P, _P, _P, _I, _P, _I, _P, _P, _P, _I, _P, _P, _P]),
    "lkm_problem_free": (None, [_P]),
    "lkm_evaluate": (_I, [_P, _P, _P, _P]),
    "lkm_problem_bind": (_I, [_P, _P, _P, _P, _P, _P, _P, _P, _P]),
    "lkm_solve": (_I, [_P, _I]),
    "lkm_solve_from_home": (_I, [_P, _I]),
    "lkm_tracker_new": (_P, [_P, _P, _P, _P, _P, _P, _P, _I, CLEARANCE_CALLBACK, _D, _D, _D]),
    "lkm_tracker_free": (None, [_P]),
    "lkm_tracker_sigma": (_D, [_P]),
    "lkm_tracker_exact_sigma": (_D, [_P]),
    "lkm_tracker_angles": (None, [_P, _P]),
    "lkm_tracker_run": (_I, [_P, _P, _I, _I, _P, _P]),
    "lkm_last_error": (ctypes.c_char_p, []),
}

#: Stop codes of the compiled tracker that are failures, not reasons to stop.
CALLBACK_FAILED, FAILED = 9, 10


class KernelError(RuntimeError):
    """The compiled kernel could not do what was asked (its C++ message attached)."""


def _check(value: object, what: str) -> None:
    if not value or (isinstance(value, int) and value < 0):
        message = _library.lkm_last_error().decode() if _library is not None else ""
        raise KernelError(f"{what} failed in the compiled kernel: {message}")


_JOINT_TYPES = {
    "JointModelRX": 0,
    "JointModelRY": 1,
    "JointModelRZ": 2,
    "JointModelRevoluteUnaligned": 3,
    "JointModelRUBX": 4,
    "JointModelRUBY": 5,
    "JointModelRUBZ": 6,
    "JointModelRevoluteUnboundedUnaligned": 7,
}

_library: ctypes.CDLL | None = None
_load_error: str | None = None
#: Whether to use the kernels when built (the environment's LKM_PIN_KERNEL, read at import).
use = os.environ.get("LKM_PIN_KERNEL", "1") != "0"


def _load() -> ctypes.CDLL | None:
    global _library, _load_error
    if _library is not None or _load_error is not None:
        return _library
    spec = util.find_spec("lkm_pin._kernel")
    if spec is None or spec.origin is None:
        _load_error = "the compiled extension lkm_pin._kernel was not built"
        return None
    try:
        library = ctypes.CDLL(spec.origin)
        library.lkm_kernel_version.restype = _I
        version = library.lkm_kernel_version()
        if version != KERNEL_VERSION:
            raise AttributeError(f"interface version {version}, this module needs {KERNEL_VERSION}")
        for name, (restype, argtypes) in _SIGNATURES.items():
            function = getattr(library, name)
            function.restype = restype
            function.argtypes = argtypes
        built_with = library.lkm_pinocchio_version().decode()
    except (OSError, AttributeError) as error:  # not loadable, or a stale build
        _load_error = f"{spec.origin} is unusable ({error}); reinstall lkm-pin to rebuild it"
        return None
    if built_with != pin.__version__:
        _load_error = (
            f"the compiled extension was built with Pinocchio {built_with} headers but "
            f"Pinocchio {pin.__version__} is installed; reinstall lkm-pin to rebuild it"
        )
        return None
    _library = library
    return library


def enabled() -> bool:
    """Whether the compiled kernels are in use: built, and :data:`use` is true."""
    return use and (_library is not None or _load() is not None)


def unavailable_reason() -> str:
    """Why the compiled kernels are not in use ('' if they are)."""
    if not use:
        return "switched off: LKM_PIN_KERNEL=0 or lkm_pin.kernel.use = False"
    _load()
    return _load_error or ""


def _address(array: NDArray[np.generic]) -> int:
    return int(array.ctypes.data)


def _se3_array(placement: pin.SE3) -> NDArray[np.float64]:
    return np.concatenate([placement.rotation.ravel(), placement.translation])


class KernelProblem:
    """A :class:`~lkm_pin.closure.ClosureProblem` rebuilt in the compiled kernel."""

    def __init__(self, problem: ClosureProblem, settings: Sequence[float]) -> None:
        library = _load()
        if library is None:
            raise KernelError(unavailable_reason())
        self._lib = library
        model = problem.model
        data = model.createData()
        pin.computeJointJacobians(model, data, pin.neutral(model))
        count = model.njoints - 1
        types = np.empty(count, dtype=np.intc)
        axes = np.zeros((count, 3))
        for i in range(1, model.njoints):
            name = model.joints[i].shortname()
            if name not in _JOINT_TYPES:
                raise KernelError(f"the compiled kernel has no joint type {name}")
            types[i - 1] = _JOINT_TYPES[name]
            axes[i - 1] = np.asarray(data.joints[i].S).reshape(6)[3:]  # motion subspace (lin; ang)
        parents = np.array(model.parents[1:], dtype=np.intc)
        placements = np.array(
            [_se3_array(model.jointPlacements[i]) for i in range(1, model.njoints)]
        )
        cm = problem.cm
        robot = problem.robot
        self.n = robot.n
        self.passive_loop = np.array(problem.passive, dtype=np.intc)
        self.active_loop = np.array(problem.active, dtype=np.intc)
        passive_v = np.array(problem.passive_v, dtype=np.intc)
        active_v = np.array(problem.active_v, dtype=np.intc)
        joint_ids = np.array(robot.joint_ids, dtype=np.intc)
        p1, p2 = _se3_array(cm.joint1_placement), _se3_array(cm.joint2_placement)
        self._settings = np.asarray(settings, dtype=float)
        self._keep = (types, parents, placements, axes, p1, p2, passive_v, active_v, joint_ids)
        self.handle = library.lkm_problem_new(
            count,
            _address(types),
            _address(parents),
            _address(placements),
            _address(axes),
            int(cm.joint1_id),
            _address(p1),
            int(cm.joint2_id),
            _address(p2),
            _address(passive_v),
            _address(active_v),
            self.n,
            _address(joint_ids),
            _address(np.ascontiguousarray(problem.weights)),
            _address(self._settings),
        )
        _check(self.handle, "building the closure problem")
        self.nq, self.nv = model.nq, model.nv
        # The solver's buffers, read and written by lkm_solve / lkm_solve_from_home.
        self._home = np.ascontiguousarray(problem.home, dtype=float)
        self.actives, self.q, self.angles = (
            np.zeros(self.n - 6),
            np.zeros(self.nq),
            np.zeros(self.n),
        )
        #: After a solve: the normalised J_p (6 x 6) at the returned iterate.
        self.matrix = np.zeros((6, 6))
        #: After a solve: iterations, raw error, normalised error, and a certified
        #: lower bound on sigma_min / sigma_max of :attr:`matrix` (1 / (|m|_F |m^-1|_F)).
        self.info = np.zeros(4)
        status = library.lkm_problem_bind(
            self.handle,
            *map(_address, (self._home, self.actives, self.q, self.angles, self.matrix, self.info)),
            _address(self.passive_loop),
            _address(self.active_loop),
        )
        _check(status == 0, "binding the solver's buffers")
        self._solve = library.lkm_solve
        self._solve_from_home = library.lkm_solve_from_home

    def __del__(self) -> None:
        handle = getattr(self, "handle", None)
        if handle:
            self._lib.lkm_problem_free(handle)
            self.handle = None

    def evaluate(
        self, q_pin: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The closure error (6,) and its derivative (6, nv) at q_pin, by the kernel."""
        q = np.ascontiguousarray(q_pin, dtype=float)
        if q.shape != (self.nq,):
            raise KernelError(
                f"a Pinocchio configuration of size {self.nq} is needed, not {q.shape}"
            )
        error, derivative = np.zeros(6), np.zeros((6, self.nv))
        status = self._lib.lkm_evaluate(
            self.handle, _address(q), _address(error), _address(derivative)
        )
        _check(status == 0, "evaluating the closure error")
        return error, derivative

    def solve(
        self, q_pin: NDArray[np.float64], angles: NDArray[np.float64], max_iterations: int
    ) -> int:
        """Damped Newton from q_pin and its loop angles; the results are in the buffers.

        Returns 0 converged, 1 budget ran out, 2 no step reduces the error;
        :attr:`q`, :attr:`angles`, :attr:`matrix` and :attr:`info` hold the
        returned iterate.
        """
        self.q[:] = q_pin
        self.angles[:] = angles
        status = int(self._solve(self.handle, max_iterations))
        _check(status >= 0, "the closure solve")
        return status

    def solve_from_home(self, actives: NDArray[np.float64], max_iterations: int) -> int:
        """The closure solve from home (see :func:`lkm_pin.closure.solve`), as :meth:`solve`."""
        self.actives[:] = actives
        status = int(self._solve_from_home(self.handle, max_iterations))
        _check(status >= 0, "the closure solve")
        return status


class KernelTracker:
    """A compiled path tracker, started at a closed configuration.

    ``clearance`` is called (with the Pinocchio configuration) whenever the
    tracker needs the current clearance; it returns the capsule distance.
    """

    def __init__(
        self,
        problem: KernelProblem,
        q_pin: NDArray[np.float64],
        angles: NDArray[np.float64],
        limits: NDArray[np.float64],
        check_interference: bool,
        clearance: Callable[[NDArray[np.float64]], float],
        start_clearance: float,
        diameter: float,
        margin: float,
    ) -> None:
        self.problem = problem
        self._lib = problem._lib
        nq = problem.nq

        #: An exception the clearance callback raised, re-raised by :meth:`run`.
        self.callback_error: BaseException | None = None

        def callback(q: ctypes._Pointer[ctypes.c_double]) -> float:
            try:
                return float(clearance(np.ctypeslib.as_array(q, shape=(nq,)).copy()))
            except BaseException as error:  # re-raised once the kernel has returned
                self.callback_error = error
                return math.nan

        self._callback = CLEARANCE_CALLBACK(callback)  # kept alive as long as the tracker
        q = np.ascontiguousarray(q_pin, dtype=float)
        a = np.ascontiguousarray(angles, dtype=float)
        low = np.ascontiguousarray(limits[:, 0], dtype=float)
        high = np.ascontiguousarray(limits[:, 1], dtype=float)
        self.handle = self._lib.lkm_tracker_new(
            problem.handle,
            _address(q),
            _address(a),
            _address(low),
            _address(high),
            _address(problem.passive_loop),
            _address(problem.active_loop),
            int(check_interference),
            self._callback,
            float(start_clearance),
            float(diameter),
            float(margin),
        )
        _check(self.handle, "starting the tracker")
        self.report = np.zeros(3)

    def __del__(self) -> None:
        handle = getattr(self, "handle", None)
        if handle:
            self._lib.lkm_tracker_free(handle)
            self.handle = None

    def sigma(self) -> float:
        """sigma_min / sigma_max of the singularity monitor's reference (exact at the start)."""
        return float(self._lib.lkm_tracker_sigma(self.handle))

    def exact_sigma(self) -> float:
        """sigma_min / sigma_max of the normalised J_p at the current configuration."""
        sigma = float(self._lib.lkm_tracker_exact_sigma(self.handle))
        _check(not math.isnan(sigma), "the singular values")
        return sigma

    def angles(self) -> NDArray[np.float64]:
        """The current configuration, loop order."""
        out = np.empty(self.problem.n)
        self._lib.lkm_tracker_angles(self.handle, _address(out))
        return out

    def run(
        self, path: NDArray[np.float64], first: int, last: int, out: NDArray[np.float64]
    ) -> int:
        """Track rows first..last-1 of path into out; the first row not reached (last if all).

        path and out must be C-contiguous float arrays; the reason of a stop
        is in :attr:`report` (code, numbers).
        """
        stop = int(
            self._lib.lkm_tracker_run(
                self.handle, path.ctypes.data, first, last, out.ctypes.data, _address(self.report)
            )
        )
        if self.report[0] == CALLBACK_FAILED:
            error = self.callback_error or KernelError("the clearance callback gave no distance")
            self.callback_error = None
            raise error
        _check(self.report[0] != FAILED, "tracking")
        return stop
