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

**Simulation** integrates the loop's n - 6 = 6 degrees of freedom in the
active coordinates, state (q_a, qdot_a), with the classical fourth-order
Runge-Kutta method at a fixed step. Each stage closes the loop with the closure
engine's Newton solve (passives warm-started from the previous stage, to the
engine's tolerance 1e-10), takes the passive rates from S, and gets the
accelerations from Pinocchio's ``constraintDynamics`` (the KKT system of the
equations above, proximal settings 1e-12). Every state is so a closed
configuration with velocities tangent to the loop: the closure drift is the
solver's tolerance at every step and does not accumulate, which a stabilised
constraint (Baumgarte) only bounds, and which removes the constraint's
stiffness from the step-size choice. The torque function is evaluated at each
stage (a continuous-time law). Before each step is accepted it is checked for
a singular J_p (sigma_min / sigma_max of the length-normalised J_p below the
tracker's 1e-4), joint limits and, optionally, interference, which stop the
simulation with :class:`~lkm_pin.errors.SimulationError` holding what was
simulated up to there.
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

from ..engine import DEFAULT_SETTINGS, engine_for
from ..errors import InputError, SimulationError, StopReason
from ..inputs import as_real_array, check_configuration, check_configurations, check_flag
from ..model import Actuation, LoopModel
from ..model.mass import STANDARD_GRAVITY, link_inertias
from .velocity import compute_joint_rates, normalise_lengths

#: Gravity unless given [m/s^2], in the fixed frame.
DEFAULT_GRAVITY = (0.0, 0.0, -STANDARD_GRAVITY)
#: sigma_min / sigma_max of the length-normalised J_p below which a simulation stops.
SINGULAR_SIGMA = DEFAULT_SETTINGS.track_singular_tolerance
#: sigma_min / sigma_max of the chart's J_p below which a step changes chart.
CHART_SWITCH = 0.05
#: Newton iterations allowed per stage of a simulation step (from the previous stage).
STAGE_ITERATIONS = 20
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
    """Each link's mass and the total, from the loop model's Pinocchio inertias.

    The links' masses are read from the model (summing the ghost and the real
    half of the cut link), the centre of mass from Pinocchio's ``centerOfMass``
    at home plus the fixed link's own.
    """
    model = loop.model
    masses = np.zeros(loop.n)
    for frame in model.frames:
        if frame.type != pin.FrameType.BODY or not frame.name.startswith("link_"):
            continue
        k = int(frame.name.split("_")[1])
        masses[k] += model.inertias[frame.parentJoint].mass if frame.parentJoint else 0.0
    fixed = link_inertias(
        loop.knot, loop.layout, loop.end_effector_link, loop.link_radius, loop.mass
    )[loop.fixed_link]
    masses[loop.fixed_link] = fixed.mass
    moving = float(pin.computeTotalMass(model))
    data = model.createData()
    centre = pin.centerOfMass(model, data, pin.neutral(model))
    total = moving + fixed.mass
    com = (moving * centre + fixed.mass * fixed.lever) / total * loop.length_unit
    return MassProperties(
        link_masses=masses,
        total=float(masses.sum()),
        moving=float(masses.sum() - masses[loop.fixed_link]),
        centre_of_mass=com,
        joint_masses=np.array(loop.mass.joint_masses or (0.0,) * loop.n),
        payload=loop.mass.payload,
    )


# ---------------------------------------------------------------------- the SI model


def check_gravity(gravity: ArrayLike | None) -> NDArray[np.float64]:
    """Gravity as 3 finite numbers [m/s^2] (None: 9.81 along -z)."""
    if gravity is None:
        return np.array(DEFAULT_GRAVITY)
    g = as_real_array(gravity)
    if g.shape != (3,) or not np.isfinite(g).all():
        raise InputError("gravity", gravity, "3 finite numbers [m/s^2] in the fixed frame")
    return g.astype(float)


class DynamicsModel:
    """The loop in SI for Pinocchio's dynamics: model, data, the weld as a constraint.

    One per loop model and gravity (:func:`dynamics_model`); it owns one
    Pinocchio data, and a lock serialises the calls that use it.
    """

    def __init__(self, loop: LoopModel, gravity: NDArray[np.float64]) -> None:
        u = loop.length_unit
        model = pin.Model(loop.model)
        for j in range(1, model.njoints):
            placement = model.jointPlacements[j]
            model.jointPlacements[j] = pin.SE3(placement.rotation, placement.translation * u)
        for j in range(model.njoints):
            inertia = model.inertias[j]
            model.inertias[j] = pin.Inertia(
                inertia.mass, inertia.lever * u, inertia.inertia * u * u
            )
        for frame in model.frames:
            frame.placement = pin.SE3(frame.placement.rotation, frame.placement.translation * u)
        model.gravity = pin.Motion(np.concatenate((gravity, np.zeros(3))))
        weld = loop.weld
        self.constraint = pin.RigidConstraintModel(
            pin.ContactType.CONTACT_6D,
            model,
            weld.joint1_id,
            pin.SE3(weld.joint1_placement.rotation, weld.joint1_placement.translation * u),
            weld.joint2_id,
            pin.SE3(weld.joint2_placement.rotation, weld.joint2_placement.translation * u),
            pin.ReferenceFrame.LOCAL,
        )
        self.constraints = pin.StdVec_RigidConstraintModel()
        self.constraints.append(self.constraint)
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        self.constraint_datas.append(self.constraint.createData())
        self.loop = loop
        self.model = model
        self.data = model.createData()
        self.gravity = gravity
        self.settings = pin.ProximalSettings(*PROXIMAL)
        pin.initConstraintDynamics(model, self.data, self.constraints, self.constraint_datas)
        self.lock = threading.Lock()

    def tangent(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        """A loop-order vector of joint rates (or torques) in Pinocchio's velocity order."""
        out = np.zeros(self.model.nv)
        out[self.loop.idx_v] = values
        return out

    def constraint_jacobian(self, q_pin: NDArray[np.float64]) -> NDArray[np.float64]:
        """The weld's 6 x n constraint Jacobian [m, rad], columns in loop order (hold the lock)."""
        pin.computeJointJacobians(self.model, self.data, q_pin)
        cdata = self.constraint_datas[0]
        self.constraint.calc(self.model, self.data, cdata)  # the weld frames at q_pin
        jacobian = pin.getConstraintJacobian(self.model, self.data, self.constraint, cdata)
        return jacobian[:, self.loop.idx_v]

    def weld_rotation(self) -> NDArray[np.float64]:
        """Rotation of the weld frame (on the ghost) in the fixed frame (after the Jacobian)."""
        return np.array(self.constraint_datas[0].oMc1.rotation)

    def accelerations(
        self, q_pin: NDArray[np.float64], v_pin: NDArray[np.float64], tau_pin: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Joint accelerations of the closed loop, loop order (hold the lock)."""
        a = pin.constraintDynamics(
            self.model,
            self.data,
            q_pin,
            v_pin,
            tau_pin,
            self.constraints,
            self.constraint_datas,
            self.settings,
        )
        return a[self.loop.idx_v]

    def energy(self, q_pin: NDArray[np.float64], v_pin: NDArray[np.float64]) -> tuple[float, float]:
        """Kinetic and potential energy [J] (hold the lock); U = 0 for the fixed frame's origin."""
        kinetic = pin.computeKineticEnergy(self.model, self.data, q_pin, v_pin)
        potential = pin.computePotentialEnergy(self.model, self.data, q_pin)
        return float(kinetic), float(potential)


_lock = threading.Lock()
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
            if not any(k[0] == id(loop) for k in _models):
                weakref.finalize(loop, _forget, id(loop))
            found = _models[key] = DynamicsModel(loop, g)
        return found


# ---------------------------------------------------------------------- inverse dynamics


def _closed_and_regular(loop: LoopModel, actuation: Actuation, q: NDArray[np.float64]) -> None:
    """Raise NotClosedError or SingularActiveSetError (with hints) unless q is a regular closure."""
    compute_joint_rates(loop, actuation, np.zeros(len(actuation.active)), q)


def _reduce(
    actuation: Actuation, jacobian: NDArray[np.float64], tau_id: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(tau_a, lambda) from the tree's inverse dynamics (see the module docstring)."""
    Ja = jacobian[:, actuation.active_columns]
    Jp = jacobian[:, actuation.passive_columns]
    lam = np.asarray(np.linalg.solve(Jp.T, tau_id[actuation.passive_columns]), dtype=float)
    return tau_id[actuation.active_columns] - Ja.T @ lam, lam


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
    _closed_and_regular(loop, actuation, angles)
    dyn = dynamics_model(loop, gravity)
    q_pin = loop.to_pinocchio(angles)
    with dyn.lock:
        g = pin.computeGeneralizedGravity(dyn.model, dyn.data, q_pin)[loop.idx_v]
        jacobian = dyn.constraint_jacobian(q_pin)
    tau, _ = _reduce(actuation, jacobian, g)
    return tau


@dataclass(frozen=True)
class InverseDynamics:
    """Active torques and the weld's wrench along a path, one row per configuration.

    Attributes:
        configurations: (m, n) closed configurations [rad].
        rates: (m, n) joint rates [rad/s].
        accelerations: (m, n) joint accelerations [rad/s^2].
        torques: (m, n - 6) active joint torques [N m], active order.
        force: (m, 3) force the weld transmits to the ghost side [N], fixed frame.
        moment: (m, 3) its moment about the weld point (the cut joint) [N m], fixed frame.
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
        if isinstance(dt, bool) or not (isinstance(dt, (int, float)) and 0 < dt < math.inf):
            raise InputError("dt", dt, "a positive finite time step [s]")
        V, A = _derivatives(Q, float(dt))
    else:
        if rates is None or accelerations is None:
            raise InputError("dt", dt, "a time step [s], or both rates and accelerations")
        V = np.atleast_2d(check_configurations(rates, loop.labels, "rates"))
        A = np.atleast_2d(check_configurations(accelerations, loop.labels, "accelerations"))
        if V.shape != Q.shape or A.shape != Q.shape:
            raise InputError(
                "rates, accelerations", (V.shape, A.shape), f"arrays of the shape of q, {Q.shape}"
            )
    dyn = dynamics_model(loop, gravity)
    m = len(Q)
    torques = np.empty((m, len(actuation.active)))
    force = np.empty((m, 3))
    moment = np.empty((m, 3))
    for t in range(m):
        _closed_and_regular(loop, actuation, Q[t])
        q_pin = loop.to_pinocchio(Q[t])
        with dyn.lock:
            tau_id = pin.rnea(dyn.model, dyn.data, q_pin, dyn.tangent(V[t]), dyn.tangent(A[t]))
            jacobian = dyn.constraint_jacobian(q_pin)
            rotation = dyn.weld_rotation()
        torques[t], lam = _reduce(actuation, jacobian, tau_id[loop.idx_v])
        force[t], moment[t] = rotation @ lam[:3], rotation @ lam[3:]
    return InverseDynamics(Q, V, A, torques, force, moment)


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


class _Stop(Exception):
    def __init__(
        self,
        reason: StopReason,
        detail: str,
        sigma: float = math.nan,
        links: tuple[str, str] | None = None,
    ) -> None:
        super().__init__(detail)
        self.reason, self.detail, self.sigma, self.links = reason, detail, sigma, links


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


class _Integrator:
    """The closed loop's state and its RK4 step in independent joint coordinates.

    The coordinates are a chart: n - 6 joints whose complement J_p is regular.
    A step starts in the actuation's active joints and keeps its chart while
    sigma_min / sigma_max of that J_p stays above :data:`CHART_SWITCH`;
    otherwise the step is taken in the chart :func:`independent_joints` picks.
    The motion does not depend on the chart (each stage is a closed
    configuration with rates tangent to the loop), only the integration error
    does, and it grows as the chart's J_p nears singularity.
    """

    def __init__(
        self,
        loop: LoopModel,
        actuation: Actuation,
        dyn: DynamicsModel,
        torque: Callable[[float, NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]],
    ) -> None:
        self.loop, self.actuation, self.dyn, self.torque = loop, actuation, dyn, torque
        self.engine = engine_for(loop, actuation)
        self.columns = actuation.active_columns
        self.switches = 0

    def chart(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        """Keep the chart, or switch to a better one, for a step from closed q."""
        sigma = float(self.engine.joint_rates(q, v[self.columns]).sigma)
        if sigma > CHART_SWITCH:
            return
        jacobian = self.engine.loop_jacobian(q).jacobian
        chart = Actuation(
            self.loop.labels, independent_joints(jacobian, self.loop.scale, len(self.columns))
        )
        engine = engine_for(self.loop, chart)
        best = float(engine.joint_rates(q, v[chart.active_columns]).sigma)
        if not best > SINGULAR_SIGMA:
            raise _Stop(
                StopReason.SINGULARITY,
                f"the loop Jacobian loses rank: the best-conditioned J_p has sigma_min / "
                f"sigma_max {best:.3g} (below {SINGULAR_SIGMA:g})",
                best,
            )
        if best > sigma:
            self.engine, self.columns = engine, chart.active_columns
            self.switches += 1

    def close(self, x: NDArray[np.float64], guess: NDArray[np.float64]) -> NDArray[np.float64]:
        result = self.engine.solve(x, guess, STAGE_ITERATIONS)
        if not result.converged:
            raise _Stop(
                StopReason.NO_CONVERGENCE,
                "the closure solve did not converge within a step (normalised error "
                f"{result.normalised_error:.3g})",
                float(result.sigma_bound),
            )
        return result.angles

    def rates(self, q: NDArray[np.float64], vx: NDArray[np.float64]) -> NDArray[np.float64]:
        result = self.engine.joint_rates(q, vx)
        if not (result.ok and result.sigma > SINGULAR_SIGMA):
            raise _Stop(
                StopReason.SINGULARITY,
                f"sigma_min / sigma_max of J_p would fall to {result.sigma:.3g} (below "
                f"{SINGULAR_SIGMA:g})",
                float(result.sigma),
            )
        return result.values

    def acceleration(
        self, t: float, q: NDArray[np.float64], v: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """All joint accelerations at closed q with tangent rates v, under the torque law."""
        full = np.zeros(self.loop.n)
        full[self.actuation.active_columns] = self.torque(t, q, v)
        with self.dyn.lock:
            return self.dyn.accelerations(
                self.loop.to_pinocchio(q), self.dyn.tangent(v), self.dyn.tangent(full)
            )

    def step(
        self, t: float, q: NDArray[np.float64], v: NDArray[np.float64], h: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One classical RK4 step from closed q and tangent v; the new closed q and rates."""
        self.chart(q, v)
        c = self.columns
        x, vx = q[c], v[c]
        a1 = self.acceleration(t, q, v)[c]
        q2 = self.close(x + 0.5 * h * vx, q)
        v2 = vx + 0.5 * h * a1
        a2 = self.acceleration(t + 0.5 * h, q2, self.rates(q2, v2))[c]
        q3 = self.close(x + 0.5 * h * v2, q2)
        v3 = vx + 0.5 * h * a2
        a3 = self.acceleration(t + 0.5 * h, q3, self.rates(q3, v3))[c]
        q4 = self.close(x + h * v3, q3)
        v4 = vx + h * a3
        a4 = self.acceleration(t + h, q4, self.rates(q4, v4))[c]
        q_new = self.close(x + h / 6.0 * (vx + 2.0 * v2 + 2.0 * v3 + v4), q4)
        v_new = self.rates(q_new, vx + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4))
        return q_new, v_new


def _torque_function(
    torque: Torque, count: int, name: str
) -> Callable[[float, NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]:
    what = f"{count} finite active torques [N m] in active order"
    if torque is None:
        zero = np.zeros(count)
        return lambda t, q, v: zero
    if callable(torque):
        law = torque

        def evaluate(
            t: float, q: NDArray[np.float64], v: NDArray[np.float64]
        ) -> NDArray[np.float64]:
            value = as_real_array(law(t, q.copy(), v.copy()))
            if value.shape != (count,) or not np.isfinite(value).all():
                raise InputError("torque(t, q, v)", value, what)
            return value.astype(float)

        return evaluate
    constant = as_real_array(torque)
    if constant.shape != (count,) or not np.isfinite(constant).all():
        raise InputError(name, torque, what + ", or a function of (t, q, v) returning them")
    fixed = constant.astype(float)
    return lambda t, q, v: fixed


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
            or a function of (t, q, v) returning one (q, v loop order).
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
    count = len(actuation.active)
    law = _torque_function(torque, count, "torque")
    dyn = dynamics_model(loop, gravity)
    _closed_and_regular(loop, actuation, angles)
    integrator = _Integrator(loop, actuation, dyn, law)
    if v0 is None:
        v = np.zeros(loop.n)
    else:
        given = as_real_array(v0)
        engine = integrator.engine
        if given.shape == (count,) and np.isfinite(given).all():
            v = engine.joint_rates(angles, given.astype(float)).values
        elif given.shape == (loop.n,) and np.isfinite(given).all():
            v = engine.joint_rates(angles, given[actuation.active_columns].astype(float)).values
            if np.abs(v - given).max() > 1e-9 * max(1.0, float(np.abs(given).max())):
                raise InputError(
                    "v0", v0, "joint rates tangent to the loop (J v0 = 0), or the active rates only"
                )
        else:
            raise InputError(
                "v0", v0, f"{count} active rates or {loop.n} joint rates [rad/s], finite"
            )
    steps = max(1, round(duration / h))
    times = np.asarray(np.arange(steps + 1) * h, dtype=float)
    Q = np.empty((steps + 1, loop.n))
    V = np.empty((steps + 1, loop.n))
    T = np.empty((steps + 1, count))
    kinetic = np.empty(steps + 1)
    potential = np.empty(steps + 1)
    closure = np.empty(steps + 1)
    limits = loop.limits if loop.limited else None

    def record(i: int, q: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        Q[i], V[i] = q, v
        T[i] = law(float(times[i]), q, v)
        q_pin = loop.to_pinocchio(q)
        with dyn.lock:
            kinetic[i], potential[i] = dyn.energy(q_pin, dyn.tangent(v))
        closure[i] = float(integrator.engine.closure_norm(q))

    def partial(rows: int) -> Simulation:
        return Simulation(
            times[:rows],
            Q[:rows],
            V[:rows],
            T[:rows],
            kinetic[:rows],
            potential[:rows],
            closure[:rows],
            h,
            integrator.switches,
        )

    q = angles.copy()
    record(0, q, v)
    for i in range(steps):
        try:
            q_new, v_new = integrator.step(float(times[i]), q, v, h)
            if limits is not None:
                outside = np.flatnonzero((q_new < limits[:, 0]) | (q_new > limits[:, 1]))
                if len(outside):
                    raise _Stop(
                        StopReason.JOINT_LIMIT,
                        "joint "
                        + ", ".join(loop.labels[j] for j in outside)
                        + " would pass its limit",
                    )
            if interference:
                clearance = integrator.engine.clearance(q_new)
                if not clearance.distance > 0.0:
                    names = (
                        loop.knot.link_name(clearance.link1),
                        loop.knot.link_name(clearance.link2),
                    )
                    raise _Stop(
                        StopReason.INTERFERENCE,
                        f"links {names[0]} and {names[1]} would touch",
                        links=names,
                    )
        except _Stop as stop:
            raise SimulationError(
                stop.reason, stop.detail, float(times[i]), stop.sigma, partial(i + 1), stop.links
            ) from None
        record(i + 1, q_new, v_new)
        q, v = q_new, v_new
        if progress is not None:
            progress(i + 1, steps)
    return partial(steps + 1)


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
