"""Dynamics of the closed loop, checked by independent derivations.

The expected values come from outside the code under test: masses and centres
summed by hand from the sticks, a Pinocchio model scaled to metres and a
constraint model built here (not :class:`~lkm_pin.analysis.dynamics.DynamicsModel`),
Pinocchio's constrained forward dynamics, finite differences of the potential
energy over the one-parameter motions, and the virtual work along a path.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import lkm_pin
from lkm_pin.errors import InputError, NotClosedError, SimulationError, StopReason

G = 9.81


@pytest.fixture(scope="module")
def robot():
    return lkm_pin.KnotManipulator(lkm_pin.trefoil())


class Oracle:
    """The loop in SI, built here: the tree scaled to metres, the weld as a 6D constraint."""

    def __init__(self, robot, gravity=(0.0, 0.0, -G)):
        loop = robot.loop
        u = loop.length_unit
        model = pin.Model(loop.model)
        for j in range(1, model.njoints):
            M = model.jointPlacements[j]
            model.jointPlacements[j] = pin.SE3(M.rotation, u * M.translation)
        for j in range(model.njoints):
            inertia = model.inertias[j]
            model.inertias[j] = pin.Inertia(
                inertia.mass, u * inertia.lever, u * u * inertia.inertia
            )
        model.gravity = pin.Motion(np.r_[gravity, 0.0, 0.0, 0.0])
        weld = loop.weld
        self.constraint = pin.RigidConstraintModel(
            pin.ContactType.CONTACT_6D,
            model,
            weld.joint1_id,
            pin.SE3(weld.joint1_placement.rotation, u * weld.joint1_placement.translation),
            weld.joint2_id,
            pin.SE3(weld.joint2_placement.rotation, u * weld.joint2_placement.translation),
            pin.ReferenceFrame.LOCAL,
        )
        self.models = pin.StdVec_RigidConstraintModel()
        self.models.append(self.constraint)
        self.datas = pin.StdVec_RigidConstraintData()
        self.datas.append(self.constraint.createData())
        self.model, self.data, self.loop = model, model.createData(), loop
        pin.initConstraintDynamics(model, self.data, self.models, self.datas)

    def v(self, rates):
        """Loop-order rates in Pinocchio's velocity order."""
        out = np.zeros(self.model.nv)
        out[self.loop.idx_v] = rates
        return out

    def acceleration(self, q, v, tau_loop):
        """Pinocchio's constrained forward dynamics, loop order [rad/s^2]."""
        a = pin.constraintDynamics(
            self.model,
            self.data,
            self.loop.to_pinocchio(q),
            self.v(v),
            self.v(tau_loop),
            self.models,
            self.datas,
            pin.ProximalSettings(1e-14, 1e-12, 100),
        )
        return a[self.loop.idx_v], self.data.lambda_c.copy()

    def energy(self, q, v):
        """Kinetic plus potential energy [J]."""
        q_pin = self.loop.to_pinocchio(q)
        kinetic = pin.computeKineticEnergy(self.model, self.data, q_pin, self.v(v))
        return kinetic + pin.computePotentialEnergy(self.model, self.data, q_pin)

    def potential(self, q):
        """Potential energy [J]."""
        return pin.computePotentialEnergy(self.model, self.data, self.loop.to_pinocchio(q))


@pytest.fixture(scope="module")
def oracle(robot):
    return Oracle(robot)


def closed(robot, seed, count=5, spread=0.3):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        try:
            out.append(robot.solve_closure(rng.uniform(-spread, spread, 6)))
        except lkm_pin.ClosureError:
            continue
    return out


def full_torque(robot, tau_a):
    tau = np.zeros(robot.n)
    tau[list(robot.active_indices)] = tau_a
    return tau


# ---------------------------------------------------------------------- mass model


