"""First-order (velocity) analysis of a knot manipulator, the paper's Section 3.

The loop closure in screw coordinates (Eq. 3, 6) reads

.. math::

    J \\dot\\theta = \\sum_{i=0}^{n-1} \\dot\\theta_i \\, \\$_i = 0, \\qquad
    \\$_i = (s_i; \\; r_i \\times s_i),

with s_i the unit axis and r_i a point of joint i in the fixed frame at A
(columns in loop order A, B, C, ...). :func:`compute_loop_jacobian` takes J from
Pinocchio's constraint Jacobian of the closure weld. Splitting the columns into
active and passive joints (Eq. 9), :math:`J_a \\dot\\theta_a + J_p \\dot\\theta_p = 0`,
so for an invertible 6 x 6 J_p (Eq. 10)

.. math:: \\dot\\theta_p = -J_p^{-1} J_a \\dot\\theta_a .

The end-effector twist relative to the fixed link (Eq. 15) is the sum of the
joint screws along either path between the two links; it is taken from
Pinocchio's frame Jacobian of the end-effector link in the WORLD frame.

Rank and singularity decisions use J with its linear rows divided by the
longest stick, so that they do not depend on the unit of length.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..engine import DEFAULT_SETTINGS, VelocityStatus, engine_for
from ..errors import InputError, NotClosedError, SingularActiveSetError
from ..inputs import (
    LOOP_CONSTRAINTS,
    as_real_array,
    check_active_values,
    check_configuration,
    check_configurations,
    check_count,
    format_joint_set,
    is_float_vector,
    nearest_joints,
)
from ..model import CLOSURE_TOLERANCE, Actuation, LoopModel
from ..screws import Twist

#: Smallest singular value of a length-normalised J_p (or J), relative to the
#: largest, counted as non-zero (the engine's ``singular_tolerance``).
SINGULAR_TOLERANCE = DEFAULT_SETTINGS.singular_tolerance

#: How many admissible active sets a singular-set error lists.
ADMISSIBLE_HINT_COUNT = 5

#: Largest number of candidate active sets :func:`admissible_active_sets` enumerates.
MAX_ACTIVE_SET_CANDIDATES = 200_000


class Mobility(NamedTuple):
    """Degrees of freedom of the closed chain.

    Attributes:
        grubler: Grubler-Kutzbach count 6 (N - 1 - j) + sum f_i = n - 6 (Eq. 1).
        instantaneous: n - rank J at the configuration, the dimension of the
            space of joint rates that keep the loop closed.
    """

    grubler: int
    instantaneous: int


def normalise_lengths(jacobian: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    """J with its linear rows (3..5) divided by a length: unit-free rank decisions."""
    scaled = np.array(jacobian, dtype=float)
    scaled[..., 3:6, :] /= length
    return scaled


def _closed(norm: float) -> None:
    if not norm <= CLOSURE_TOLERANCE:
        raise NotClosedError(norm, CLOSURE_TOLERANCE)


def compute_closure_error(
    loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """6D closure error log6(c1Mc2) in the weld frame, ordered (angular; linear).

    Zero exactly when the ghost of the cut link coincides with the real link.
    """
    e = engine_for(loop, actuation).closure_error(check_configuration(q, loop.labels))
    return np.concatenate((e[3:], e[:3]))


def compute_closure_error_norm(
    loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None
) -> float:
    """|angular error| + |linear error| / (longest stick): unit-free."""
    return float(engine_for(loop, actuation).closure_norm(check_configuration(q, loop.labels)))


def compute_loop_jacobian(
    loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None, check_closed: bool = True
) -> NDArray[np.float64]:
    """The 6 x n loop Jacobian J of Eq. 7 at q (loop order; default home).

    Pinocchio's constraint Jacobian J_c of the weld gives the velocity of the
    real cut link relative to its ghost, in the weld frame c1 and in (v; w)
    order. The paper's columns are the screws of the ghost relative to the
    real link in the fixed frame, so

    .. math:: J = P \\, (-{}^oX_{c_1}) \\, J_c \\, \\Pi,

    with :math:`{}^oX_{c_1}` the action matrix of the weld frame's placement,
    P the swap (v; w) -> (w; v) and :math:`\\Pi` the map from Pinocchio's
    velocity order to loop order. At a closed q, column i is (s_i; r_i x s_i)
    and the result does not depend on the cut.

    Args:
        loop: The loop model.
        actuation: The actuation (it selects the engine; J does not depend on it).
        q: Configuration in loop order (default home) [rad].
        check_closed: Raise :class:`NotClosedError` if q does not close the
            loop. With False, an open q gives the Jacobian of the cut tree's
            ghost-minus-real twist, which depends on the cut.
    """
    result = engine_for(loop, actuation).loop_jacobian(check_configuration(q, loop.labels))
    if check_closed:
        _closed(result.closure_norm)
    return result.jacobian


def compute_closure_error_jacobian(
    loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Exact derivative of :func:`compute_closure_error` with respect to q.

    With :math:`e = \\log_6({}^{c_1}M_{c_2})` and J_c the constraint Jacobian,

    .. math::

        \\frac{\\partial e}{\\partial q} = J_{\\log_6}\\big(({}^{c_1}M_{c_2})^{-1}\\big) \\, J_c,

    returned with rows (angular; linear) and columns in loop order. At a
    closed configuration the log Jacobian is the identity.
    """
    D = engine_for(loop, actuation).closure_error_jacobian(check_configuration(q, loop.labels))
    return np.concatenate((D[3:], D[:3]))


