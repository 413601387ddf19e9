r"""Finite motion: position-level loop closure, assembly modes, path tracking, singularities.

With the active angles fixed, the six passive angles :math:`q_p` must make the
closure error vanish,

.. math:: e(q) = \log_6\big({}^{c_1}M_{c_2}(q)\big) = 0 \in \mathbb{R}^6,

the log of the weld's relative placement (Pinocchio's constraint position
error, ordered (linear; angular), linear part in length units). Its exact
derivative is :math:`\partial e / \partial q = J_{\log_6}(({}^{c_1}M_{c_2})^{-1}) J_c`
with J_c Pinocchio's constraint Jacobian. :func:`solve` runs a damped Newton
iteration on the passive columns,

.. math:: E_p \, \Delta q_p = -e, \qquad E_p = D \, \partial e / \partial q_p,

where D divides the linear rows by the longest stick L so that the step and
the convergence tests do not depend on the unit of length. A Newton step that
does not reduce :math:`\lVert D e \rVert` enough is shortened by backtracking
(Armijo's rule). Convergence means :math:`\lVert e \rVert \le 10^{-10}` and
:math:`\lVert D e \rVert \le 10^{-10}` (:data:`SOLVE_TOLERANCE`).

:func:`track` follows one branch of solutions along a path of active angles:
the predictor is the velocity analysis (Eq. 10) applied to the step, the
corrector is the same Newton iteration; a step whose corrector struggles is
halved. Tracking stops, with a report, before the passive Jacobian becomes
singular or changes the sign of its determinant (which would mean passing
through a singularity onto another branch).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import eigenpy
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from . import kernel
from .errors import ClosureError, InputError, TrackingError
from .interference import Clearance
from .manipulator import as_real_array
from .velocity import SINGULAR_TOLERANCE, compute_loop_jacobian, normalise_lengths

if TYPE_CHECKING:
    from .manipulator import KnotManipulator

#: Closure accuracy demanded of a solution: raw and length-normalised error norms.
SOLVE_TOLERANCE = 1e-10
#: For knots so large that positions cannot be resolved to SOLVE_TOLERANCE in double
#: precision (beyond about 1e4 units), the raw norm needs only this times the longest
#: stick (the normalised one still needs SOLVE_TOLERANCE).
ROUNDING_FLOOR = 1e-14
#: Iteration budget of :func:`solve`.
MAX_ITERATIONS = 60
#: Iteration budget of one corrector in :func:`track` before the step is halved.
CORRECTOR_ITERATIONS = 8
#: Chord iterations (reusing the last LU factors) a tracking corrector tries first,
#: each required to shrink the error by CHORD_CONTRACTION.
CHORD_ITERATIONS = 4
CHORD_CONTRACTION = 0.25
#: Largest turn of any joint in one tracking step [rad]; longer steps are halved, so that
#: fast passive swings near singular configurations are followed closely.
MAX_JOINT_STEP = 0.1
#: Factor on the first-order bound of how far links approach in one step (the motion
#: between two tracked configurations is not exactly straight in joint space).
REACH_SAFETY = 1.5
#: The polygon's diameter is measured again after the joints have turned this much [rad].
REMEASURE_TURN = 0.2
#: A step whose predicted motion could use more than this share of the clearance is
#: refused before it is corrected (the corrected motion is checked against all of it).
PREDICTED_SHARE = 0.8
#: Tracking towards a contact stops once the clearance is below this times the longest
#: stick (it would otherwise creep towards contact in ever smaller steps).
CLEARANCE_MARGIN = 1e-3
#: How many times a tracking step may be halved before tracking gives up.
MAX_HALVINGS = 12
#: Tracking stops when sigma_min / sigma_max of the normalised J_p falls below this.
TRACK_SINGULAR_TOLERANCE = 1e-4
#: A corrector failure on the smallest step at sigma below this many times the
#: tolerance is reported as a singularity (the corrector fails there first when
#: the path is coarse).
NEAR_SINGULAR = 10.0
#: A corrector may move the passive joints by at most this fraction of the predicted
#: step (plus TRACK_ABSOLUTE_STEP) before the step counts as a possible branch jump.
TRACK_CORRECTION_RATIO = 0.25
TRACK_ABSOLUTE_STEP = 1e-7
#: Distinct assembly modes differ by more than this in some joint angle [rad].
MODE_DISTINCTION = 1e-6
#: Sufficient-decrease factor of the damped Newton iteration (Armijo).
_ARMIJO = 1e-4
#: Smallest step fraction the backtracking line search tries before declaring stagnation.
_MIN_STEP = 1.0 / 1024


@dataclass(frozen=True)
class ClosureResult:
    """A closed configuration found by :func:`solve`.

    Attributes:
        q: All joint angles in loop order [rad].
        iterations: Newton / LM iterations used.
        error_norm: Norm of the 6D closure error at q (raw, linear part in length units).
        passive_jacobian: A matrix with the singular values of the paper's
            length-normalised J_p at q (see :meth:`ClosureProblem.paper_passive`).
        violations: Joints outside their limits ("D=1.2 not in [-0.5, 1]"); only
            :func:`assembly_modes` with ``within_limits=False`` returns such results.
    """

    q: NDArray[np.float64]
    iterations: int
    error_norm: float
    passive_jacobian: NDArray[np.float64]
    violations: tuple[str, ...] = ()

    @cached_property
    def smallest_singular_value(self) -> float:
        """sigma_min / sigma_max of the normalised J_p at q (an SVD, on first use)."""
        return _sigma_ratio(self.passive_jacobian)

    @property
    def within_limits(self) -> bool:
        """Whether every joint is within its limits."""
        return not self.violations


@dataclass(frozen=True)
class SingularityReport:
    """How close a configuration is to a singularity of the chosen actuation.

    Singular values are those of the Jacobians with linear rows divided by the
    longest stick (unit-free), in descending order.

    Attributes:
        active: The active set.
        jp_singular_values: Singular values of J_p (6,).
        loop_singular_values: Singular values of the full 6 x n loop Jacobian (6,).
        jp_determinant: det J_p of the unnormalised J_p [length^3].
        condition: sigma_max / sigma_min of the normalised J_p (inf if singular).
        length_scale: The length used to normalise [length].
    """

    active: str
    jp_singular_values: NDArray[np.float64]
    loop_singular_values: NDArray[np.float64]
    jp_determinant: float
    condition: float
    length_scale: float

    @property
    def jp_singular(self) -> bool:
        """Whether J_p is singular (sigma_min / sigma_max <= SINGULAR_TOLERANCE)."""
        s = self.jp_singular_values
        return bool(s[-1] <= SINGULAR_TOLERANCE * s[0])

    @property
    def loop_rank(self) -> int:
        """Rank of the loop Jacobian (6 unless the whole chain is singular)."""
        s = self.loop_singular_values
        return int(np.sum(s > SINGULAR_TOLERANCE * s[0]))


class ClosureProblem:
    """The closure residual and its passive Jacobian, evaluated with few Python calls.

    One is cached per manipulator and active set (:func:`closure_problem`); it
    holds views of the robot's Pinocchio model, data and constraint and the
    column maps, so that the solver's inner loop is Pinocchio and Eigen calls.
    """

    def __init__(self, robot: KnotManipulator) -> None:
        self.robot = robot
        self.model, self.data = robot.model, robot.data
        self.cm, self.cd = robot.constraint_model, robot.constraint_data
        columns = robot.velocity_columns()
        self.passive = robot.passive_columns
        self.active = robot.active_columns
        self.passive_v = columns[self.passive]
        self.active_v = columns[self.active]
        self.scale = robot.knot.scale
        self.weights = np.array([1 / self.scale] * 3 + [1.0] * 3)  # Pinocchio (lin; ang)
        self.step = np.zeros(robot.model.nv)
        self.home = robot.to_pinocchio(None)
        self.raw_tolerance = _raw_tolerance(self.scale)
        self.limited = bool(np.isfinite(robot.joint_limits).any())
        self._kernel: kernel.KernelProblem | None = None
        #: Serialises solves and tracks of this problem, which share its Pinocchio data
        #: and the kernel's buffers, when the manipulator is used from several threads.
        self.lock = threading.RLock()
        #: Why this problem runs on the Python implementation although the kernels are built.
        self.kernel_unavailable = ""
        self._home_tangent: NDArray[np.float64] | None = None

    def home_tangent(self) -> NDArray[np.float64] | None:
        """D q_p / d q_a at home (Eq. 10, 6 x (n - 6)), or None if J_p is singular there.

        Computed once; it gives :func:`solve` its first-order start from home.
        """
        if self._home_tangent is None:
            self.evaluate(self.home)
            J = self.jacobian_here()
            lu = eigenpy.FullPivLU(J[:, self.passive_v])
            self._home_tangent = (
                -lu.solve(J[:, self.active_v]) if lu.isInvertible() else np.zeros((6, 0))
            )
        return self._home_tangent if self._home_tangent.shape[1] else None

    def compiled(self) -> kernel.KernelProblem | None:
        """The compiled twin of this problem, or None when the kernels are not in use."""
        if self._kernel is not None and kernel.use:
            return self._kernel
        if not kernel.enabled() or self.kernel_unavailable:
            return None
        try:
            self._kernel = kernel.KernelProblem(
                self, list(kernel_settings(self.raw_tolerance).values())
            )
        except kernel.KernelError as error:  # e.g. a joint type it does not know
            self.kernel_unavailable = str(error)
            return None
        return self._kernel

    def evaluate(self, q_pin: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, float]:
        """Kinematics and joint Jacobians at q_pin; the normalised error and both norms."""
        pin.computeJointJacobians(self.model, self.data, q_pin)
        self.cm.calc(self.model, self.data, self.cd)
        err = self.cd.constraint_position_error
        werr = self.weights * err
        return werr, math.sqrt(err.dot(err)), math.sqrt(werr.dot(werr))

    def jacobian_here(self) -> NDArray[np.float64]:
        """D e / d q (6 x nv, Pinocchio columns) after :meth:`evaluate`: Jlog6 J_c."""
        jc = self.cm.jacobian(self.model, self.data, self.cd)
        return np.asarray(pin.Jlog6(self.cd.c1Mc2.inverse()) @ jc)

    def paper_passive(self, jp: NDArray[np.float64]) -> NDArray[np.float64]:
        """A matrix with the singular values of the paper's normalised J_p, from d e / d q_p.

        At (or within solver tolerance of) closure Jlog6 is the identity, and
        the paper's J_p with rows (w; v_O / L) is -P W oX_c1 jp, with W the
        weights (lin / L; ang) and P the swap of halves; the sign and P are
        left out as they change no singular value.
        """
        return np.asarray(self.weights[:, None] * (self.cd.oMc1.toActionMatrix() @ jp))

    def integrate(
        self,
        q_pin: NDArray[np.float64],
        d_passive: NDArray[np.float64],
        d_active: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """q_pin moved by d_passive (and d_active) on those joints, exactly on the circle."""
        step = self.step
        step[self.passive_v] = d_passive
        step[self.active_v] = 0.0 if d_active is None else d_active
        return np.asarray(pin.integrate(self.model, q_pin, step))


def closure_problem(robot: KnotManipulator) -> ClosureProblem:
    """The cached :class:`ClosureProblem` of a manipulator's current active set."""
    cached = robot._closure_problem
    if cached is None or cached.passive is not robot.passive_columns:
        cached = ClosureProblem(robot)
        robot._closure_problem = cached
    return cached


