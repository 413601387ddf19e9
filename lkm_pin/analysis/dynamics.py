r"""Dynamics of the closed loop: holding torques, inverse dynamics and simulation, in SI.

**Model.** The loop's Pinocchio tree (:class:`~lkm_pin.model.LoopModel`, knot
units) scaled to metres by its ``length_unit`` (joint placements and frames
times u; inertias: mass unchanged, lever times u, rotational inertia times
u^2), with gravity g (default 9.81 m/s^2 along -z of the fixed frame), and the
weld as a 6D ``pin.RigidConstraintModel`` between the ghost of the cut link and
the real one (:mod:`lkm_pin.model.mass` splits that link's inertia between them).

**Equations.** With q the n joint angles of the tree, M(q) its mass matrix,
b(q, v) the bias forces (Coriolis, centrifugal, gravity), J_c the weld's 6 x n
constraint Jacobian (Pinocchio's, in the weld frame) and lambda the wrench the
weld transmits,

.. math::

    M \ddot q + b = \tau + J_c^T \lambda, \qquad J_c \dot q = 0 .

The left side is Pinocchio's RNEA, :math:`\tau_{ID} = \mathrm{rnea}(q, \dot q, \ddot q)`.
Split the columns into active and passive joints, :math:`J_c = [J_a \; J_p]`.
Passive joints carry no torque, :math:`\tau_p = 0`, so the passive rows give the
weld wrench and the active rows the torques:

.. math::

    J_p^T \lambda = \tau_{ID,p} \;\Rightarrow\; \lambda = J_p^{-T} \tau_{ID,p}, \qquad
    \tau_a = \tau_{ID,a} - J_a^T \lambda = S^T \tau_{ID},
    \qquad S = \begin{bmatrix} I \\ -J_p^{-1} J_a \end{bmatrix},

S being the map from active rates to all joint rates (Eq. 10 of the velocity
analysis): :math:`\tau_a \cdot \dot q_a = \tau_{ID} \cdot \dot q`, the virtual
work of the tree's forces along the loop's motions. At rest,
:math:`\tau_{ID} = g(q)` (``computeGeneralizedGravity``) and the holding torques
are :math:`S^T g = \partial U / \partial q_a`, U the potential energy along the
closed configurations. J_p must be invertible (the active set regular at q).

**Simulation** integrates the equations above for all n joints, (q, qdot),
with the classical fourth-order Runge-Kutta method at a fixed step, in the
compiled engine (``include/lkm/dynamics.hpp``): the accelerations are Pinocchio's
``constraintDynamics`` (the KKT system of the equations, with
:math:`J_c \ddot q = -\dot J_c \dot q`, proximal settings 1e-12) under the
active torques. A torque law is sampled once per step, at the closed state
that starts it, and held over the step, as a digital controller at 1 / dt
would be: it only ever sees closed configurations, it is called exactly once
per row, and the work it does over a step is exactly tau . (change of the
active angles). The
equations are an ODE off the closed set as well, and keep :math:`J_c \dot q`
constant, so a step's end leaves the closed set by the integration error
only, O(h^5); it is projected back: the passive joints of a chart (below) are
closed by the closure engine's Newton solve from the step's own angles (one
iteration, to the engine's tolerance 1e-10) and all rates are recomputed from
the chart's independent ones (Eq. 10). Every state recorded is so a closed
configuration with rates tangent to the loop: the closure error is the
solver's tolerance at every step and does not accumulate, which a stabilised
constraint (Baumgarte) would only bound, and the constraint adds no stiffness
to the choice of step.

The chart is a choice of n - 6 independent joints whose complement J_p is
regular: it starts as the actuation's active set, and when sigma_min /
sigma_max of the chart's length-normalised J_p falls below :data:`CHART_SWITCH`
the projection switches to the chart :func:`independent_joints` picks at that
state. The motion does not depend on the chart; the
actuation's own singularities are where its actuators lose control, not where
the free loop stops moving, so they do not stop a simulation. It stops, with
:class:`~lkm_pin.errors.SimulationError` holding what was simulated, before a
singularity of the loop itself (no chart with sigma above the tracker's 1e-4),
a Newton solve that fails, a joint limit and, unless told otherwise, an
interference (two non-adjacent capsules touching).
"""