def test_mass_properties_are_the_sticks_joint_masses_and_payload_summed_by_hand():
    knot = lkm_pin.trefoil()
    masses = np.linspace(0.01, 0.12, 12)
    point = (60.0, -50.0, -50.0)  # on stick FG, the end-effector link
    robot = lkm_pin.KnotManipulator(
        knot,
        length_unit=2e-3,
        density=7800.0,
        joint_masses=masses,
        payload=0.05,
        payload_point=point,
    )
    u, r = 2e-3, robot.link_radius * 2e-3
    sticks = [7800.0 * math.pi * r * r * length * u for length in knot.link_lengths]
    centres = [0.5 * (knot.vertices[k - 1] + knot.vertices[k]) for k in range(12)]
    total = sum(sticks) + masses.sum() + 0.05
    moment = sum(m * c for m, c in zip(sticks, centres, strict=True))
    moment = moment + (masses[:, None] * knot.vertices).sum(axis=0) + 0.05 * np.array(point)
    props = robot.mass_properties()
    assert props.total == pytest.approx(total, rel=1e-12)
    assert props.link_masses.sum() == pytest.approx(total, rel=1e-12)
    np.testing.assert_allclose(props.centre_of_mass, moment / total * u, rtol=0, atol=1e-12)
    # Pinocchio's total counts the moving bodies (ghost and real half of link 6 once).
    assert pin.computeTotalMass(robot.model) == pytest.approx(props.moving, rel=1e-12)
    assert min(robot.model.inertias[j].mass for j in range(1, robot.model.njoints)) > 0
    # Each joint's mass sits on one of its two links (the dynamics do not depend on which).
    carried = props.link_masses - np.array(sticks)
    carried[6] -= 0.05
    assert carried.min() >= -1e-15 and carried.sum() == pytest.approx(masses.sum(), rel=1e-12)


def test_the_mass_model_travels_in_the_urdf(robot):
    heavy = robot.replace(length_unit=5e-4, density=1000.0, joint_masses={"C": 0.2}, payload=0.1)
    loaded = lkm_pin.KnotManipulator.from_urdf(heavy.to_urdf())
    assert loaded.mass == heavy.mass
    assert loaded.mass_properties().total == pytest.approx(heavy.mass_properties().total)
    q = closed(robot, 3, count=1)[0]
    np.testing.assert_allclose(loaded.gravity_torques(q), heavy.gravity_torques(q), rtol=1e-12)


def test_mujoco_loads_the_emitted_urdf_as_it_is(robot):
    """Every moving body has positive mass and inertia, the cut link's ghost too."""
    model = mujoco.MjModel.from_xml_string(robot.to_urdf())
    assert model.njnt == 12
    assert model.body_mass[1:].min() > 0


def test_gravity_torques_do_not_depend_on_the_cut(robot):
    """The ghost's half inertia and the joints' point masses are placed so the cut is invisible."""
    weighted = robot.replace(joint_masses=0.02, payload=0.03)
    for q in closed(robot, 4, count=3):
        expected = weighted.gravity_torques(q)
        for cut in ("B", "I"):
            other = weighted.replace(cut=cut)
            np.testing.assert_allclose(other.gravity_torques(q), expected, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize(
    ("option", "value", "words"),
    [
        ("length_unit", 0.0, "length_unit"),
        ("density", -1.0, "density"),
        ("joint_masses", -0.1, "joint_masses"),
        ("joint_masses", [0.1] * 3, "12 masses"),
        ("joint_masses", {"Z": 0.1}, "joint labels"),
        ("payload", float("nan"), "payload"),
        ("payload_point", (1.0, 2.0), "payload_point"),
    ],
)
def test_bad_mass_options_are_one_line_input_errors(option, value, words):
    with pytest.raises(InputError, match=words) as info:
        lkm_pin.KnotManipulator(lkm_pin.trefoil(), **{option: value})
    assert "\n" not in str(info.value)


# ---------------------------------------------------------------------- statics


def test_gravity_torques_hold_the_loop_still(robot, oracle):
    """With the holding torques applied, constrained forward dynamics gives zero acceleration."""
    for q in [np.zeros(12), *closed(robot, 5)]:
        tau = robot.gravity_torques(q)
        a, _ = oracle.acceleration(q, np.zeros(12), full_torque(robot, tau))
        free, _ = oracle.acceleration(q, np.zeros(12), np.zeros(12))
        assert np.abs(a).max() <= 1e-9 * np.abs(free).max()


def test_gravity_torques_are_the_gradient_of_the_potential_energy(robot, oracle):
    """tau_a,i = dU/dq_a,i over the motion with the other actives fixed (central differences)."""
    h = 1e-5
    for q in closed(robot, 6, count=3):
        actives = q[list(robot.active_indices)]
        gradient = np.empty(6)
        for i in range(6):
            step = np.zeros(6)
            step[i] = h
            up = oracle.potential(robot.solve_closure(actives + step, q_guess=q))
            down = oracle.potential(robot.solve_closure(actives - step, q_guess=q))
            gradient[i] = (up - down) / (2 * h)
        tau = robot.gravity_torques(q)
        # central difference O(h^2) ~ 1e-10 of U'''; closure rounding 1e-15 J / h ~ 1e-10 N m
        np.testing.assert_allclose(tau, gradient, rtol=0, atol=1e-7 * np.abs(tau).max())


def test_gravity_scales_the_torques_linearly_and_turns_with_them(robot):
    q = closed(robot, 7, count=1)[0]
    down = robot.gravity_torques(q)
    np.testing.assert_allclose(robot.gravity_torques(q, gravity=(0, 0, -2 * G)), 2 * down)
    np.testing.assert_allclose(robot.gravity_torques(q, gravity=(0, 0, 0)), 0.0, atol=1e-15)
    with pytest.raises(InputError, match="gravity"):
        robot.gravity_torques(q, gravity=(0, 0))


def test_gravity_torques_refuse_open_and_singular_configurations(robot):
    q = np.full(12, 0.1)
    with pytest.raises(NotClosedError):
        robot.gravity_torques(q)
    # Passive A, B, D, E, G, J have no y axis at home: J_p's w_y row is zero.
    singular = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="CFHIKL")
    with pytest.raises(lkm_pin.SingularActiveSetError):
        singular.gravity_torques()