def kernel_settings(raw_tolerance: float) -> dict[str, float]:
    """The constants above by the names of lkm_pin/_kernel.cpp's Settings, in its order."""
    return {
        "raw_tolerance": raw_tolerance,
        "tolerance": SOLVE_TOLERANCE,
        "armijo": _ARMIJO,
        "min_step": _MIN_STEP,
        "corrector_iterations": CORRECTOR_ITERATIONS,
        "chord_iterations": CHORD_ITERATIONS,
        "chord_contraction": CHORD_CONTRACTION,
        "max_joint_step": MAX_JOINT_STEP,
        "reach_safety": REACH_SAFETY,
        "remeasure_turn": REMEASURE_TURN,
        "predicted_share": PREDICTED_SHARE,
        "max_halvings": MAX_HALVINGS,
        "track_singular_tolerance": TRACK_SINGULAR_TOLERANCE,
        "near_singular": NEAR_SINGULAR,
        "correction_ratio": TRACK_CORRECTION_RATIO,
        "absolute_step": TRACK_ABSOLUTE_STEP,
    }


def _converged(raw: float, merit: float, raw_tolerance: float = SOLVE_TOLERANCE) -> bool:
    return raw <= raw_tolerance and merit <= SOLVE_TOLERANCE


def _raw_tolerance(scale: float) -> float:
    """SOLVE_TOLERANCE, or the rounding floor of positions for knots beyond ~1e4 units."""
    return max(SOLVE_TOLERANCE, ROUNDING_FLOOR * scale)