def _singular(loop: LoopModel, actuation: Actuation, q: NDArray[np.float64], sigma: float) -> None:
    J = compute_loop_jacobian(loop, actuation, q)
    admissible = admissible_sets_of_jacobian(loop, J, limit=ADMISSIBLE_HINT_COUNT)
    raise SingularActiveSetError(actuation.name, float(sigma), admissible)


#: Home, for the engine's fast path when no configuration is given.
_HOME: dict[int, NDArray[np.float64]] = {}


def _home(n: int) -> NDArray[np.float64]:
    home = _HOME.get(n)
    if home is None:
        home = _HOME[n] = np.zeros(n)
        home.setflags(write=False)
    return home


def _velocity(
    loop: LoopModel,
    actuation: Actuation,
    active_rates: ArrayLike,
    q: ArrayLike | None,
    twist: bool,
) -> NDArray[np.float64]:
    """Joint rates (or end-effector twists) from the engine, with every check it reports.

    Arrays of the right type go straight to the engine, which checks sizes and
    finiteness and returns a :class:`~lkm_pin.engine.VelocityStatus` per
    configuration; anything else, and any status but OK, is checked here and
    raised with the package's errors.
    """
    engine = engine_for(loop, actuation)
    single = engine.end_effector_twist if twist else engine.joint_rates
    count = len(actuation.active)
    if is_float_vector(active_rates, count):
        angles = _home(loop.n) if q is None else q
        if is_float_vector(angles, loop.n):
            try:
                result = single(angles, active_rates)
            except ValueError:  # not finite: the checks below say so
                result = None
            if result is not None and result.ok:
                return result.values
    rates = check_active_values(
        active_rates, actuation.name, count, "active_rates", "rates", "rad/s", batch=True
    )
    if rates.ndim == 2:
        Q = _batch_configurations(loop, q, len(rates))
        batch = (engine.end_effector_twist_batch if twist else engine.joint_rates_batch)(Q, rates)
        statuses = batch.status
        for t in np.flatnonzero(statuses):
            _raise(
                loop,
                actuation,
                Q[t],
                VelocityStatus.values[int(statuses[t])],
                float(batch.sigma[t]),
                float(batch.closure_norm[t]),
                active_rates,
            )
        return batch.values
    angles = check_configuration(q, loop.labels)
    result = single(angles, rates)
    if not result.ok:
        _raise(
            loop, actuation, angles, result.status, result.sigma, result.closure_norm, active_rates
        )
    return result.values


def _raise(
    loop: LoopModel,
    actuation: Actuation,
    q: NDArray[np.float64],
    status: VelocityStatus,
    sigma: float,
    norm: float,
    given: ArrayLike,
) -> None:
    if status == VelocityStatus.NOT_CLOSED:
        raise NotClosedError(norm, CLOSURE_TOLERANCE)
    if status == VelocityStatus.SINGULAR:
        _singular(loop, actuation, q, sigma)
    raise InputError("active_rates", given, "rates small enough that the passive rates stay finite")