# ---------------------------------------------------------------------- inverse dynamics


def test_inverse_dynamics_inverts_constrained_forward_dynamics(robot, oracle):
    """Random active torques -> Pinocchio's accelerations -> inverse dynamics gives them back.

    The weld wrench equals Pinocchio's own multiplier, turned to the fixed frame.
    """
    rng = np.random.default_rng(11)
    for q in closed(robot, 8, count=4):
        v = robot.joint_rates(rng.uniform(-2, 2, 6), q)
        tau = rng.uniform(-0.05, 0.05, 6)
        a, lam = oracle.acceleration(q, v, full_torque(robot, tau))
        result = robot.inverse_dynamics(q[None], rates=v[None], accelerations=a[None])
        np.testing.assert_allclose(result.torques[0], tau, rtol=0, atol=1e-9 * np.abs(tau).max())
        pin.forwardKinematics(oracle.model, oracle.data, robot.loop.to_pinocchio(q))
        frame = oracle.data.oMi[oracle.constraint.joint1_id] * oracle.constraint.joint1_placement
        force, moment = frame.rotation @ lam[:3], frame.rotation @ lam[3:]
        np.testing.assert_allclose(result.force[0], force, rtol=0, atol=1e-8 * np.abs(lam).max())
        np.testing.assert_allclose(result.moment[0], moment, rtol=0, atol=1e-8 * np.abs(lam).max())


def test_inverse_dynamics_at_rest_is_the_holding_torque(robot):
    Q = np.array(closed(robot, 9, count=3))
    result = robot.inverse_dynamics(Q, rates=np.zeros_like(Q), accelerations=np.zeros_like(Q))
    for q, tau in zip(Q, result.torques, strict=True):
        np.testing.assert_allclose(tau, robot.gravity_torques(q), rtol=1e-12, atol=1e-16)


def smooth_path(robot, seconds=1.0, dt=1e-3):
    """Actives A sin(omega t) with different phases, tracked from home: (times, Q)."""
    t = np.arange(0.0, seconds + 0.5 * dt, dt)
    phases = np.linspace(0.0, 5.0, 6)
    actives = 0.1 * np.sin(2 * np.pi * t[:, None] / seconds + phases) - 0.1 * np.sin(phases)
    return t, robot.track(actives)