def _singular_values(matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(eigenpy.HhJacobiSVD(np.ascontiguousarray(matrix)).singularValues())


def _sigma_ratio(matrix: NDArray[np.float64]) -> float:
    s = _singular_values(matrix)
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0


@dataclass
class _Newton:
    """Outcome of :func:`_newton`: the last iterate, evaluated (kinematics done there)."""

    q_pin: NDArray[np.float64]
    angles: NDArray[np.float64]
    iterations: int
    raw: float
    merit: float


def _newton(
    problem: ClosureProblem,
    q_pin: NDArray[np.float64],
    angles: NDArray[np.float64],
    max_iterations: int,
    evaluated: tuple[NDArray[np.float64], float, float] | None = None,
) -> _Newton:
    """Damped Newton on the passive joints, updating q_pin and loop angles together.

    The Newton step is damped by backtracking: the fraction alpha = 1, 1/2,
    1/4, ... of it is taken once the normalised error drops by the factor
    1 - 1e-4 alpha (Armijo). One kinematics pass per trial point serves both
    that test and, once accepted, the next Jacobian. Returns at convergence,
    when the budget runs out, or when no fraction down to 1/1024 reduces the
    error; the Pinocchio data then hold the kinematics of the returned iterate.
    """
    model, cd, passive, passive_v = problem.model, problem.cd, problem.passive, problem.passive_v
    step_v = problem.step
    step_v[:] = 0.0
    _, raw, merit = problem.evaluate(q_pin) if evaluated is None else evaluated
    angles = angles.copy()
    iterations = 0
    while not _converged(raw, merit, problem.raw_tolerance) and iterations < max_iterations:
        # Row weights do not change the Newton step, only the merit below.
        jp = (
            pin.Jlog6(cd.c1Mc2.inverse())
            @ problem.cm.jacobian(model, problem.data, cd)[:, passive_v]
        )
        step = eigenpy.FullPivLU(jp).solve(-cd.constraint_position_error)
        alpha = 1.0
        while True:
            step_v[passive_v] = step if alpha == 1.0 else alpha * step
            trial = pin.integrate(model, q_pin, step_v)
            _, trial_raw, trial_merit = problem.evaluate(trial)
            if trial_merit <= (1.0 - _ARMIJO * alpha) * merit:  # False for nan
                break
            alpha *= 0.5
            if alpha < _MIN_STEP:
                problem.evaluate(q_pin)
                return _Newton(q_pin, angles, iterations, raw, merit)
        q_pin, raw, merit = trial, trial_raw, trial_merit
        angles[passive] += step_v[passive_v]
        iterations += 1
    return _Newton(q_pin, angles, iterations, raw, merit)


def _newton_from_home(
    problem: ClosureProblem, actives: NDArray[np.float64], budget: int
) -> _Newton:
    """Newton from home moved along its tangent by the actives, or from home if that fails."""
    tangent = problem.home_tangent()
    starts = [np.zeros(6)] if tangent is None else [tangent @ actives, np.zeros(6)]
    total = 0
    for predicted in starts:
        angles = np.zeros(problem.robot.n)
        angles[problem.active] = actives
        angles[problem.passive] = predicted
        q_pin = problem.integrate(problem.home, predicted, actives)
        out = _newton(problem, q_pin, angles, budget - total)
        total += out.iterations
        if _converged(out.raw, out.merit, problem.raw_tolerance) or total >= budget:
            break
    return _Newton(out.q_pin, out.angles, total, out.raw, out.merit)


def _check_active_angles(robot: KnotManipulator, active_angles: ArrayLike) -> NDArray[np.float64]:
    return robot.check_active_vector(active_angles, "active_angles", "angles", "rad")


def solve(
    robot: KnotManipulator,
    active_angles: ArrayLike,
    q_guess: ArrayLike | None = None,
    max_iterations: int = MAX_ITERATIONS,
    check_limits: bool = True,
) -> ClosureResult:
    """Close the loop: passive angles for given active angles, from a guess (default home).

    Args:
        robot: The manipulator.
        active_angles: Angles of the active joints, ascending loop order [rad].
        q_guess: Full loop-order configuration whose passive angles start the
            iteration (its active angles are replaced by ``active_angles``).
            None starts from home moved along its tangent, the first-order
            prediction of Eq. 10 (d q_p = -J_p^-1 J_a d q_a, computed once per
            active set), and if the iteration fails from there, from home itself.
        max_iterations: Iteration budget.
        check_limits: Raise if the solution leaves the joint limits (with
            False, the result lists the violations instead).

    Raises:
        ClosureError: If the iteration does not reach :data:`SOLVE_TOLERANCE`
            (no closed configuration near the guess, or none at all), if J_p
            is singular at the solution, or if the solution violates the
            joint limits (the configuration is in ``.configuration``).
    """
    return ClosureResult(*_solve(robot, active_angles, q_guess, max_iterations, check_limits))


def solve_angles(
    robot: KnotManipulator, active_angles: ArrayLike, q_guess: ArrayLike | None = None
) -> NDArray[np.float64]:
    """The configuration of :func:`solve`'s result alone (without building the result).

    The common case, a float array from home on the compiled kernels, takes a
    short path: a solution that converged, with J_p certified regular and no
    joint limits to check, is returned at once. Anything else (including
    input that is not finite, which does not converge) goes through
    :func:`solve`'s full checks, and raises as it does.
    """
    problem = robot._closure_problem
    if (
        q_guess is None
        and problem is not None
        and problem._kernel is not None
        and kernel.use
        and problem.passive is robot.passive_columns
        and not problem.limited
        and type(active_angles) is np.ndarray
        and active_angles.dtype == np.float64
        and active_angles.shape == problem._kernel.actives.shape
    ):
        compiled = problem._kernel
        with problem.lock:
            compiled.actives[:] = active_angles
            status = compiled._solve_from_home(compiled.handle, MAX_ITERATIONS)
            if status == 0 and compiled.info[3] > SINGULAR_TOLERANCE:
                return compiled.angles.copy()
    return _solve(robot, active_angles, q_guess, MAX_ITERATIONS, True)[0]


def _solve(
    robot: KnotManipulator,
    active_angles: ArrayLike,
    q_guess: ArrayLike | None,
    max_iterations: int,
    check_limits: bool,
) -> tuple[NDArray[np.float64], int, float, NDArray[np.float64], tuple[str, ...]]:
    """:func:`solve`: the fields of its ClosureResult."""
    actives = _check_active_angles(robot, active_angles)
    if (
        isinstance(max_iterations, (bool, np.bool_))
        or not isinstance(max_iterations, (int, np.integer))
        or max_iterations < 0
    ):
        raise InputError("max_iterations", max_iterations, "a whole number of iterations >= 0")
    start = None
    if q_guess is not None:
        start = robot.check_configuration(q_guess).copy()
        start[robot.active_columns] = actives
    problem = robot._closure_problem
    if problem is None or problem.passive is not robot.passive_columns:
        problem = closure_problem(robot)
    compiled = problem.compiled()
    bound = 0.0  # a certified lower bound on sigma_min / sigma_max of J_p, if known
    with problem.lock:
        if compiled is not None:
            budget = min(int(max_iterations), 2**31 - 1)  # a C int; never reached
            if start is None:
                compiled.solve_from_home(actives, budget)
            else:
                compiled.solve(robot.to_pinocchio(start), start, budget)
            count, raw, merit, bound = compiled.info.tolist()
            iterations, angles, matrix = int(count), compiled.angles.copy(), compiled.matrix.copy()
        else:
            if start is None:
                out = _newton_from_home(problem, actives, max_iterations)
            else:
                out = _newton(problem, robot.to_pinocchio(start), start, max_iterations)
            iterations, raw, merit, angles = out.iterations, out.raw, out.merit, out.angles
            # At the returned iterate the kinematics are current; within the tolerance of
            # closure Jlog6 is the identity, so J_c alone gives the singular values.
            jc = problem.cm.jacobian(problem.model, problem.data, problem.cd)
            matrix = problem.paper_passive(jc[:, problem.passive_v])
    if not _converged(raw, merit, problem.raw_tolerance):
        reason = (
            "the iteration budget ran out"
            if iterations >= max_iterations
            else "no step reduces the closure error (the active angles may be unreachable "
            "from this guess, or unreachable at all)"
        )
        raise ClosureError(reason, iterations, raw, _sigma_ratio(matrix))
    # The SVD is needed only when the bound does not already show J_p regular.
    if bound <= SINGULAR_TOLERANCE and (sigma := _sigma_ratio(matrix)) <= SINGULAR_TOLERANCE:
        raise ClosureError(
            f"the passive Jacobian J_p of {robot.active} is singular at the solution",
            iterations,
            raw,
            sigma,
        )
    violations = tuple(robot.limit_violations(angles)) if problem.limited else ()
    if violations and check_limits:
        raise ClosureError(
            "the closed configuration violates joint limits: " + ", ".join(violations),
            iterations,
            raw,
            _sigma_ratio(matrix),
            configuration=angles,
        )
    return angles, iterations, raw, matrix, violations


def compute_singularity(robot: KnotManipulator, q: ArrayLike | None = None) -> SingularityReport:
    """Singular values, determinant and condition of J_p and of the loop Jacobian at q."""
    J = compute_loop_jacobian(robot, q)
    scaled = normalise_lengths(J, robot.knot.scale)
    jp = J[:, robot.passive_columns]
    jp_sigma = np.asarray(np.linalg.svd(scaled[:, robot.passive_columns], compute_uv=False), float)
    loop_sigma = np.asarray(np.linalg.svd(scaled, compute_uv=False), float)
    condition = math.inf if jp_sigma[-1] == 0.0 else float(jp_sigma[0] / jp_sigma[-1])
    return SingularityReport(
        active=robot.active,
        jp_singular_values=jp_sigma,
        loop_singular_values=loop_sigma,
        jp_determinant=float(np.linalg.det(jp)),
        condition=condition,
        length_scale=robot.knot.scale,
    )


def _spread_guesses(count: int, seed: int) -> NDArray[np.float64]:
    """Well spread passive-angle guesses in [-pi, pi)^6: a scrambled Halton set."""
    primes = (2, 3, 5, 7, 11, 13)
    rng = np.random.default_rng(seed)
    shifts = rng.uniform(size=6)
    points = np.empty((count, 6))
    for d, base in enumerate(primes):
        for i in range(count):
            f, r, k = 1.0, 0.0, i + 1
            while k > 0:
                f /= base
                r += f * (k % base)
                k //= base
            points[i, d] = r
    return (np.mod(points + shifts, 1.0) - 0.5) * 2.0 * np.pi


def _into_limits(q: NDArray[np.float64], limits: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each angle moved by a multiple of 2 pi into its limits where one fits (same pose)."""
    out = q.copy()
    low, high = limits[:, 0], limits[:, 1]
    for i in np.flatnonzero((q < low) | (q > high)):
        shifted = q[i] + 2.0 * np.pi * np.ceil((low[i] - q[i]) / (2.0 * np.pi))
        if shifted <= high[i]:
            out[i] = shifted
    return out


def wrap_angles(q: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped to [-pi, pi)."""
    return np.asarray(np.mod(np.asarray(q, dtype=float) + np.pi, 2.0 * np.pi) - np.pi)


def assembly_modes(
    robot: KnotManipulator,
    active_angles: ArrayLike,
    starts: int = 256,
    seed: int = 0,
    within_limits: bool = True,
) -> list[ClosureResult]:
    """Distinct closed configurations for the same active angles (multi-start search).

    The six passive joints form a 6R chain whose end pose the active angles
    fix; such a chain has at most 16 real inverse-kinematics solutions. This
    runs :func:`solve` from ``starts`` well spread passive guesses (a
    scrambled Halton set, plus home), keeps the converged ones, wraps angles
    to [-pi, pi) and merges solutions closer than :data:`MODE_DISTINCTION`.
    Each returned mode is verified by its closure error. It is a search, not
    a completeness proof: a mode with a small basin of attraction can be missed.

    Args:
        robot: The manipulator.
        active_angles: Active angles, ascending loop order [rad].
        starts: Number of spread guesses besides home.
        seed: Seed of the guesses' scrambling.
        within_limits: Return only modes within the joint limits (default);
            with False, every mode found, each listing its ``violations``.

    Returns:
        The modes, the one nearest home first, then by distance from home.
    """
    actives = _check_active_angles(robot, active_angles)
    if isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or starts < 0:
        raise InputError("starts", starts, "a number of starts >= 0")
    guesses = np.zeros((int(starts) + 1, robot.n))
    guesses[1:, robot.passive_columns] = _spread_guesses(starts, seed)
    found: list[ClosureResult] = []
    for guess in guesses:
        try:
            result = solve(robot, actives, guess, check_limits=False)
        except ClosureError:
            continue
        q = _into_limits(wrap_angles(result.q), robot.joint_limits)
        if any(np.max(np.abs(wrap_angles(q - m.q))) <= MODE_DISTINCTION for m in found):
            continue
        violations = tuple(robot.limit_violations(q))
        found.append(
            ClosureResult(
                q, result.iterations, result.error_norm, result.passive_jacobian, violations
            )
        )
    found.sort(key=lambda m: float(np.linalg.norm(m.q)))
    return [m for m in found if m.within_limits] if within_limits else found


class _Tracker:
    """State of a continuation along a path of active angles.

    At each solution it keeps the Jacobian J and the LU factors of J_p. A step
    predicts the passive motion with them (Eq. 10), corrects with chord
    iterations (the same LU factors; cheap, and contracting fast for short
    steps), falls back to full damped Newton if those stall, then refreshes J
    at the new solution. For the singularity monitor it keeps a reference SVD
    of the paper's normalised J_p: by Weyl's inequality
    |sigma_i(A + E) - sigma_i(A)| <= |E|_2 <= |E|_F, so
    (s_min - |E|) / (s_max + |E|) bounds sigma_min / sigma_max from below
    without a new SVD, which is computed only when that bound drops below
    half the reference ratio or below the stopping threshold.

    Interference is checked without measuring every step: with the clearance
    c measured at some configuration and sum |dq| = s turned since, no two
    links can have touched while reach s < c (see :meth:`reach`), so the
    clearance is measured again only when a step could break that bound.
    Measurements use their own Pinocchio data at the current configuration.
    """

    def __init__(
        self,
        problem: ClosureProblem,
        q_pin: NDArray[np.float64],
        angles: NDArray[np.float64],
        check_interference: bool = True,
    ) -> None:
        self.problem = problem
        self.q_pin, self.angles = q_pin, angles
        robot = problem.robot
        self.low, self.high = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
        self.check_interference = check_interference
        self.blocking_links: tuple[str, str] | None = None
        # Link j moves relative to link i only through the joints on a path between
        # them, each turning dq_k about an axis no further than the polygon's diameter
        # from any of its points: their distance changes by at most diameter sum |dq|.
        self.diameter = _diameter(robot.joint_positions(angles))
        self.turned = 0.0  # sum |dq| since the diameter was measured
        self.margin = CLEARANCE_MARGIN * robot.knot.scale
        self.measure_data = problem.model.createData()
        self.since = 0.0  # sum |dq| since the clearance was measured
        if check_interference:
            self.clearance = self.measure(q_pin)
        problem.evaluate(q_pin)
        self._refresh()
        self._set_reference(problem.paper_passive(self.J[:, problem.passive_v]))
        self.det_sign = float(np.sign(self.lu.determinant()))

    def _refresh(self) -> None:
        """J and the LU of J_p at the current solution (kinematics already evaluated)."""
        self.J = self.problem.jacobian_here()
        self.Ja = self.J[:, self.problem.active_v]
        self.lu = eigenpy.FullPivLU(self.J[:, self.problem.passive_v])

    def reach(self) -> float:
        """Bound on how far one link can move relative to another per radian of sum |dq|.

        The polygon's diameter grows by at most 2 diameter sum |dq| while the
        joints turn, so the diameter measured before turning by sum |dq| = s
        bounds it by diameter (1 + 2 s).
        """
        return REACH_SAFETY * self.diameter * (1.0 + 2.0 * self.turned)

    def measure(self, q_pin: NDArray[np.float64]) -> Clearance:
        """The clearance at q_pin, with the tracker's own Pinocchio data."""
        model = self.problem.model
        pin.forwardKinematics(model, self.measure_data, q_pin)
        return self.problem.robot.interference.clearance_here(model, self.measure_data)

    def may_touch(self, motion: float, share: float) -> bool:
        """Whether links could touch within ``motion`` more sum |dq| from here.

        True when reach (since + motion) reaches ``share`` of the clearance on
        record; if that was measured before the current configuration, it is
        measured here first and the test repeated with since = 0.
        """
        if self.reach() * (self.since + motion) < share * self.clearance.distance:
            return False
        if self.since > 0.0:
            self.clearance, self.since = self.measure(self.q_pin), 0.0
            return self.reach() * motion >= share * self.clearance.distance
        return True

    def exact_sigma(self) -> float:
        """sigma_min / sigma_max of the paper's normalised J_p at the current solution."""
        self.problem.evaluate(self.q_pin)
        return _sigma_ratio(self.problem.paper_passive(self.J[:, self.problem.passive_v]))

    def _set_reference(self, jp: NDArray[np.float64]) -> None:
        s = _singular_values(jp)
        self.reference, self.s_max, self.s_min = jp, float(s[0]), float(s[-1])
        self.sigma = self.s_min / self.s_max

    def advance(self, target: NDArray[np.float64]) -> str:
        """Move the actives to target on the current branch; '' or the reason it could not."""
        start = self.angles[self.problem.active]
        done, piece = 0.0, 1.0
        while True:
            outcome = self._step(
                target if done + piece >= 1.0 else start + (done + piece) * (target - start)
            )
            if not outcome:
                done += piece
                if done >= 1.0:
                    return ""
                piece = min(2.0 * piece, 1.0 - done)
                continue
            if outcome.startswith("singular"):
                return outcome
            if outcome.startswith("interference") and self.clearance.distance < self.margin:
                return outcome  # as close to contact as tracking goes
            piece /= 2.0
            if piece < 0.5**MAX_HALVINGS:
                if outcome.startswith(("interference", "limits")):
                    return outcome
                # The corrector fails on the smallest step: near a fold it does, say so.
                sigma = self.exact_sigma()
                if sigma < NEAR_SINGULAR * TRACK_SINGULAR_TOLERANCE:
                    return f"singular: sigma_min / sigma_max of J_p is {sigma:.3g} and {outcome}"
                return outcome

    def _step(self, goal: NDArray[np.float64]) -> str:
        problem = self.problem
        passive = problem.passive
        d_active = goal - self.angles[problem.active]
        predicted = -self.lu.solve(self.Ja @ d_active)
        if self.check_interference:  # cheap early refusal, before any corrector work
            predicted_motion = float(np.abs(predicted).sum() + np.abs(d_active).sum())
            if self.may_touch(predicted_motion, PREDICTED_SHARE):
                near = self.clearance
                self.blocking_links = near.names
                return (
                    f"interference: links {near.names[0]} and {near.names[1]} would touch "
                    f"(capsule distance {near.distance:.3g})"
                )
        q_pin = problem.integrate(self.q_pin, predicted, d_active)
        werr, raw, merit = problem.evaluate(q_pin)
        moved = predicted.copy()
        for _ in range(CHORD_ITERATIONS):
            if _converged(raw, merit, problem.raw_tolerance):
                break
            correction = -self.lu.solve(problem.cd.constraint_position_error)
            trial = problem.integrate(q_pin, correction)
            trial_werr, trial_raw, trial_merit = problem.evaluate(trial)
            if not trial_merit <= CHORD_CONTRACTION * merit:
                break
            q_pin, werr, raw, merit = trial, trial_werr, trial_raw, trial_merit
            moved += correction
        angles = self.angles.copy()
        angles[problem.active] = goal
        angles[passive] += moved
        if not _converged(raw, merit, problem.raw_tolerance):
            problem.evaluate(q_pin)
            out = _newton(problem, q_pin, angles, CORRECTOR_ITERATIONS, (werr, raw, merit))
            if not _converged(out.raw, out.merit, problem.raw_tolerance):
                return f"the corrector did not converge (closure error {out.raw:.3g})"
            q_pin, angles = out.q_pin, out.angles
        robot = problem.robot
        outside = np.flatnonzero((angles < self.low) | (angles > self.high))
        if len(outside):
            i = int(outside[0])
            return (
                f"limits: joint {robot.labels[i]} would leave [{self.low[i]:g}, "
                f"{self.high[i]:g}] (at {angles[i]:.6g})"
            )
        motion = np.abs(angles - self.angles)
        if float(motion.max()) > MAX_JOINT_STEP:
            return f"a joint would turn {float(motion.max()):.3g} rad in one step"
        motion_sum = float(motion.sum())
        if self.check_interference and self.may_touch(motion_sum, 1.0):
            # A step that could close the clearance (see __init__) is refused, and so halved.
            near = self.clearance
            self.blocking_links = near.names
            return (
                f"interference: links {near.names[0]} and {near.names[1]} would touch "
                f"(capsule distance {near.distance:.3g})"
            )
        correction_size = float(abs(angles[passive] - self.angles[passive] - predicted).max())
        allowed = TRACK_CORRECTION_RATIO * float(abs(predicted).max()) + TRACK_ABSOLUTE_STEP
        if correction_size > allowed:
            return f"the corrector moved {correction_size:.3g} rad away from the prediction"
        J = problem.jacobian_here()
        lu = eigenpy.FullPivLU(J[:, problem.passive_v])
        jp = problem.paper_passive(J[:, problem.passive_v])
        difference = (jp - self.reference).ravel()
        gap = math.sqrt(difference.dot(difference))
        sigma = (self.s_min - gap) / (self.s_max + gap)
        exact = sigma < max(TRACK_SINGULAR_TOLERANCE, 0.5 * self.sigma)
        if exact:
            sigma = _sigma_ratio(jp)
        if float(np.sign(lu.determinant())) != self.det_sign:
            return f"singular: det J_p changes sign within the step (sigma_min {sigma:.3g})"
        if sigma < TRACK_SINGULAR_TOLERANCE:
            return f"singular: sigma_min / sigma_max of J_p would fall to {sigma:.3g}"
        if exact:
            self._set_reference(jp)
        self.q_pin, self.angles = q_pin, angles
        self.J, self.Ja, self.lu = J, J[:, problem.active_v], lu
        if self.check_interference:
            self.since += motion_sum
            self.turned += motion_sum
            if self.turned > REMEASURE_TURN:
                positions = np.array([problem.data.oMi[j].translation for j in robot.joint_ids])
                self.diameter, self.turned = _diameter(positions), 0.0
        return ""


def track(
    robot: KnotManipulator,
    active_path: ArrayLike,
    q_start: ArrayLike | None = None,
    progress: Callable[[int, int], None] | None = None,
    check_interference: bool = True,
) -> NDArray[np.float64]:
    """Follow the branch through q_start along a path of active angles.

    Args:
        robot: The manipulator.
        active_path: (T, n - 6) active angles, ascending loop order [rad].
        q_start: A closed configuration whose active angles equal the path's
            first row (default home, which needs a first row of zeros).
        progress: Called as progress(done, total) after each path row.
        check_interference: Stop before two non-adjacent stick capsules touch
            (:mod:`lkm_pin.interference`); joint limits are always honoured.

    Returns:
        (T, n) configurations in loop order, the first being q_start.

    Raises:
        TrackingError: Before the passive Jacobian would become singular,
            before two links would touch, before a joint would leave its
            limits, or if the corrector fails even on the smallest step; it
            carries the step index, the reason, the smallest singular value,
            the configurations tracked so far, the furthest configuration
            reached and, for an interference, the two links.
    """
    path = _check_path(robot, active_path)
    q0 = robot.check_configuration(q_start)
    if not np.allclose(q0[robot.active_columns], path[0], rtol=0.0, atol=1e-12):
        raise InputError(
            "q_start",
            q_start,
            f"a closed configuration whose active angles equal the path's "
            f"first row {path[0].tolist()}",
        )
    problem = closure_problem(robot)
    with problem.lock:  # the checks below use the robot's Pinocchio data too
        q_pin = robot.to_pinocchio(q0)
        if not robot.is_closed(q0):
            error = robot.closure_error_norm(q0)
            raise InputError(
                "q_start", q_start, f"a closed configuration (closure error {error:.3g})"
            )
        problem.evaluate(q_pin)
        violations = robot.limit_violations(q0)
        if violations:
            raise InputError(
                "q_start",
                q_start,
                "a configuration within the joint limits, not " + ", ".join(violations),
            )
        if check_interference:
            start_clearance = robot.interference.clearance_here(robot.model, robot.data)
            if start_clearance.touching:
                raise InputError(
                    "q_start",
                    q_start,
                    "an interference-free configuration (links "
                    f"{start_clearance.names[0]} and {start_clearance.names[1]} touch)",
                )
        compiled = problem.compiled()
        if compiled is not None:
            return _track_compiled(problem, compiled, path, q0, q_pin, progress, check_interference)
        return _track_python(problem, path, q0, q_pin, progress, check_interference)


def _track_python(
    problem: ClosureProblem,
    path: NDArray[np.float64],
    q0: NDArray[np.float64],
    q_pin: NDArray[np.float64],
    progress: Callable[[int, int], None] | None,
    check_interference: bool,
) -> NDArray[np.float64]:
    """:func:`track` by :class:`_Tracker`, the Python implementation."""
    robot = problem.robot
    tracker = _Tracker(problem, q_pin, q0.copy(), check_interference)
    if tracker.sigma < TRACK_SINGULAR_TOLERANCE:
        raise TrackingError(
            "J_p is (nearly) singular at q_start",
            0,
            tracker.sigma,
            np.empty((0, robot.n)),
            q0.copy(),
        )
    out = np.empty((len(path), robot.n))
    out[0] = q0
    for t in range(1, len(path)):
        reason = tracker.advance(path[t])
        if reason:
            links = tracker.blocking_links if reason.startswith("interference") else None
            raise TrackingError(
                reason, t, tracker.exact_sigma(), out[:t].copy(), tracker.angles.copy(), links
            )
        out[t] = tracker.angles
        if progress is not None:
            progress(t, len(path) - 1)
    return out


def _track_compiled(
    problem: ClosureProblem,
    compiled: kernel.KernelProblem,
    path: NDArray[np.float64],
    q0: NDArray[np.float64],
    q_pin: NDArray[np.float64],
    progress: Callable[[int, int], None] | None,
    check_interference: bool,
) -> NDArray[np.float64]:
    """:func:`track` by the compiled tracker (the same algorithm as :class:`_Tracker`)."""
    robot = problem.robot
    model, measure_data = problem.model, problem.model.createData()
    record: list[Clearance] = []  # the last clearance measured

    def clearance(q: NDArray[np.float64]) -> float:
        pin.forwardKinematics(model, measure_data, q)
        record[:] = [robot.interference.clearance_here(model, measure_data)]
        return record[0].distance

    tracker = kernel.KernelTracker(
        compiled,
        q_pin,
        q0,
        robot.joint_limits,
        check_interference,
        clearance,
        clearance(q_pin) if check_interference else math.inf,
        _diameter(robot.joint_positions(q0)),
        CLEARANCE_MARGIN * robot.knot.scale,
    )
    sigma = tracker.sigma()
    if sigma < TRACK_SINGULAR_TOLERANCE:
        raise TrackingError(
            "J_p is (nearly) singular at q_start", 0, sigma, np.empty((0, robot.n)), q0.copy()
        )
    out = np.empty((len(path), robot.n))
    out[0] = q0
    rows = np.ascontiguousarray(path)
    chunk = 25 if progress is not None else 2000  # returns to Python (and Ctrl-C) between chunks
    first = 1
    while first < len(path):
        last = min(len(path), first + chunk)
        stop = tracker.run(rows, first, last, out)
        if progress is not None:
            for t in range(first, stop):
                progress(t, len(path) - 1)
        if stop < last:
            code, a, b = tracker.report.tolist()
            near = record[0] if record else None
            reason = _describe_stop(robot, int(code), a, b, near)
            links = near.names if near is not None and reason.startswith("interference") else None
            raise TrackingError(
                reason, stop, tracker.exact_sigma(), out[:stop].copy(), tracker.angles(), links
            )
        first = last
    return out


def _describe_stop(
    robot: KnotManipulator, code: int, a: float, b: float, near: Clearance | None
) -> str:
    """The message of a compiled tracker's stop (the same words as :class:`_Tracker`'s)."""
    if code >= 800:  # near a singularity, with the reason of the last failed step
        inner = _describe_stop(robot, code - 800, b, 0.0, near)
        return f"singular: sigma_min / sigma_max of J_p is {a:.3g} and {inner}"
    if code == 1:
        return f"singular: sigma_min / sigma_max of J_p would fall to {a:.3g}"
    if code == 2:
        return f"singular: det J_p changes sign within the step (sigma_min {a:.3g})"
    if code == 3 and near is not None:
        return (
            f"interference: links {near.names[0]} and {near.names[1]} would touch "
            f"(capsule distance {near.distance:.3g})"
        )
    if code == 4:
        return f"the corrector did not converge (closure error {a:.3g})"
    if code == 5:
        i = int(a)
        low, high = robot.joint_limits[i]
        return f"limits: joint {robot.labels[i]} would leave [{low:g}, {high:g}] (at {b:.6g})"
    if code == 6:
        return f"a joint would turn {a:.3g} rad in one step"
    if code == 7:
        return f"the corrector moved {a:.3g} rad away from the prediction"
    raise RuntimeError(f"unknown stop code {code} from the compiled tracker")


def _diameter(points: NDArray[np.float64]) -> float:
    """Largest distance between two of the points."""
    differences = points[:, None, :] - points[None, :, :]
    return float(np.sqrt((differences**2).sum(axis=2)).max())


def _check_path(robot: KnotManipulator, active_path: ArrayLike) -> NDArray[np.float64]:
    count = len(robot.active_indices)
    path = as_real_array(active_path)
    if path.ndim != 2 or path.shape[1] != count or len(path) < 1 or not np.isfinite(path).all():
        raise InputError(
            "active_path",
            getattr(path, "shape", active_path),
            f"a (T, {count}) array of finite active angles ({robot.active}) [rad], T >= 1",
        )
    return path


#: Amplitudes [rad] of the demonstration loop, per active joint in ascending order.
DEMO_AMPLITUDES = (0.15, -0.075, 0.12, 0.045, -0.15, 0.09)


def demo_path(robot: KnotManipulator, rows: int = 200) -> NDArray[np.float64]:
    """A closed loop of active motion from home and back: a(s) = A sin(2 pi s), s in [0, 1].

    For six active joints A is :data:`DEMO_AMPLITUDES`; otherwise its pattern is
    repeated. On the paper's trefoil the whole loop is tracked without meeting
    a singularity (tested).
    """
    if rows < 2:
        raise InputError("rows", rows, "at least 2 path rows")
    count = len(robot.active_indices)
    amplitudes = np.resize(np.array(DEMO_AMPLITUDES), count)
    s = np.linspace(0.0, 1.0, rows)
    return np.asarray(np.sin(2.0 * np.pi * s)[:, None] * amplitudes[None, :])


def line_path(
    robot: KnotManipulator, target: ArrayLike, rows: int = 200, start: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Active angles on the straight line from start (default home) to target, rows rows."""
    if rows < 2:
        raise InputError("rows", rows, "at least 2 path rows")
    goal = _check_active_angles(robot, target)
    origin = np.zeros_like(goal) if start is None else _check_active_angles(robot, start)
    s = np.linspace(0.0, 1.0, rows)[:, None]
    return np.asarray(origin + s * (goal - origin))
