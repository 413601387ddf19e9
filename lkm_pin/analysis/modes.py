r"""Assembly modes: every closed configuration for given active angles, and which is which.

With the active angles fixed, the six passive joints form a 6R chain whose
end pose the actives fix; its inverse kinematics has at most 16 complex
solutions, and the real ones are the assembly modes. :func:`assembly_modes`
finds them all by an elimination, not a search (the engine's
``assembly_modes``, see ``lkm_pin/engine/include/lkm/modes.hpp``):

1. Each passive joint gets a frame from its home screw, and the active
   joints between consecutive passive joints become fixed motions, so the
   loop reads :math:`R_z(t_1) C_1 \cdots R_z(t_6) C_6 = I`.
2. Raghavan and Roth's 14 equations (the line of joint 6's axis, its
   moments and products, seen from both ends of the chain) are linear in
   products of :math:`(\cos, \sin, 1)` of :math:`t_3, t_4, t_5` on one side and
   of :math:`t_1, t_2` on the other; projecting out the 8 products of
   :math:`t_1, t_2` leaves 6 equations, and half-angle tangents (shifted by a
   fixed offset) make them :math:`M(x_3)\,u = 0` with M a 12 x 12 quadratic
   matrix polynomial and u the monomials :math:`x_4^i x_5^j`.
3. Every closed configuration is an eigenvalue :math:`x_3` of the 24 x 24
   companion pencil of M. Of its 24 eigenvalues, 8 sit at :math:`\pm i` for any
   chain (the factor :math:`(1 + x_3^2)^4` of det M) and the other 16 are the
   chain's complex solutions, reported as :attr:`ModeSet.complex_count`.
4. Each real eigenvalue gives :math:`t_4, t_5` from its kernel vector,
   :math:`t_1, t_2` by least squares and :math:`t_6` from the loop; Newton then
   polishes it to the closure tolerance (:math:`\lVert e \rVert \le 10^{-10}`).

**The guarantee.** When every check passes (:attr:`ModeSet.complete`): the
projection has full rank, the pencil is regular (no positive-dimensional
set of solutions), no eigenvalue is infinite, exactly eight sit at
:math:`\pm i`, every real eigenvalue has a one-dimensional kernel and
polishes to a closed configuration within 1e-3 rad of its estimate, and
J_p is regular at every mode (sigma above :data:`SINGULAR_MODE`). Then
every real closed configuration with these actives is one of the modes
returned: each is a root of det M, and each real root was polished. A
failed check is retried with another first joint of the chain and other
offsets (up to 12 eliminations); if all fail, the result says which check
failed (:attr:`ModeSet.problem`) and holds the modes of the first attempt
(possibly none), without the guarantee. This holds for any loop with six
passive joints (any knot, any admissible actuation); the chains for which
the checks cannot pass are degenerate ones: a passive chain that can move
with the actives fixed (J_p singular everywhere), or eigenvalues that stay
infinite or at a double root for every choice.

A mode's eigenvalue counts as real when the imaginary part of its angle
:math:`t_3` is below 1e-6 rad; two real modes about to meet (a double root)
may be reported as one (:attr:`ModeSet.merged` counts the candidates that
polished onto a mode already found).

:func:`path_modes` labels the modes along a tracked path by continuity and
reports where the path passes close to where two modes meet (a fold of the
passive chain, where J_p is singular).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..engine import engine_for
from ..errors import InputError
from ..inputs import as_real_array, check_positive
from ..model import CLOSURE_TOLERANCE, Actuation, LoopModel
from .closure import check_active_angles, limit_violations, wrap_angles
from .interference import Clearance, clearance_of

#: Two modes are one when they differ by at most this in every angle [rad].
MODE_DISTINCTION = 1e-6

#: A mode whose sigma_min / sigma_max of J_p is at most this is singular: the
#: set is then not called complete (the mode may lie on a curve of solutions).
SINGULAR_MODE = 1e-8

#: How :func:`assembly_modes` finds the modes.
METHOD = "Raghavan-Roth elimination to a 24 x 24 generalized eigenvalue problem"


@dataclass(frozen=True)
class Mode:
    """One assembly mode: a closed configuration for the actives of its :class:`ModeSet`.

    Attributes:
        q: All joint angles in loop order [rad]; passive angles in [-pi, pi)
            (or moved by 2 pi into a joint's limits where that fits), active
            angles as asked for.
        error_norm: Norm of the 6D closure error at q (after the Newton polish).
        sigma: sigma_min / sigma_max of the paper's length-normalised J_p at q
            (0 where two modes meet).
        clearance: The closest pair of non-adjacent links at q.
        violations: Joints outside their limits ("D=1.2 not in [-0.5, 1]").
    """

    q: NDArray[np.float64]
    error_norm: float
    sigma: float
    clearance: Clearance
    violations: tuple[str, ...]

    @property
    def within_limits(self) -> bool:
        """Whether every joint is within its limits."""
        return not self.violations


@dataclass(frozen=True)
class ModeSet:
    """Every real closed configuration for one set of active angles.

    Iterating gives the :class:`Mode` objects, nearest home first.

    Attributes:
        active: The active angles [rad].
        modes: The real modes, by distance from home.
        complex_count: Complex solutions of the passive chain's inverse
            kinematics, real ones included (16 for a general 6R chain).
        complete: Whether every check of the elimination passed, so that
            ``modes`` are all the real closed configurations there are.
        problem: The check that failed, if one did (then ``complete`` is False).
        merged: Real eigenvalues that polished onto a mode already found (a
            double root: two modes meeting).
        attempts: Eliminations tried (another first joint and offsets after a
            failed check).
    """

    active: NDArray[np.float64]
    modes: tuple[Mode, ...]
    complex_count: int
    complete: bool
    problem: str | None
    merged: int
    attempts: int

    def __len__(self) -> int:
        return len(self.modes)

    def __iter__(self) -> Iterator[Mode]:
        return iter(self.modes)

    def __getitem__(self, index: int) -> Mode:
        return self.modes[index]

    @property
    def real_count(self) -> int:
        """How many real modes there are."""
        return len(self.modes)

    @property
    def configurations(self) -> NDArray[np.float64]:
        """(k, n) configurations of the modes, loop order."""
        if not self.modes:
            return np.empty((0, len(self.active) + 6))
        return np.array([m.q for m in self.modes])

    def within_limits(self) -> tuple[Mode, ...]:
        """The modes within the joint limits."""
        return tuple(m for m in self.modes if m.within_limits)

    def index_of(self, q: ArrayLike, tolerance: float = 1e-6) -> int | None:
        """The index of the mode equal to q (every angle within tolerance, wrapped), or None."""
        q = np.asarray(q, dtype=float)
        for k, mode in enumerate(self.modes):
            if float(np.abs(wrap_angles(mode.q - q)).max()) <= tolerance:
                return k
        return None


def _into_limits(q: NDArray[np.float64], limits: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each angle moved by a multiple of 2 pi into its limits where one fits (same pose)."""
    out = q.copy()
    low, high = limits[:, 0], limits[:, 1]
    for i in np.flatnonzero((q < low) | (q > high)):
        shifted = q[i] + 2.0 * np.pi * np.ceil((low[i] - q[i]) / (2.0 * np.pi))
        if shifted <= high[i]:
            out[i] = shifted
    return out


def assembly_modes(loop: LoopModel, actuation: Actuation, active_angles: ArrayLike) -> ModeSet:
    """Every real closed configuration for these active angles (see the module).

    Args:
        loop: The loop model.
        actuation: The actuation (six passive joints, as every admissible one has).
        active_angles: Angles of the active joints, ascending loop order [rad].

    Returns:
        The modes, nearest home first, with the count of complex solutions and
        whether the enumeration is certified complete.
    """
    actives = check_active_angles(actuation, active_angles)
    result = engine_for(loop, actuation).assembly_modes(actives)
    Q = np.asarray(result.configurations)
    if loop.limited:
        Q = np.array([_into_limits(q, loop.limits) for q in Q]).reshape(Q.shape)
    modes = [
        Mode(
            Q[k],
            float(result.error_norm[k]),
            float(result.sigma[k]),
            clearance_of(loop, result.clearance[k], (int(result.link1[k]), int(result.link2[k]))),
            tuple(limit_violations(loop, Q[k])) if loop.limited else (),
        )
        for k in range(len(Q))
    ]
    modes.sort(key=lambda m: float(np.linalg.norm(m.q)))
    complete, problem = bool(result.complete), result.problem or None
    singular = [k for k, m in enumerate(modes, start=1) if not m.sigma > SINGULAR_MODE]
    if complete and singular:
        # Not isolated, or a double root: the count of modes means nothing there.
        complete = False
        problem = (
            f"J_p is singular at mode {singular[0]} (sigma {modes[singular[0] - 1].sigma:.2g}): "
            "a positive-dimensional set of solutions, or two modes meeting"
        )
    return ModeSet(
        actives,
        tuple(modes),
        int(result.complex_count),
        complete,
        problem,
        int(result.merged),
        int(result.attempts),
    )


@dataclass(frozen=True)
class PathModes:
    """The assembly modes along a path of closed configurations.

    Labels are stable along the path: the modes at the first row are
    numbered 1, 2, ... nearest home first, and from row to row each mode
    keeps the label of the mode it continues (matched by nearest distance,
    closest pairs first); a mode born on the way (two appear together where
    two modes meet) takes the next unused number.

    Attributes:
        labels: Per row, the label of the mode the path is on.
        counts: Per row, how many real modes there are.
        nearest: Per row, the largest joint-angle difference [rad] between
            the path's configuration and the nearest other real mode (inf
            when there is none).
        nearest_labels: Per row, that mode's label ("" when none).
        sigma: Per row, sigma_min / sigma_max of the normalised J_p on the path.
        meetings: Rows where the path passes close to where two modes meet:
            the local minima of ``nearest`` below ``near``.
        complete: Whether every row's enumeration was certified complete.
        mode_sets: The :class:`ModeSet` of each row.
        mode_labels: Per row, the labels of that row's modes (in their order).
    """

    labels: tuple[int, ...]
    counts: NDArray[np.int_]
    nearest: NDArray[np.float64]
    nearest_labels: tuple[int, ...]
    sigma: NDArray[np.float64]
    meetings: tuple[int, ...]
    complete: bool
    mode_sets: tuple[ModeSet, ...]
    mode_labels: tuple[tuple[int, ...], ...]


def _distance(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    return float(np.abs(wrap_angles(a - b)).max())


def path_modes(
    loop: LoopModel, actuation: Actuation, configurations: ArrayLike, near: float = 0.25
) -> PathModes:
    """Label the modes along a path of closed configurations (see :class:`PathModes`).

    Args:
        loop: The loop model.
        actuation: The actuation.
        configurations: (T, n) closed configurations in loop order, for
            example from :func:`lkm_pin.analysis.closure.track`.
        near: A path passes close to where two modes meet at a row where the
            nearest other mode is within this [rad] (and nearer than at the
            rows beside it).

    Raises:
        InputError: If the configurations are not a (T, n) array of finite
            angles, or a row is not closed or not one of its actives' modes.
    """
    Q = as_real_array(configurations)
    if Q.ndim != 2 or Q.shape[1] != loop.n or len(Q) < 1 or not np.isfinite(Q).all():
        raise InputError(
            "configurations",
            getattr(Q, "shape", configurations),
            f"a (T, {loop.n}) array of finite closed configurations [rad], T >= 1",
        )
    check_positive("near", near)
    engine = engine_for(loop, actuation)
    sets: list[ModeSet] = []
    labels: list[int] = []
    row_labels: list[tuple[int, ...]] = []
    nearest = np.full(len(Q), np.inf)
    nearest_labels: list[int] = []
    sigma = np.empty(len(Q))
    previous: list[tuple[int, NDArray[np.float64]]] = []
    next_label = 1
    for t, q in enumerate(Q):
        error = engine.closure_norm(q)
        if not error <= CLOSURE_TOLERANCE:
            raise InputError(
                "configurations", f"row {t}", f"closed configurations (closure error {error:.3g})"
            )
        modes = assembly_modes(loop, actuation, q[actuation.active_columns])
        sets.append(modes)
        current = [m.q for m in modes]
        assigned: list[int | None] = [None] * len(current)
        if not previous:
            for k in range(len(current)):
                assigned[k] = next_label
                next_label += 1
        else:
            pairs = sorted(
                (_distance(p, c), i, k)
                for i, (_, p) in enumerate(previous)
                for k, c in enumerate(current)
            )
            used_prev: set[int] = set()
            for _, i, k in pairs:
                if i in used_prev or assigned[k] is not None:
                    continue
                assigned[k] = previous[i][0]
                used_prev.add(i)
            for k in range(len(current)):
                if assigned[k] is None:
                    assigned[k] = next_label
                    next_label += 1
        here = modes.index_of(q, 1e-6)
        if here is None:
            raise InputError(
                "configurations",
                f"row {t}",
                "configurations that are assembly modes of their actives",
            )
        labels.append(int(assigned[here]))  # type: ignore[arg-type]
        row_labels.append(tuple(int(a) for a in assigned))  # type: ignore[arg-type]
        sigma[t] = modes[here].sigma
        best, best_label = np.inf, 0
        for k, c in enumerate(current):
            if k != here and _distance(c, q) < best:
                best, best_label = _distance(c, q), int(assigned[k])  # type: ignore[arg-type]
        nearest[t] = best
        nearest_labels.append(best_label)
        previous = [(int(assigned[k]), current[k]) for k in range(len(current))]  # type: ignore[arg-type]
    meetings = tuple(
        t
        for t in range(len(Q))
        if nearest[t] < near
        and (t == 0 or nearest[t] <= nearest[t - 1])
        and (t == len(Q) - 1 or nearest[t] < nearest[t + 1])
    )
    return PathModes(
        tuple(labels),
        np.array([len(s) for s in sets]),
        nearest,
        tuple(nearest_labels),
        sigma,
        meetings,
        all(s.complete for s in sets),
        tuple(sets),
        tuple(row_labels),
    )