def test_virtual_work_balances_the_energy_along_a_path(robot, oracle):
    """tau_a . qdot_a = d(T + U)/dt along a tracked path, the torques from rows dt apart."""
    dt = 1e-3
    _, Q = smooth_path(robot, dt=dt)
    result = robot.inverse_dynamics(Q, dt)
    active = list(robot.active_indices)
    power = (result.torques * result.rates[:, active]).sum(axis=1)
    energy = np.array([oracle.energy(q, v) for q, v in zip(Q, result.rates, strict=True)])
    rate = np.gradient(energy, dt, edge_order=2)
    inner = slice(2, -2)
    # Both sides are O(dt^2) from the differences of rows dt apart: 9e-6 of the largest
    # power measured at dt = 1 ms, asserted with a margin of 5.
    scale = np.abs(power).max()
    assert np.abs(power[inner] - rate[inner]).max() <= 5e-5 * scale
    # The torques converge at second order as the rows get closer.
    _, Q2 = smooth_path(robot, dt=dt / 2)
    finer = robot.inverse_dynamics(Q2, dt / 2).torques[::2]
    error = np.abs(result.torques[5:-5] - finer[5:-5]).max()
    assert error <= 5e-5 * np.abs(finer).max()  # 5e-6 measured


def test_inverse_dynamics_arguments(robot):
    Q = np.zeros((5, 12))
    with pytest.raises(InputError, match="dt"):
        robot.inverse_dynamics(Q, -1.0)
    with pytest.raises(InputError, match="dt"):
        robot.inverse_dynamics(Q)
    with pytest.raises(InputError, match="at least 3"):
        robot.inverse_dynamics(Q[:2], 0.01)
    with pytest.raises(InputError, match="shape"):
        robot.inverse_dynamics(Q, rates=Q[:3], accelerations=Q)
    with pytest.raises(InputError, match="tangent"):
        robot.inverse_dynamics(Q, rates=np.ones((5, 12)), accelerations=Q)
    single = robot.inverse_dynamics(Q, np.float32(0.01)).torques  # a NumPy scalar dt
    np.testing.assert_allclose(single, robot.inverse_dynamics(Q, 0.01).torques, rtol=1e-6)


# ---------------------------------------------------------------------- simulation


@pytest.fixture(scope="module")
def moved(robot):
    return robot.solve_closure(np.full(6, 0.05))


def test_a_simulation_stays_closed_and_obeys_the_equations(robot, oracle, moved):
    sim = robot.simulate(moved, duration=0.1, dt=1e-3)
    assert len(sim) == 101 and sim.configurations.shape == (101, 12)
    assert sim.closure.max() < 1e-8  # normalised: |angle| + |offset| / longest stick
    for q in sim.configurations[::20]:
        assert robot.closure_error_norm(q) < 1e-8
    # Rates tangent to the loop and accelerations those of the equations of motion.
    J = robot.loop_jacobian
    for k in (10, 50, 90):
        q, v = sim.configurations[k], sim.velocities[k]
        assert np.abs(J(q) @ v).max() <= 1e-9 * robot.loop.scale * np.abs(v).max()
        a, _ = oracle.acceleration(q, v, np.zeros(12))
        differenced = (sim.velocities[k + 1] - sim.velocities[k - 1]) / (2e-3)
        np.testing.assert_allclose(differenced, a, rtol=0, atol=1e-3 * np.abs(a).max())
    energy = [oracle.energy(q, v) for q, v in zip(sim.configurations, sim.velocities, strict=True)]
    np.testing.assert_allclose(sim.energy, energy, rtol=1e-12, atol=1e-15)


def test_free_fall_conserves_energy_over_ten_seconds(robot, oracle, moved):
    """Undamped and unactuated, links passing through each other: |E - E0| < 1e-6 |E0|."""
    sim = robot.simulate(moved, duration=10.0, dt=2.5e-4, check_interference=False)
    energy = np.array(
        [
            oracle.energy(q, v)
            for q, v in zip(sim.configurations[::40], sim.velocities[::40], strict=True)
        ]
    )
    assert sim.times[-1] == pytest.approx(10.0)
    assert np.abs(energy - energy[0]).max() < 1e-6 * abs(energy[0])
    assert np.ptp(sim.configurations, axis=0).max() > 3.0  # it really moved
    assert sim.closure.max() < 1e-8


def test_the_holding_torque_law_keeps_the_robot_still(robot, moved):
    sim = robot.simulate(moved, torque=lambda t, q, v: robot.gravity_torques(q), duration=0.05)
    assert np.abs(sim.configurations - moved).max() < 1e-9
    free = robot.simulate(moved, duration=0.05)
    assert np.abs(free.configurations - moved).max() > 1e-3