from __future__ import annotations

import math
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ..engine import DEFAULT_SETTINGS, Dynamics, InverseRows, SimChunk, SimStatus, engine_for
from ..errors import InputError, SimulationError, StopReason
from ..inputs import (
    as_real_array,
    check_callback,
    check_configuration,
    check_configurations,
    check_flag,
)
from ..model import Actuation, LoopModel
from ..model.mass import STANDARD_GRAVITY, link_inertias
from ..model.mass import check_gravity as mass_check_gravity
from ..model.units import scale_model, scale_placement
from .velocity import compute_joint_rates, normalise_lengths

#: Gravity unless given [m/s^2], in the fixed frame.
DEFAULT_GRAVITY = (0.0, 0.0, -STANDARD_GRAVITY)
#: sigma_min / sigma_max of the length-normalised J_p below which a simulation stops.
SINGULAR_SIGMA = DEFAULT_SETTINGS.track_singular_tolerance
#: sigma_min / sigma_max of the chart's J_p below which a step changes chart.
CHART_SWITCH = 0.05
#: The most steps one simulation takes.
MAX_STEPS = 1e9
#: Steps per call of the engine (progress is reported and Ctrl-C seen between calls).
CHUNK_STEPS = 250
#: Newton iterations allowed for a step's projection.
PROJECTION_ITERATIONS = 20
#: Pinocchio's proximal settings for constraintDynamics: accuracy, mu, iterations.
PROXIMAL = (1e-12, 1e-10, 50)

Torque = ArrayLike | Callable[[float, NDArray[np.float64], NDArray[np.float64]], ArrayLike] | None


# ---------------------------------------------------------------------- mass properties


@dataclass(frozen=True)
class MassProperties:
    """What the manipulator weighs (SI).

    Attributes:
        link_masses: Each whole link's mass, link order [kg] (sticks, joint masses
            carried, the payload on the end-effector link; the cut link counted once).
        total: Their sum [kg].
        moving: The mass of the links other than the fixed one [kg].
        centre_of_mass: Of all links at home, fixed frame [m].
        joint_masses: The point masses at the joints, loop order [kg].
        payload: The payload [kg].
    """

    link_masses: NDArray[np.float64]
    total: float
    moving: float
    centre_of_mass: NDArray[np.float64]
    joint_masses: NDArray[np.float64]
    payload: float


def mass_properties(loop: LoopModel) -> MassProperties:
    """Each link's mass and the total, from the mass model's link inertias.

    The links are whole (the cut link once, not its ghost and real halves),
    their inertias those the URDF's inertials are checked against.
    """
    links = link_inertias(
        loop.knot, loop.layout, loop.end_effector_link, loop.link_radius, loop.mass
    )
    masses = np.array([inertia.mass for inertia in links])
    total = float(masses.sum())
    centre = sum(inertia.mass * inertia.lever for inertia in links) / total
    return MassProperties(
        link_masses=masses,
        total=total,
        moving=total - float(masses[loop.fixed_link]),
        centre_of_mass=np.asarray(centre) * loop.length_unit,
        joint_masses=np.array(loop.mass.joint_masses or (0.0,) * loop.n),
        payload=loop.mass.payload,
    )


# ---------------------------------------------------------------------- the SI model


def check_gravity(gravity: ArrayLike | None) -> NDArray[np.float64]:
    """Gravity as 3 finite numbers [m/s^2] in the fixed frame (None: 9.81 along -z)."""
    return np.array(DEFAULT_GRAVITY) if gravity is None else mass_check_gravity(gravity)


