r"""Finite motion: position-level loop closure, path tracking, singularities.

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
:math:`\lVert D e \rVert \le 10^{-10}` (the engine's ``Settings.tolerance``).
The iteration's state is the vector of loop angles itself, so the angles
returned are exactly the point whose error was measured.

:func:`track` follows one branch of solutions along a path of active angles:
the predictor is the velocity analysis (Eq. 10) applied to the step, the
corrector is the same Newton iteration; a step whose corrector struggles is
halved. Tracking stops, with a report, before the passive Jacobian becomes
singular or changes the sign of its determinant (which would mean passing
through a singularity onto another branch), before two links touch and
before a joint leaves its limits.

:func:`solve_branch` (and :func:`solve_closure`, by default) returns the
closed configuration on the branch through its start (home, or the guess):
the one that tracking the straight line of active angles from the start's to
the ones asked for reaches. Newton answers when a cheap test shows that its
answer is that one; otherwise the line is tracked and the end polished.

All of them run in the engine (:mod:`lkm_pin.engine`); this module checks the
inputs, turns the engine's typed outcomes into results and errors, and
holds what is not an inner loop (paths). Assembly modes are in
:mod:`lkm_pin.analysis.modes`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..engine import (
    DEFAULT_SETTINGS,
    BranchPath,
    BranchResult,
    Engine,
    EngineStop,
    SolveResult,
    SolveStatus,
    StopCause,
    TrackResult,
    engine_for,
    new_tracker,
)
from ..errors import (
    BranchError,
    ClosureError,
    InputError,
    Interrupted,
    StopReason,
    TrackingError,
)
from ..inputs import (
    as_real_array,
    check_active_values,
    check_callback,
    check_configuration,
    check_count,
    check_flag,
    is_float_vector,
)
from ..model import CLOSURE_TOLERANCE, Actuation, LoopModel
from .interference import clearance_of

#: The engine's iteration budget of one solve.
MAX_ITERATIONS = DEFAULT_SETTINGS.max_iterations

#: Path rows the engine tracks per call; between calls progress is reported and
#: Ctrl-C is seen.
TRACK_CHUNK = 2000
#: The same with a progress callback.
PROGRESS_CHUNK = 25

_REASONS = {
    EngineStop.SINGULARITY: StopReason.SINGULARITY,
    EngineStop.INTERFERENCE: StopReason.INTERFERENCE,
    EngineStop.JOINT_LIMIT: StopReason.JOINT_LIMIT,
    EngineStop.NO_CONVERGENCE: StopReason.NO_CONVERGENCE,
}


def _sigma_ratio(matrix: NDArray[np.float64]) -> float:
    s = np.linalg.svd(matrix, compute_uv=False)
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0


@dataclass(frozen=True)
class ClosureResult:
    """A closed configuration found by :func:`solve`.

    Attributes:
        q: All joint angles in loop order [rad].
        iterations: Newton iterations used.
        error_norm: Norm of the 6D closure error at q (raw, linear part in length units).
        passive_jacobian: A matrix with the singular values of the paper's
            length-normalised J_p at q.
        violations: Joints outside their limits ("D=1.2 not in [-0.5, 1]"); only
            :func:`solve` with ``check_limits=False`` returns such results.
        method: How the answer was found: ``"newton"`` (the Newton solve alone;
            from :func:`solve_branch`, accepted by its branch test) or
            ``"continuation"`` (:func:`solve_branch` tracked the line of active
            angles, then polished the end by Newton).
    """

    q: NDArray[np.float64]
    iterations: int
    error_norm: float
    passive_jacobian: NDArray[np.float64]
    violations: tuple[str, ...] = ()
    method: str = "newton"

    @cached_property
    def smallest_singular_value(self) -> float:
        """sigma_min / sigma_max of the normalised J_p at q (an SVD, on first use)."""
        return _sigma_ratio(self.passive_jacobian)

    @property
    def within_limits(self) -> bool:
        """Whether every joint is within its limits."""
        return not self.violations


def limit_violations(loop: LoopModel, q: NDArray[np.float64]) -> list[str]:
    """Joints of q (loop order) outside their limits, as "D=1.2 not in [-0.5, 1]"."""
    low, high = loop.limits[:, 0], loop.limits[:, 1]
    bad = np.flatnonzero((q < low) | (q > high))
    return [f"{loop.labels[i]}={q[i]:.6g} not in [{low[i]:g}, {high[i]:g}]" for i in bad]


def check_active_angles(actuation: Actuation, active_angles: ArrayLike) -> NDArray[np.float64]:
    """One finite angle per active joint [rad], or an InputError saying so."""
    return check_active_values(
        active_angles, actuation.name, len(actuation.active), "active_angles", "angles", "rad"
    )


def solve(
    loop: LoopModel,
    actuation: Actuation,
    active_angles: ArrayLike,
    q_guess: ArrayLike | None = None,
    max_iterations: int | None = None,
    check_limits: bool = True,
) -> ClosureResult:
    """Close the loop: passive angles for given active angles, from a guess (default home).

    Args:
        loop: The loop model.
        actuation: The actuation.
        active_angles: Angles of the active joints, ascending loop order [rad].
        q_guess: Full loop-order configuration whose passive angles start the
            iteration (its active angles are replaced by ``active_angles``).
            None starts from home's second-order prediction (the tangent of
            Eq. 10, d q_p = -J_p^-1 J_a d q_a, and its derivative, found once
            per engine, at the actives' angles wrapped to (-pi, pi]), and if
            the iteration fails from there, from home itself.
        max_iterations: Iteration budget (default the engine's, 60).
        check_limits: Raise if the solution leaves the joint limits (with
            False, the result lists the violations instead).

    Raises:
        ClosureError: If the iteration does not reach the closure tolerance
            (no closed configuration near the guess, or none at all), if J_p
            is singular at the solution, or if the solution violates the
            joint limits (the configuration is in ``.configuration``).
    """
    actives = check_active_angles(actuation, active_angles)
    budget = DEFAULT_SETTINGS.max_iterations if max_iterations is None else max_iterations
    budget = check_count("max_iterations", budget, 0, "a whole number of iterations >= 0")
    guess = None
    if q_guess is not None:
        guess = check_configuration(q_guess, loop.labels, "q_guess")
    engine = engine_for(loop, actuation)
    result = engine.solve(actives, guess, min(budget, 2**31 - 1))
    return _result(loop, actuation, engine, result, budget, check_limits)


def _result(
    loop: LoopModel,
    actuation: Actuation,
    engine: object,
    result: SolveResult,
    budget: int,
    check_limits: bool,
) -> ClosureResult:
    matrix = np.asarray(result.passive_matrix)
    if not result.converged:
        reason = (
            "the iteration budget ran out"
            if result.status == SolveStatus.BUDGET
            else "no step reduces the closure error (the active angles may be unreachable "
            "from this guess, or unreachable at all)"
        )
        raise ClosureError(reason, result.iterations, result.error_norm, _sigma_ratio(matrix))
    angles = np.asarray(result.angles)
    if not engine.regular(result):  # type: ignore[attr-defined]
        raise ClosureError(
            f"the passive Jacobian J_p of {actuation.name} is singular at the solution",
            result.iterations,
            result.error_norm,
            _sigma_ratio(matrix),
        )
    violations = tuple(limit_violations(loop, angles)) if loop.limited else ()
    if violations and check_limits:
        raise ClosureError(
            "the closed configuration violates joint limits: " + ", ".join(violations),
            result.iterations,
            result.error_norm,
            _sigma_ratio(matrix),
            configuration=angles,
        )
    return ClosureResult(angles, result.iterations, result.error_norm, matrix, violations)


#: The values of ``branch`` (see :func:`solve_closure`).
BRANCHES = ("guess", "any")


def solve_branch(
    loop: LoopModel,
    actuation: Actuation,
    active_angles: ArrayLike,
    q_guess: ArrayLike | None = None,
    check_interference: bool = False,
) -> ClosureResult:
    """The closed configuration on the branch through q_guess (home when omitted).

    The branch is defined by continuation: the answer is the configuration
    that tracking (:func:`track`) the straight line of active angles from the
    start's to ``active_angles`` reaches. The angles are used as given, not
    wrapped: the line from 0 to 4 rad is that line, not the one to
    4 - 2 pi, and it can end elsewhere.

    * **Newton first.** From home this is the solve of :func:`solve` (from
      home's second-order prediction, then from home itself), at the same
      cost; from another start, Newton from the start's first-order
      prediction (Eq. 10). Its answer is taken, with ``method="newton"``, when
      the line is at most 1 rad long (largest active change,
      ``Settings.branch_reach``), det J_p at the answer has the start's sign
      (tracking never changes it: the tracker stops before a sign change),
      and the answer's passive angles are within 0.1 rad
      (``Settings.branch_residual``), each after wrapping, of an estimate of
      the branch's end from its derivatives at both ends: from home the
      third-order q_p(0) + 2/3 T0 d + 1/6 d'C d + 1/3 T1 d (T0, T1 the
      tangents of Eq. 10 at the start and at the answer, C the home
      curvature of the prediction, d the change of the actives), from
      another start the trapezoid q_p(0) + (T0 + T1) d / 2. An answer whole
      turns away from the estimate is moved by those turns. The test costs a
      few 6 x 6 products on top of the solve (the inverse of J_p at the
      answer is already at hand).
    * **Measured** on the paper's trefoil against independent tracking of
      the same lines (200 rows), over seeded inputs uniform within a box: no
      answer the test took was on another branch (0 of 9869 taken among
      20000 inputs within +-0.5 rad of home, 0 of 1399 among 20000 within
      +-1.0 rad, 0 of 1940 among 2000 within +-0.2 rad; from the other
      assembly mode at home 0 of 281 and 0 of 9 among 3000 within +-0.5 and
      +-1.0 rad; from 3000 closed starts within +-0.3 rad, lines within
      +-0.5 rad of them, 0 of 934). The margin: Newton answers on another
      branch that keep the sign of det J_p are at least 1.06 rad (+-0.5) and
      0.41 rad (+-1.0) from home's estimate, 10.6 and 4.1 times the 0.1 rad
      accepted, and at least 0.53 and 0.34 rad (5.3 and 3.4 times) from the
      trapezoid's from the other mode (0.68 rad, 6.8 times, from the moving
      starts). Newton answers 97.0 % of the inputs within +-0.2 rad of home,
      49 % within +-0.5 rad and 7 % within +-1.0 rad.
    * **Otherwise continuation**: the line is tracked (the engine's tracker,
      rows 0.05 rad apart, ``Settings.continuation_step``) and the end is
      polished by Newton at exactly ``active_angles``, with
      ``method="continuation"``. Its answers agreed with the 200-row
      tracking everywhere above but in 1 of 20000 inputs within +-1.0 rad
      (and 1 of 3000 from the other mode), lines that pass close to a fold,
      where how finely the line is followed decides the branch.
    * **A guess that is not closed** (closure error above the solve's
      tolerance) is first closed by Newton at its own active angles; the
      branch is the one through that closed configuration. Home given as
      the guess (all zeros) is home.
    * **Interference** is not checked by default: the branch is a matter of
      kinematics, as for :func:`solve`, and the fast path sees only the two
      ends of the line. With ``check_interference=True`` the line is always
      tracked, with the tracker's interference check. Joint limits are always
      honoured: along the tracked line, and at the fast path's answer (a
      branch that leaves the limits and comes back between the start and the
      answer is not seen by the fast path).

    Args:
        loop: The loop model.
        actuation: The actuation.
        active_angles: Angles of the active joints, ascending loop order [rad].
        q_guess: A full loop-order configuration, the start of the branch
            (default home).
        check_interference: Track the line, stopping before two links touch.

    Raises:
        BranchError: (a :class:`ClosureError`) when tracking the line stops:
            before a singularity (J_p's sigma_min / sigma_max would fall below
            1e-4 or det J_p would change sign), before two links touch (with
            ``check_interference``), before a joint leaves its limits, or if
            the corrector fails on its smallest step; the message gives the
            share s of the line reached and sigma_min / sigma_max of J_p there,
            ``.stop`` the :class:`StopReason`, ``.fraction`` s and
            ``.configuration`` the furthest closed configuration reached. Also
            when the start itself is singular, outside the limits or touching,
            and for lines longer than 100 rad (``Settings.max_line``, ``.stop``
            None), which are not tracked.
        ClosureError: If q_guess is not closed and Newton does not close it at
            its own active angles, or (start and answer being equal) J_p is
            singular at the answer or it violates the limits.
    """
    actives = check_active_angles(actuation, active_angles)
    check_interference = check_flag("check_interference", check_interference)
    guess = None if q_guess is None else check_configuration(q_guess, loop.labels, "q_guess")
    engine = engine_for(loop, actuation)
    result = engine.solve_branch(actives, guess, check_interference)
    return _branch_answer(loop, actuation, engine, result, "home" if guess is None else "the guess")


def _branch_answer(
    loop: LoopModel, actuation: Actuation, engine: Engine, result: BranchResult, start: str
) -> ClosureResult:
    """The answer of a branch solve, or the error saying why there is none."""
    path = result.path
    if path == BranchPath.NOT_CLOSED:
        failed = result.solve
        raise ClosureError(
            "q_guess is not closed, and Newton from it does not close the loop at its own "
            "active angles",
            failed.iterations,
            failed.error_norm,
            _sigma_ratio(np.asarray(failed.passive_matrix)),
        )
    if path == BranchPath.TOO_LONG:
        raise BranchError(
            None,
            f"the straight line of active angles from {start} is {result.line:.4g} rad long "
            f"(largest active change), beyond the {DEFAULT_SETTINGS.max_line:g} rad the branch "
            "solve tracks (branch='any' solves for a nearby configuration instead)",
            0.0,
            math.nan,
            np.asarray(result.start),
            start,
        )
    if path == BranchPath.STOPPED:
        stop = result.track
        links = None
        if stop.reason == EngineStop.INTERFERENCE:
            c = stop.clearance
            links = clearance_of(loop, c.distance, (c.link1, c.link2)).names
        if result.tracked:
            detail = describe_stop(loop, stop)
        elif stop.reason == EngineStop.SINGULARITY:
            detail = f"J_p is (nearly) singular at {start} (sigma_min / sigma_max {stop.value:.3g})"
        elif stop.reason == EngineStop.JOINT_LIMIT:
            low, high = loop.limits[stop.joint]
            detail = (
                f"joint {loop.labels[stop.joint]}={stop.joint_value:.6g} is outside "
                f"[{low:g}, {high:g}] at {start}"
            )
        else:
            assert links is not None
            detail = f"links {links[0]} and {links[1]} touch at {start}"
        raise BranchError(
            _REASONS[stop.reason],
            detail,
            result.fraction,
            stop.sigma,
            np.asarray(stop.last_configuration),
            start,
            links,
        )
    answer = _result(loop, actuation, engine, result.solve, MAX_ITERATIONS, True)
    if path == BranchPath.CONTINUATION:
        answer = dataclasses.replace(answer, method="continuation")
    return answer


def solve_closure(
    loop: LoopModel,
    actuation: Actuation,
    active_angles: ArrayLike,
    q_guess: ArrayLike | None = None,
    branch: str = "guess",
    check_interference: bool = False,
) -> NDArray[np.float64]:
    """The closed configuration (n angles), or (k, n) of them for (k, n - 6) active angles.

    Args:
        loop: The loop model.
        actuation: The actuation.
        active_angles: Angles of the active joints, ascending loop order
            [rad], or a (k, n - 6) array of them.
        q_guess: A full loop-order configuration: the start of the branch
            (``"guess"``) or of the iteration (``"any"``); default home.
        branch: ``"guess"`` (default): the configuration on the branch through
            q_guess (home when omitted), the one tracking the straight line of
            active angles from the start's reaches; see :func:`solve_branch`
            for the test that lets Newton answer alone and what is raised.
            ``"any"``: the nearest solution Newton finds, as :func:`solve`
            (from q_guess, or from home's prediction and then home).
        check_interference: With ``branch="guess"``, track the line with the
            interference check (see :func:`solve_branch`).

    A batch is solved row by row in one engine call: with ``branch="guess"``
    each row on the branch through q_guess (home when omitted) along its own
    line from the start, with ``branch="any"`` each row from home. If any row
    has no answer (no closed configuration on the branch, or one with a
    singular J_p or outside the limits), ``ClosureError`` says how many and
    which first, and carries the (k, n) array in ``.configuration`` with NaN
    rows for those.
    """
    engine = engine_for(loop, actuation)
    if (
        branch == "guess"
        and q_guess is None
        and check_interference is False
        and is_float_vector(active_angles, len(actuation.active))
    ):
        # The common case, straight to the engine (which refuses non-finite input).
        try:
            closed = engine.close_on_branch(active_angles)
        except ValueError:
            closed = None
        if isinstance(closed, np.ndarray):
            return closed
        if closed is not None:
            return _branch_answer(loop, actuation, engine, closed, "home").q
    if branch not in BRANCHES:
        raise InputError("branch", branch, "'guess' (the branch through q_guess) or 'any'")
    if branch == "any":
        return _solve_any(loop, actuation, engine, active_angles, q_guess)
    check_interference = check_flag("check_interference", check_interference)
    actives = check_active_values(
        active_angles,
        actuation.name,
        len(actuation.active),
        "active_angles",
        "angles",
        "rad",
        batch=True,
    )
    if actives.ndim == 1:
        return solve_branch(loop, actuation, actives, q_guess, check_interference).q
    guess = None if q_guess is None else check_configuration(q_guess, loop.labels, "q_guess")
    start = "home" if guess is None else "the guess"
    batch = engine.solve_branch_batch(actives, guess, check_interference)
    Q = batch.configurations
    failed = batch.ok == 0
    if failed.any():
        first = batch.first_failure
        try:
            _branch_answer(loop, actuation, engine, batch.failure, start)
            why = "no answer"  # pragma: no cover - a failed row always raises
        except ClosureError as exc:
            why = exc.reason
        raise ClosureError(
            f"{int(failed.sum())} of {len(Q)} rows have no closed configuration on the branch "
            f"of {start} with a regular J_p within the limits (the first is row {first}: {why})",
            0,
            math.nan,
            math.nan,
            configuration=Q,
        )
    return Q


def _solve_any(
    loop: LoopModel,
    actuation: Actuation,
    engine: Engine,
    active_angles: ArrayLike,
    q_guess: ArrayLike | None,
) -> NDArray[np.float64]:
    """``solve_closure(..., branch="any")``: Newton from q_guess, or from home for a batch."""
    if q_guess is None and is_float_vector(active_angles, len(actuation.active)):
        # The common case, straight to the engine (which refuses non-finite input).
        try:
            closed = engine.close(active_angles)
        except ValueError:
            closed = None
        if closed is not None:
            return closed
    actives = check_active_values(
        active_angles,
        actuation.name,
        len(actuation.active),
        "active_angles",
        "angles",
        "rad",
        batch=q_guess is None,
    )
    if actives.ndim == 1:
        guess = None if q_guess is None else check_configuration(q_guess, loop.labels, "q_guess")
        result = engine.solve(actives, guess, MAX_ITERATIONS)
        return _result(loop, actuation, engine, result, MAX_ITERATIONS, True).q
    batch = engine.solve_batch(actives, MAX_ITERATIONS)
    Q = batch.configurations
    failed = batch.status != int(SolveStatus.CONVERGED)
    if loop.limited:
        outside = ((Q < loop.limits[:, 0]) | (Q > loop.limits[:, 1])).any(axis=1)
        Q[outside] = np.nan
        failed |= outside
    if failed.any():
        first = int(np.flatnonzero(failed)[0])
        raise ClosureError(
            f"{int(failed.sum())} of {len(Q)} rows have no closed configuration from home with "
            f"a regular J_p within the limits (the first is row {first})",
            0,
            math.nan,
            math.nan,
            configuration=Q,
        )
    return Q


def wrap_angles(q: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped to [-pi, pi)."""
    return np.asarray(np.mod(np.asarray(q, dtype=float) + np.pi, 2.0 * np.pi) - np.pi)


def describe_stop(loop: LoopModel, result: TrackResult) -> str:
    """The cause of a tracker's stop, in words."""
    return _cause(loop, result.cause, result.value, result)


def _cause(loop: LoopModel, cause: object, value: float, result: TrackResult) -> str:
    if cause == StopCause.SIGMA:
        text = f"sigma_min / sigma_max of J_p would fall to {value:.3g}"
        if result.inner != StopCause.NONE:
            inner = _cause(loop, result.inner, result.inner_value, result)
            text = f"sigma_min / sigma_max of J_p is {value:.3g} and {inner}"
        return text
    if cause == StopCause.DETERMINANT:
        return f"det J_p changes sign within the step (sigma_min {value:.3g})"
    if cause == StopCause.CLEARANCE:
        c = result.clearance
        names = (loop.knot.link_name(c.link1), loop.knot.link_name(c.link2))
        return f"links {names[0]} and {names[1]} would touch (capsule distance {c.distance:.3g})"
    if cause == StopCause.CORRECTOR:
        return f"the corrector did not converge (closure error {value:.3g})"
    if cause == StopCause.LIMIT:
        i = result.joint
        low, high = loop.limits[i]
        return (
            f"joint {loop.labels[i]} would leave [{low:g}, {high:g}] (at {result.joint_value:.6g})"
        )
    if cause == StopCause.JOINT_STEP:
        return f"a joint would turn {value:.3g} rad in one step"
    if cause == StopCause.BRANCH:
        return f"the corrector moved {value:.3g} rad away from the prediction"
    return f"stopped ({cause})"


def _check_path(actuation: Actuation, active_path: ArrayLike) -> NDArray[np.float64]:
    count = len(actuation.active)
    path = as_real_array(active_path)
    if path.ndim != 2 or path.shape[1] != count or len(path) < 1 or not np.isfinite(path).all():
        raise InputError(
            "active_path",
            getattr(path, "shape", active_path),
            f"a (T, {count}) array of finite active angles ({actuation.name}) [rad], T >= 1",
        )
    return np.ascontiguousarray(path)


def track(
    loop: LoopModel,
    actuation: Actuation,
    active_path: ArrayLike,
    q_start: ArrayLike | None = None,
    check_interference: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> NDArray[np.float64]:
    """Follow the branch through q_start along a path of active angles.

    The engine's tracker (see :mod:`lkm_pin.engine`): predictor from the
    velocity analysis (Eq. 10 with the LU factors of J_p), corrector by chord
    iterations and, if those stall, the damped Newton solve; a step is halved
    when its corrector fails, moves too far from the prediction, turns any
    joint more than ``max_joint_step``, or could close the link clearance.

    Args:
        loop: The loop model.
        actuation: The actuation.
        active_path: (T, n - 6) active angles, ascending loop order [rad].
        q_start: A closed configuration whose active angles equal the path's
            first row (default home, which needs a first row of zeros).
        check_interference: Stop before two non-adjacent stick capsules touch;
            joint limits are always honoured.
        progress: Called as progress(done, total) after each path row.

    Returns:
        (T, n) configurations in loop order, the first being q_start.

    Raises:
        TrackingError: Before the passive Jacobian would become singular,
            before two links would touch, before a joint would leave its
            limits, or if the corrector fails even on the smallest step; its
            ``reason`` is a :class:`~lkm_pin.errors.StopReason`, and it
            carries the step index, the smallest singular value, the
            configurations tracked so far, the furthest configuration reached
            and, for an interference, the two links.
        Interrupted: On Ctrl-C, seen between chunks of :data:`TRACK_CHUNK`
            rows (a few ms each), with the rows tracked so far as ``.partial``.
    """
    path = _check_path(actuation, active_path)
    check_interference = check_flag("check_interference", check_interference)
    check_callback("progress", progress)
    q0 = check_configuration(q_start, loop.labels, "q_start").copy()
    if not float(np.abs(q0[actuation.active_columns] - path[0]).max()) <= 1e-12:
        raise InputError(
            "q_start",
            q_start,
            f"a closed configuration whose active angles equal the path's "
            f"first row {path[0].tolist()}",
        )
    engine = engine_for(loop, actuation)
    error = engine.closure_norm(q0)
    if not error <= CLOSURE_TOLERANCE:
        raise InputError("q_start", q_start, f"a closed configuration (closure error {error:.3g})")
    violations = limit_violations(loop, q0)
    if violations:
        raise InputError(
            "q_start",
            q_start,
            "a configuration within the joint limits, not " + ", ".join(violations),
        )
    tracker = new_tracker(engine, q0, check_interference)
    start = tracker.start_clearance  # infinite without interference checks
    if start.distance <= 0.0:
        near = clearance_of(loop, start.distance, (start.link1, start.link2))
        raise InputError(
            "q_start",
            q_start,
            f"an interference-free configuration (links {near.names[0]} and {near.names[1]} touch)",
        )
    if tracker.start_sigma < DEFAULT_SETTINGS.track_singular_tolerance:
        raise TrackingError(
            StopReason.SINGULARITY,
            "J_p is (nearly) singular at q_start",
            0,
            tracker.start_sigma,
            np.empty((0, loop.n)),
            q0,
        )
    out = np.empty((len(path), loop.n))
    out[0] = q0
    chunk = PROGRESS_CHUNK if progress is not None else TRACK_CHUNK
    first = 1
    try:
        while first < len(path):
            last = min(len(path), first + chunk)
            result = tracker.run(path, first, last)
            first = _take(loop, result, out, first, last, len(path), progress)
    except KeyboardInterrupt:  # between chunks: the rows before `first` are done
        raise Interrupted("path rows", first, len(path), out[:first].copy()) from None
    return out


def _take(
    loop: LoopModel,
    result: TrackResult,
    out: NDArray[np.float64],
    first: int,
    last: int,
    rows: int,
    progress: Callable[[int, int], None] | None,
) -> int:
    """Store a chunk's rows; raise its stop, if any; return the next row to track."""
    out[first : first + result.rows] = result.configurations
    if progress is not None:
        for t in range(first, first + result.rows):
            progress(t, rows - 1)
    if result.stopped:
        stop = first + result.rows
        links = None
        if result.reason == EngineStop.INTERFERENCE:
            c = result.clearance
            links = clearance_of(loop, c.distance, (c.link1, c.link2)).names
        raise TrackingError(
            _REASONS[result.reason],
            describe_stop(loop, result),
            stop,
            result.sigma,
            out[:stop].copy(),
            np.asarray(result.last_configuration),
            links,
        )
    return last


#: Amplitudes [rad] of the demonstration loop, per active joint in ascending order.
DEMO_AMPLITUDES = (0.15, -0.075, 0.12, 0.045, -0.15, 0.09)


def demo_path(actuation: Actuation, rows: int = 200) -> NDArray[np.float64]:
    """A closed loop of active motion from home and back: a(s) = A sin(2 pi s), s in [0, 1].

    For six active joints A is :data:`DEMO_AMPLITUDES`; otherwise its pattern is
    repeated. On the paper's trefoil the whole loop is tracked without meeting
    a singularity (tested).
    """
    rows = check_count("rows", rows, 2, "at least 2 path rows")
    amplitudes = np.resize(np.array(DEMO_AMPLITUDES), len(actuation.active))
    s = np.linspace(0.0, 1.0, rows)
    return np.asarray(np.sin(2.0 * np.pi * s)[:, None] * amplitudes[None, :])


def line_path(
    actuation: Actuation, target: ArrayLike, rows: int = 200, start: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Active angles on the straight line from start (default home) to target, rows rows."""
    rows = check_count("rows", rows, 2, "at least 2 path rows")
    goal = check_active_angles(actuation, target)
    origin = np.zeros_like(goal) if start is None else check_active_angles(actuation, start)
    s = np.linspace(0.0, 1.0, rows)[:, None]
    return np.asarray(origin + s * (goal - origin))