def test_a_torque_law_sees_closed_states_once_per_row_and_does_exactly_its_work(robot, moved):
    """Sampled at each row and held over the step: the energy gained is the sum of tau . da."""
    seen = []

    def law(t, q, v):
        seen.append(t)
        return robot.gravity_torques(q)  # raises unless q is closed

    v0 = np.array([1.0, 0.0, 0.0, 0.0, 0.0, -1.0])
    sim = robot.simulate(moved, v0=v0, torque=law, duration=0.2, check_interference=False)
    np.testing.assert_allclose(seen, sim.times, rtol=0, atol=1e-12)
    active = list(robot.active_indices)
    work = (sim.torques[:-1] * np.diff(sim.configurations[:, active], axis=0)).sum()
    gained = sim.energy[-1] - sim.energy[0]
    assert gained == pytest.approx(work, rel=1e-6)


def test_a_constant_torque_is_work_done(robot, oracle, moved):
    """The energy gained equals the work of the constant active torques."""
    tau = np.array([0.02, -0.01, 0.0, 0.01, 0.0, -0.02])
    sim = robot.simulate(moved, torque=tau, duration=0.05, dt=5e-4)
    active = list(robot.active_indices)
    work = tau @ (sim.configurations[-1, active] - sim.configurations[0, active])
    gained = sim.energy[-1] - sim.energy[0]
    assert gained == pytest.approx(work, rel=1e-6)
    np.testing.assert_array_equal(sim.torques, np.tile(tau, (len(sim), 1)))


def test_the_simulation_stops_before_an_interference(robot, moved):
    with pytest.raises(SimulationError) as info:
        robot.simulate(moved, duration=1.0)
    error = info.value
    assert error.reason is StopReason.INTERFERENCE and len(error.links) == 2
    assert "\n" not in str(error) and "interference" in str(error)
    partial = error.simulation
    assert 0.05 < error.time < 1.0 and partial.times[-1] == pytest.approx(error.time)
    assert all(robot.clearance(q).distance > 0 for q in partial.configurations[::10])


def test_the_simulation_stops_before_a_joint_limit(robot, moved):
    limited = robot.replace(joint_limits={"D": (-0.02, 0.02)})
    with pytest.raises(SimulationError) as info:
        limited.simulate(moved, duration=1.0, check_interference=False)
    assert info.value.reason is StopReason.JOINT_LIMIT and "D" in info.value.detail
    assert np.abs(info.value.simulation.configurations[:, 3]).max() <= 0.02


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"duration": 0.0}, "duration"),
        ({"dt": -1e-3}, "dt"),
        ({"torque": [1.0, 2.0]}, "6 finite active torques"),
        ({"torque": lambda t, q, v: [math.nan] * 6}, "torque"),
        ({"v0": np.ones(12)}, "tangent"),
        ({"v0": np.ones(3)}, "v0"),
        ({"gravity": "down"}, "gravity"),
        ({"dt": 0.1}, "no longer than the duration"),
        ({"duration": 1e300, "dt": 1e-10}, "at most"),
        ({"progress": 5}, "progress"),
    ],
)
def test_bad_simulation_arguments_are_one_line_errors(robot, moved, kwargs, words):
    with pytest.raises(InputError, match=words) as info:
        robot.simulate(moved, **{"duration": 0.01, **kwargs})
    assert "\n" not in str(info.value)


def test_a_simulation_must_start_closed(robot):
    with pytest.raises(NotClosedError):
        robot.simulate(np.full(12, 0.1), duration=0.01)


def test_the_public_module_takes_the_robot(robot, moved):
    sim = lkm_pin.dynamics.simulate(robot, moved, duration=0.01)
    np.testing.assert_array_equal(
        sim.configurations, robot.simulate(moved, duration=0.01).configurations
    )
    with pytest.raises(InputError, match="KnotManipulator"):
        lkm_pin.dynamics.simulate("robot")


def test_a_file_without_the_mass_model_says_it_predates_it(robot):
    """A URDF written before the mass model (no length_unit, joint_masses, payload)."""
    import re

    text = robot.to_urdf()
    old = re.sub(r' (length_unit|joint_masses|payload)="[^"]*"', "", text)
    with pytest.raises(lkm_pin.URDFError, match="predates") as info:
        lkm_pin.KnotManipulator.from_urdf(old)
    assert "\n" not in str(info.value)