def _batch_configurations(loop: LoopModel, q: ArrayLike | None, k: int) -> NDArray[np.float64]:
    if q is None:
        return np.zeros((k, loop.n))
    Q = check_configurations(q, loop.labels)
    if len(Q) != k:
        raise InputError("q", Q.shape, f"a ({k}, {loop.n}) array, one configuration per row")
    return Q


def compute_joint_rates(
    loop: LoopModel, actuation: Actuation, active_rates: ArrayLike, q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """All n joint rates in loop order, active ones as given, passive ones by Eq. 10 [rad/s].

    .. math:: \\dot\\theta_p = -J_p^{-1} J_a \\dot\\theta_a .

    Batches: (k, n - 6) active rates with (k, n) configurations (or None for
    home) give (k, n) rates, in one engine call.

    Raises:
        NotClosedError: If q does not close the loop.
        SingularActiveSetError: If J_p is singular at q.
    """
    return _velocity(loop, actuation, active_rates, q, twist=False)


def compute_passive_rates(
    loop: LoopModel, actuation: Actuation, active_rates: ArrayLike, q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Passive joint rates -J_p^{-1} J_a theta_a (Eq. 10), ascending loop order [rad/s]."""
    rates = _velocity(loop, actuation, active_rates, q, twist=False)
    columns = actuation.passive_columns
    return rates[columns] if rates.ndim == 1 else rates[:, columns]


def compute_end_effector_twist(
    loop: LoopModel, actuation: Actuation, active_rates: ArrayLike, q: ArrayLike | None = None
) -> Twist:
    """Twist of the end-effector link relative to the fixed link (Eq. 15).

    .. math:: {}^0\\$^{e} = J_e \\dot\\theta,

    with J_e Pinocchio's WORLD-frame Jacobian of the end-effector link and the
    joint rates of :func:`compute_joint_rates`. For many configurations at
    once, :func:`compute_end_effector_twists`.
    """
    out = _velocity(loop, actuation, active_rates, q, twist=True)
    if out.ndim != 1:
        count = len(actuation.active)
        raise InputError(
            "active_rates",
            getattr(active_rates, "shape", active_rates),
            f"{count} finite rates for the active joints {actuation.name} in loop order "
            "[rad/s] (for a batch, end_effector_twists)",
        )
    return Twist.own(out, loop.scale)  # a fresh array from the engine


def compute_end_effector_twists(
    loop: LoopModel, actuation: Actuation, active_rates: ArrayLike, q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """(k, 6) end-effector twists (w; v_O) for (k, n - 6) rates at (k, n) configurations."""
    count = len(actuation.active)
    rates = as_real_array(active_rates)
    if rates.ndim != 2:
        raise InputError(
            "active_rates",
            getattr(rates, "shape", active_rates),
            f"a (k, {count}) array of finite rates for the active joints {actuation.name} [rad/s]",
        )
    return _velocity(loop, actuation, active_rates, q, twist=True)


def count_nonzero_singular_values(sigma: ArrayLike) -> NDArray[np.intp]:
    """The package's rank rule: how many singular values exceed SINGULAR_TOLERANCE x the largest.

    ``sigma`` holds singular values in descending order along its last axis
    (as ``np.linalg.svd`` returns them); one count per row of a stack. A
    matrix of zeros has rank 0.
    """
    s = np.asarray(sigma, dtype=float)
    return np.sum((s > SINGULAR_TOLERANCE * s[..., :1]) & (s > 0.0), axis=-1)


def is_regular(sigma: ArrayLike) -> NDArray[np.bool_]:
    """Whether descending singular values (last axis) have full rank under the rank rule."""
    s = np.asarray(sigma, dtype=float)
    return np.asarray(count_nonzero_singular_values(s) == s.shape[-1])


def _rank(scaled: NDArray[np.float64]) -> int:
    """Rank of a length-normalised Jacobian under the rank rule."""
    return int(count_nonzero_singular_values(np.linalg.svd(scaled, compute_uv=False)))


def _regular(blocks: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which of a (k, 6, 6) stack of normalised J_p are invertible under the rank rule."""
    return is_regular(np.linalg.svd(blocks, compute_uv=False))


def compute_mobility(loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None) -> Mobility:
    """Grubler-Kutzbach and instantaneous mobility at a closed q (default home).

    For N = j = n links and revolute joints (f_i = 1), Eq. 1 gives
    6 (N - 1 - j) + j = n - 6. The instantaneous mobility n - rank J can
    exceed it where the loop Jacobian loses rank.
    """
    jacobian = compute_loop_jacobian(loop, actuation, q)
    rank = _rank(normalise_lengths(jacobian, loop.scale))
    n = loop.n
    return Mobility(grubler=6 * (n - 1 - n) + n, instantaneous=n - rank)


def admissible_sets_of_jacobian(
    loop: LoopModel, jacobian: NDArray[np.float64], limit: int | None = None
) -> list[str]:
    """Active sets (n - 6 joints) whose 6 x 6 J_p is invertible for this loop Jacobian."""
    n = loop.n
    if limit is not None:
        limit = check_count("limit", limit, 1, "None or a positive integer")
    count = math.comb(n, LOOP_CONSTRAINTS)
    if count > MAX_ACTIVE_SET_CANDIDATES and limit is None:
        raise InputError(
            "robot",
            f"a knot of {n} joints",
            f"a knot with at most {MAX_ACTIVE_SET_CANDIDATES} candidate active sets "
            f"(n = {n} has C({n}, 6) = {count}); pass limit= to stop after the first few",
        )
    scaled = normalise_lengths(jacobian, loop.scale)
    found: list[str] = []
    batch: list[tuple[int, ...]] = []

    def flush() -> None:
        blocks = scaled[:, np.array(batch)].transpose(1, 0, 2)
        for passive, regular in zip(batch, _regular(blocks), strict=True):
            if regular and (limit is None or len(found) < limit):
                found.append(format_joint_set(loop.labels, set(range(n)) - set(passive)))
        batch.clear()

    # Enumerate active sets in lexicographic order (passive sets in reverse).
    for active in itertools.combinations(range(n), n - LOOP_CONSTRAINTS):
        batch.append(tuple(i for i in range(n) if i not in active))
        if len(batch) == 4096:
            flush()
            if limit is not None and len(found) >= limit:
                return found
    if batch:
        flush()
    return found


def admissible_active_sets(
    loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None, limit: int | None = None
) -> list[str]:
    """Every active set of n - 6 joints whose J_p is invertible at the closed q.

    For the trefoil that is 924 candidates (12 choose 6); each is returned as a
    string of labels such as "ABCJKL", in lexicographic order.
    """
    return admissible_sets_of_jacobian(loop, compute_loop_jacobian(loop, actuation, q), limit)


#: Sets drawn by :func:`count_admissible_active_sets` when there are too many to enumerate.
COUNT_SAMPLES = 20_000
#: Admissible sets a count shows as examples.
COUNT_EXAMPLES = 8


@dataclass(frozen=True)
class AdmissibleCount:
    """How many of the C(n, 6) candidate active sets are admissible (J_p invertible).

    Attributes:
        candidates: C(n, 6), the sets of n - 6 active joints.
        count: The number admissible: exact, or the estimate rounded.
        exact: Whether ``count`` is exact.
        low: Lower end of the 95 % interval of an estimate (``count`` when exact).
        high: Upper end of that interval (``count`` when exact).
        drawn: Sets drawn for an estimate (0 when exact).
        method: How the count was obtained, in words.
        examples: Some admissible sets (the first in lexicographic order when
            exact; drawn ones, sorted, for an estimate).
    """

    candidates: int
    count: int
    exact: bool
    low: int
    high: int
    drawn: int
    method: str
    examples: tuple[str, ...]

    def __str__(self) -> str:
        if self.exact:
            head = f"{self.count} of the {self.candidates} candidates"
        else:
            head = (
                f"about {self.count} of the {self.candidates} candidates, "
                f"95 % interval {self.low}..{self.high}"
            )
        shown: list[str] = []
        for example in self.examples:  # as many as fit on a readable line
            if shown and sum(len(x) + 2 for x in (*shown, example)) > EXAMPLES_WIDTH:
                break
            shown.append(example)
        tail = (", e.g. " + ", ".join(shown)) if shown else ""
        return f"{head} ({self.method}){tail}"


#: Characters of examples an AdmissibleCount prints at most (at least one is printed).
EXAMPLES_WIDTH = 100


def count_admissible_active_sets(
    loop: LoopModel,
    actuation: Actuation,
    q: ArrayLike | None = None,
    samples: int = COUNT_SAMPLES,
    seed: int = 0,
) -> AdmissibleCount:
    """Count the admissible active sets at a closed q, for any size of knot.

    * If the loop Jacobian has rank < 6 at q, no six of its columns are
      independent: the count is 0, exactly, without looking at any set.
    * If C(n, 6) <= :data:`MAX_ACTIVE_SET_CANDIDATES`, every candidate is
      tested (:func:`admissible_active_sets`): exact.
    * Otherwise ``samples`` passive sets are drawn uniformly (seeded) and
      tested the same way; the count is the admissible fraction times C(n, 6),
      with a 95 % Wilson score interval. Enumerating is what is too slow then:
      C(48, 6) = 12271512 sets at about 18 us each is nearly 4 minutes.
    """
    samples = check_count("samples", samples, 1, "a positive number of sets to draw")
    seed = check_count("seed", seed, 0, "a whole number >= 0")
    jacobian = compute_loop_jacobian(loop, actuation, q)
    n = loop.n
    candidates = math.comb(n, LOOP_CONSTRAINTS)
    scaled = normalise_lengths(jacobian, loop.scale)
    rank = _rank(scaled)
    if rank < LOOP_CONSTRAINTS:
        method = f"exact: the loop Jacobian has rank {rank} < 6 here, so no J_p is invertible"
        return AdmissibleCount(candidates, 0, True, 0, 0, 0, method, ())
    if candidates <= MAX_ACTIVE_SET_CANDIDATES:
        sets = admissible_sets_of_jacobian(loop, jacobian)
        method = "exact: every candidate tested"
        examples = tuple(sets[:COUNT_EXAMPLES])
        return AdmissibleCount(
            candidates, len(sets), True, len(sets), len(sets), 0, method, examples
        )
    rng = np.random.default_rng(seed)
    passive = np.sort(rng.random((samples, n)).argsort(axis=1)[:, :LOOP_CONSTRAINTS], axis=1)
    blocks = scaled[:, passive].transpose(1, 0, 2)  # (samples, 6, 6)
    admissible = _regular(blocks)
    hits = int(admissible.sum())
    p, z = hits / samples, 1.959963984540054
    centre = (p + z * z / (2 * samples)) / (1 + z * z / samples)
    half = z * math.sqrt(p * (1 - p) / samples + z * z / (4 * samples * samples))
    half /= 1 + z * z / samples
    found = sorted(
        {
            format_joint_set(loop.labels, set(range(n)) - set(row.tolist()))
            for row in passive[admissible][: 4 * COUNT_EXAMPLES]
        }
    )
    method = (
        f"estimated from {samples} sets drawn uniformly (seed {seed}): enumerating more "
        f"than {MAX_ACTIVE_SET_CANDIDATES} candidates is too slow"
    )
    return AdmissibleCount(
        candidates,
        round(p * candidates),
        False,
        math.floor(max(0.0, centre - half) * candidates),
        math.ceil(min(1.0, centre + half) * candidates),
        samples,
        method,
        tuple(found[:COUNT_EXAMPLES]),
    )


def default_active_set(loop: LoopModel) -> tuple[int, ...]:
    """The default actuation: the joints nearest the fixed link, if admissible at home.

    Otherwise the first admissible set in lexicographic label order.
    """
    nearest = nearest_joints(loop.n, loop.fixed_link)
    jacobian = compute_loop_jacobian(loop, Actuation(loop.labels, nearest), None)
    passive = [i for i in range(loop.n) if i not in nearest]
    if _regular(normalise_lengths(jacobian[:, passive], loop.scale)[None]).all():
        return nearest
    if _rank(normalise_lengths(jacobian, loop.scale)) < LOOP_CONSTRAINTS:
        return nearest  # rank J < 6 at home: no choice of actives has an invertible J_p
    first = admissible_sets_of_jacobian(loop, jacobian, limit=1)
    if not first:
        return nearest
    labels = first[0].split() if " " in first[0] else list(first[0])
    return tuple(sorted(loop.labels.index(x) for x in labels))