class DynamicsModel:
    """The loop in SI for the engine's dynamics: the scaled model and the weld constraint.

    One per loop model and gravity (:func:`dynamics_model`). ``compiled`` is the
    engine's :class:`~lkm_pin.engine.Dynamics` (its own Pinocchio data, behind
    a mutex); ``model`` and a data of its own give the energy of a start state.
    """

    def __init__(self, loop: LoopModel, gravity: NDArray[np.float64]) -> None:
        u = loop.length_unit
        model = scale_model(loop.model, u)
        model.gravity = pin.Motion(np.concatenate((gravity, np.zeros(3))))
        weld = loop.weld
        self.constraint = pin.RigidConstraintModel(
            pin.ContactType.CONTACT_6D,
            model,
            weld.joint1_id,
            scale_placement(weld.joint1_placement, u),
            weld.joint2_id,
            scale_placement(weld.joint2_placement, u),
            pin.ReferenceFrame.LOCAL,
        )
        self.loop = loop
        self.model = model
        self.gravity = gravity
        self.compiled = Dynamics(model, self.constraint, *PROXIMAL)
        self._data = model.createData()
        self._lock = threading.Lock()

    def energy(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> tuple[float, float]:
        """Kinetic and potential energy [J] of loop-order q, v (U = 0 at the fixed frame)."""
        q_pin = self.loop.to_pinocchio(q)
        v_pin = np.zeros(self.model.nv)
        v_pin[self.loop.idx_v] = v
        with self._lock:
            kinetic = pin.computeKineticEnergy(self.model, self._data, q_pin, v_pin)
            potential = pin.computePotentialEnergy(self.model, self._data, q_pin)
        return float(kinetic), float(potential)


_lock = threading.Lock()
#: Dynamics models kept per loop model (the most recently built gravities); each is
#: a scaled copy of the model and the engine's data (about 0.5 MB for the trefoil).
GRAVITIES_PER_LOOP = 4
_models: dict[tuple[int, tuple[float, float, float]], DynamicsModel] = {}


def _forget(key: int) -> None:
    for entry in [k for k in list(_models) if k[0] == key]:
        _models.pop(entry, None)


def dynamics_model(loop: LoopModel, gravity: ArrayLike | None = None) -> DynamicsModel:
    """The cached SI dynamics model of a loop model and gravity."""
    g = check_gravity(gravity)
    key = (id(loop), (float(g[0]), float(g[1]), float(g[2])))
    found = _models.get(key)
    if found is not None:
        return found
    with _lock:
        found = _models.get(key)
        if found is None:
            same = [k for k in _models if k[0] == id(loop)]
            if not same:
                weakref.finalize(loop, _forget, id(loop))
            for old in same[: max(0, len(same) - GRAVITIES_PER_LOOP + 1)]:
                _models.pop(old, None)  # the least recently built
            found = _models[key] = DynamicsModel(loop, g)
        return found


# ---------------------------------------------------------------------- inverse dynamics


def _not_tangent(
    loop: LoopModel, actuation: Actuation, Q: NDArray[np.float64], V: NDArray[np.float64]
) -> int | None:
    """The first row whose rates are not those Eq. 10 gives from their active ones, or None.

    Within 1e-9 of the row's largest rate (at least 1 rad/s); a first such row
    where J_p is singular or q not closed is left to the checks that name those.
    """
    tangent = engine_for(loop, actuation).joint_rates_batch(
        Q, np.ascontiguousarray(V[:, actuation.active_columns], dtype=float)
    )
    off = np.abs(np.reshape(tangent.values, Q.shape) - V).max(axis=1)
    bad = np.flatnonzero(~(off <= 1e-9 * np.maximum(1.0, np.abs(V).max(axis=1))))
    return int(bad[0]) if len(bad) and not np.reshape(tangent.status, -1)[bad[0]] else None


def _closed_and_regular(loop: LoopModel, actuation: Actuation, q: NDArray[np.float64]) -> None:
    """Raise NotClosedError or SingularActiveSetError (with hints) unless q is a regular closure."""
    compute_joint_rates(loop, actuation, np.zeros(len(actuation.active)), q)


def _rows(
    loop: LoopModel,
    actuation: Actuation,
    dyn: DynamicsModel,
    Q: NDArray[np.float64],
    V: NDArray[np.float64],
    A: NDArray[np.float64],
) -> InverseRows:
    """The engine's inverse-dynamics rows; the package's error for the first bad row."""
    rows = engine_for(loop, actuation).inverse_rows(dyn.compiled, Q, V, A)
    bad = np.flatnonzero(rows.status)
    if len(bad):
        _closed_and_regular(loop, actuation, Q[bad[0]])  # raises NotClosed or Singular
        raise InputError("q", Q[bad[0]], "configurations at which the rates stay finite")
    return rows


def gravity_torques(
    loop: LoopModel,
    actuation: Actuation,
    q: ArrayLike | None = None,
    gravity: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """The active joint torques that hold a closed configuration still [N m], active order.

    :math:`\\tau_a = S^T g(q)` with g Pinocchio's generalized gravity of the SI
    tree (see the module docstring); positive along each joint's home axis.

    Raises:
        NotClosedError: If q does not close the loop.
        SingularActiveSetError: If J_p is singular at q.
    """
    angles = check_configuration(q, loop.labels)
    dyn = dynamics_model(loop, gravity)
    zero = np.zeros((1, loop.n))
    rows = _rows(loop, actuation, dyn, angles[None], zero, zero)
    return np.asarray(rows.torques, dtype=float).reshape(-1)


@dataclass(frozen=True)
class InverseDynamics:
    """Active torques and the weld's wrench along a path, one row per configuration.

    Attributes:
        configurations: (m, n) closed configurations [rad].
        rates: (m, n) joint rates [rad/s].
        accelerations: (m, n) joint accelerations [rad/s^2].
        torques: (m, n - 6) active joint torques [N m], active order.
        force: (m, 3) force the weld applies to the ghost side [N], fixed frame.
        moment: (m, 3) its moment about the weld point (the cut joint) [N m], fixed frame
            (the real side receives the opposite wrench).
    """

    configurations: NDArray[np.float64]
    rates: NDArray[np.float64]
    accelerations: NDArray[np.float64]
    torques: NDArray[np.float64]
    force: NDArray[np.float64]
    moment: NDArray[np.float64]


def _derivatives(
    Q: NDArray[np.float64], dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rates and accelerations of rows dt apart: second-order central differences."""
    if len(Q) < 3:
        raise InputError("q", Q.shape, "at least 3 rows to differentiate with dt")
    V = np.gradient(Q, dt, axis=0, edge_order=2)
    A = np.gradient(V, dt, axis=0, edge_order=2)
    return V, A


def inverse_dynamics(
    loop: LoopModel,
    actuation: Actuation,
    q: ArrayLike,
    dt: float | None = None,
    *,
    rates: ArrayLike | None = None,
    accelerations: ArrayLike | None = None,
    gravity: ArrayLike | None = None,
) -> InverseDynamics:
    """Active torques and weld wrench along a path of closed configurations.

    Give either ``dt`` (rows dt seconds apart: rates and accelerations by
    second-order central differences, one-sided at the ends, errors O(dt^2)) or
    ``rates`` and ``accelerations`` (m, n), loop order, consistent with the loop.

    Raises:
        NotClosedError: If a row does not close the loop.
        SingularActiveSetError: If J_p is singular at a row.
        InputError: For shapes or a dt that is not a positive finite number.
    """
    Q = np.atleast_2d(check_configurations(q, loop.labels))
    if dt is not None:
        if rates is not None or accelerations is not None:
            raise InputError("dt", dt, "dt, or rates and accelerations, not both")
        V, A = _derivatives(Q, _positive_time("dt", dt))
    else:
        if rates is None or accelerations is None:
            raise InputError("dt", dt, "a time step [s], or both rates and accelerations")
        V = np.atleast_2d(check_configurations(rates, loop.labels, "rates"))
        A = np.atleast_2d(check_configurations(accelerations, loop.labels, "accelerations"))
        if V.shape != Q.shape or A.shape != Q.shape:
            raise InputError(
                "rates, accelerations", (V.shape, A.shape), f"arrays of the shape of q, {Q.shape}"
            )
        bad = _not_tangent(loop, actuation, Q, V)
        if bad is not None:
            raise InputError(
                "rates",
                V[bad],
                f"joint rates tangent to the loop at every row (J qdot = 0; row {bad} is not)",
            )
    dyn = dynamics_model(loop, gravity)
    rows = _rows(loop, actuation, dyn, Q, V, A)
    m = len(Q)
    return InverseDynamics(  # eigenpy gives one-row matrices as vectors: shape them
        Q,
        V,
        A,
        np.reshape(rows.torques, (m, -1)),
        np.reshape(rows.force, (m, 3)),
        np.reshape(rows.moment, (m, 3)),
    )


# ---------------------------------------------------------------------- simulation


@dataclass(frozen=True)
class Simulation:
    """A simulated motion of the closed loop, one row per step (the start included).

    Attributes:
        times: (m,) [s].
        configurations: (m, n) closed configurations, loop order [rad].
        velocities: (m, n) joint rates [rad/s].
        torques: (m, n - 6) active torques applied at each row [N m].
        kinetic: (m,) kinetic energy [J].
        potential: (m,) gravitational potential energy [J] (zero at the fixed frame).
        closure: (m,) normalised closure error of each row.
        dt: The step [s].
        chart_switches: How many times the integration coordinates changed.
        method: The integrator, "rk4".
    """

    times: NDArray[np.float64]
    configurations: NDArray[np.float64]
    velocities: NDArray[np.float64]
    torques: NDArray[np.float64]
    kinetic: NDArray[np.float64]
    potential: NDArray[np.float64]
    closure: NDArray[np.float64]
    dt: float
    chart_switches: int = 0
    method: str = field(default="rk4")

    @property
    def energy(self) -> NDArray[np.float64]:
        """Total mechanical energy per row [J]."""
        return self.kinetic + self.potential

    def __len__(self) -> int:
        return len(self.times)


def _positive_time(name: str, value: object) -> float:
    if isinstance(value, bool) or not (
        isinstance(value, (int, float, np.floating, np.integer)) and 0 < float(value) < math.inf
    ):
        raise InputError(name, value, "a positive finite time [s]")
    return float(value)


def independent_joints(jacobian: NDArray[np.float64], scale: float, count: int) -> tuple[int, ...]:
    """The ``count`` joints to integrate in: the complement of a well-conditioned J_p.

    Greedy column pivoting on the length-normalised loop Jacobian (as a pivoted
    QR does): the six columns picked one by one, each the one farthest from the
    span of those before, are the dependent joints.
    """
    rest = normalise_lengths(jacobian, scale)
    dependent: list[int] = []
    for _ in range(jacobian.shape[0]):
        norms = np.linalg.norm(rest, axis=0)
        norms[dependent] = -1.0
        k = int(np.argmax(norms))
        dependent.append(k)
        axis = rest[:, k] / norms[k]
        rest = rest - np.outer(axis, axis @ rest)
    return tuple(sorted(set(range(jacobian.shape[1])) - set(dependent)))[:count]


class _Part:
    """A chunk's rows as arrays of their own shapes (eigenpy gives one row as a vector)."""

    def __init__(self, chunk: SimChunk, n: int, count: int) -> None:
        rows = chunk.rows
        self.Q = np.reshape(chunk.Q, (rows, n))
        self.V = np.reshape(chunk.V, (rows, n))
        self.T = np.reshape(chunk.T, (rows, count))
        self.kinetic = np.reshape(chunk.kinetic, (rows,))
        self.potential = np.reshape(chunk.potential, (rows,))
        self.closure = np.reshape(chunk.closure, (rows,))


_STOPS = {
    SimStatus.SINGULARITY: StopReason.SINGULARITY,
    SimStatus.NO_CONVERGENCE: StopReason.NO_CONVERGENCE,
    SimStatus.JOINT_LIMIT: StopReason.JOINT_LIMIT,
    SimStatus.INTERFERENCE: StopReason.INTERFERENCE,
}


def _stop_words(
    loop: LoopModel, chunk: SimChunk, status: SimStatus
) -> tuple[str, tuple[str, str] | None]:
    """What stopped a chunk, in words, and the links of an interference."""
    if status == SimStatus.SINGULARITY:
        return (
            f"sigma_min / sigma_max of the integration chart's J_p would fall to "
            f"{chunk.sigma:.3g} (below {SINGULAR_SIGMA:g}): the loop Jacobian loses rank",
            None,
        )
    if status == SimStatus.NO_CONVERGENCE:
        return (
            f"the closure solve of a step did not converge (normalised error {chunk.value:.3g})",
            None,
        )
    if status == SimStatus.JOINT_LIMIT:
        j = chunk.joint
        return f"joint {loop.labels[j]} would pass its limits {_bounds(loop, j)}", None
    c = chunk.clearance
    names = (loop.knot.link_name(c.link1), loop.knot.link_name(c.link2))
    return f"links {names[0]} and {names[1]} would touch", names


def _bounds(loop: LoopModel, j: int) -> str:
    low, high = loop.limits[j]
    return f"[{low:g}, {high:g}] rad"


def _torque_law(
    torque: Torque, count: int
) -> tuple[
    NDArray[np.float64],
    Callable[[float, NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]] | None,
]:
    """(constant torques, None) or (zeros, the checked law) from a torque argument."""
    what = f"{count} finite active torques [N m] in active order"
    if torque is None:
        return np.zeros(count), None
    if callable(torque):
        law = torque

        def evaluate(
            t: float, q: NDArray[np.float64], v: NDArray[np.float64]
        ) -> NDArray[np.float64]:
            returned = law(t, q, v)
            value = as_real_array(returned)
            if value.shape != (count,) or not np.isfinite(value).all():
                raise InputError("torque(t, q, v)", returned, what)
            return np.ascontiguousarray(value, dtype=float)

        return np.zeros(count), evaluate
    constant = as_real_array(torque)
    if constant.shape != (count,) or not np.isfinite(constant).all():
        raise InputError("torque", torque, what + ", or a function of (t, q, v) returning them")
    return constant.astype(float), None


def simulate(
    loop: LoopModel,
    actuation: Actuation,
    q0: ArrayLike | None = None,
    v0: ArrayLike | None = None,
    torque: Torque = None,
    duration: float = 1.0,
    dt: float = 1e-3,
    *,
    gravity: ArrayLike | None = None,
    check_interference: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> Simulation:
    """Forward dynamics of the closed loop from a closed configuration (see the module).

    Args:
        loop: The loop model.
        actuation: Which joints the torques drive.
        q0: The closed start, loop order [rad] (default home).
        v0: Start rates: n - 6 active rates (passives follow), or n joint rates
            tangent to the loop [rad/s]; default rest.
        torque: Active torques [N m]: None (unactuated), a constant (n - 6)-vector,
            or a function of (t, q, v) returning one (q, v loop order, a closed
            state), called once per step at its start and held over the step.
        duration: Simulated time [s].
        dt: Integration step [s].
        gravity: [m/s^2] in the fixed frame (default 9.81 along -z).
        check_interference: Stop before two non-adjacent links touch.
        progress: Called as progress(step, steps) after each step.

    Raises:
        SimulationError: At a singular J_p, a joint limit, an interference or a
            failed closure (its ``simulation`` holds the steps before).
        NotClosedError, SingularActiveSetError, InputError: For the start and arguments.
    """
    angles = check_configuration(q0, loop.labels, "q0")
    duration = _positive_time("duration", duration)
    h = _positive_time("dt", dt)
    interference = check_flag("check_interference", check_interference)
    check_callback("progress", progress)
    count = len(actuation.active)
    constant, law = _torque_law(torque, count)
    dyn = dynamics_model(loop, gravity)
    _closed_and_regular(loop, actuation, angles)
    engine = engine_for(loop, actuation)
    if v0 is None:
        v = np.zeros(loop.n)
    else:
        given = as_real_array(v0)
        if given.shape == (count,) and np.isfinite(given).all():
            v = engine.joint_rates(angles, given.astype(float)).values
        elif given.shape == (loop.n,) and np.isfinite(given).all():
            if _not_tangent(loop, actuation, angles[None], given[None]) is not None:
                raise InputError(
                    "v0", v0, "joint rates tangent to the loop (J v0 = 0), or the active rates only"
                )
            v = engine.joint_rates(angles, given[actuation.active_columns].astype(float)).values
        else:
            raise InputError(
                "v0", v0, f"{count} active rates or {loop.n} joint rates [rad/s], finite"
            )
    if h > duration:
        raise InputError("dt", dt, f"a time step no longer than the duration {duration:g} s")
    if not duration / h <= MAX_STEPS:
        raise InputError(
            "duration, dt", (duration, dt), f"at most {MAX_STEPS:.0e} steps of dt in the duration"
        )
    steps = round(duration / h)  # the duration rounded to whole steps
    kinetic, potential = dyn.energy(angles, v)
    start_torque = constant if law is None else law(0.0, angles.copy(), v.copy())
    chunks: list[_Part] = []
    columns = list(actuation.active)
    switch_below = CHART_SWITCH
    switches = done = 0
    q = angles

    def result() -> Simulation:
        rows = [angles[None]] + [c.Q for c in chunks]
        return Simulation(
            times=np.arange(done + 1, dtype=float) * h,
            configurations=np.concatenate(rows),
            velocities=np.concatenate([v0_row] + [c.V for c in chunks]),
            torques=np.concatenate([start_torque[None]] + [c.T for c in chunks]),
            kinetic=np.concatenate([[kinetic]] + [c.kinetic for c in chunks]),
            potential=np.concatenate([[potential]] + [c.potential for c in chunks]),
            closure=np.concatenate(
                [[float(engine_for(loop, actuation).closure_norm(angles))]]
                + [c.closure for c in chunks]
            ),
            dt=h,
            chart_switches=switches,
        )

    v0_row = v[None].copy()
    while done < steps:
        chunk = engine.simulate(
            dyn.compiled,
            q,
            v,
            columns,
            constant if law is None else (chunks[-1].T[-1] if chunks else start_torque),
            law,
            done * h,
            h,
            min(CHUNK_STEPS, steps - done),
            interference,
            switch_below,
            SINGULAR_SIGMA,
            PROJECTION_ITERATIONS,
        )
        if chunk.rows:
            part = _Part(chunk, loop.n, count)
            chunks.append(part)
            done += chunk.rows
            q, v = part.Q[-1], part.V[-1]
            switch_below = CHART_SWITCH
            if progress is not None:
                progress(done, steps)
        if chunk.status == SimStatus.DONE:
            continue
        if chunk.status == SimStatus.CHART:
            jacobian = engine.loop_jacobian(q).jacobian
            chart = Actuation(loop.labels, independent_joints(jacobian, loop.scale, count))
            candidate = engine_for(loop, chart)
            best = float(candidate.joint_rates(q, v[chart.active_columns]).sigma)
            if best > chunk.sigma:
                engine = candidate
                switches += 1
            if max(best, chunk.sigma) > SINGULAR_SIGMA:
                # Keep going in the better chart; below the switch level, switch less eagerly
                # (the engine stops by itself where the chart's sigma reaches SINGULAR_SIGMA).
                switch_below = min(CHART_SWITCH, 0.5 * max(best, chunk.sigma))
                continue
            chunk_status = SimStatus.SINGULARITY
        else:
            chunk_status = chunk.status
        detail, links = _stop_words(loop, chunk, chunk_status)
        raise SimulationError(
            _STOPS.get(chunk_status, StopReason.SINGULARITY),
            detail,
            done * h,
            float(chunk.sigma),
            result(),
            links,
        )
    return result()


__all__ = [
    "DEFAULT_GRAVITY",
    "DynamicsModel",
    "InverseDynamics",
    "MassProperties",
    "Simulation",
    "dynamics_model",
    "gravity_torques",
    "inverse_dynamics",
    "mass_properties",
    "simulate",
]
