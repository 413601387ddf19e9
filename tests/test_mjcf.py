"""The MJCF export against MuJoCo and against Pinocchio's MJCF parser.

MuJoCo and Pinocchio read the text independently of the package's URDF path;
the expected values come from the package's Pinocchio model (masses), its
loop Jacobian (Eq. 7) and energy differences, never from the MJCF writer.
"""

from __future__ import annotations

import math
import os
import tempfile
import xml.etree.ElementTree as ET

import mujoco
import mujoco_oracle as oracle
import numpy as np
import pinocchio as pin
import pytest

import lkm_pin
from lkm_pin.errors import ActiveSetError, InputError
from lkm_pin.model.mjcf import build_mjcf

#: Rounding of a weld error computed by forward kinematics through six joints
#: in metres on a 0.15 m loop, relative to the longest stick: a few hundred
#: ulps; measured 6e-16 at 0.3 rad.
ROUNDING = 1e-13


@pytest.fixture(scope="module")
def robot() -> lkm_pin.KnotManipulator:
    return lkm_pin.KnotManipulator(lkm_pin.trefoil())


@pytest.fixture(scope="module")
def text(robot) -> str:
    return build_mjcf(robot.loop, robot.actuation.active)


@pytest.fixture(scope="module")
def mj(text) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(text)


@pytest.fixture(scope="module")
def closed(robot) -> list[np.ndarray]:
    """Home and five closed configurations, actives uniform within +-0.3 rad (seeded)."""
    rng = np.random.default_rng(20261216)
    return [np.zeros(robot.n)] + [
        robot.solve_closure(rng.uniform(-0.3, 0.3, robot.n - 6)) for _ in range(5)
    ]


def unit(robot) -> float:
    return getattr(robot.loop, "length_unit", 1e-3)


def test_structure_and_mass(robot, mj):
    model = robot.loop.model
    assert (mj.neq, mj.njnt, mj.nv, mj.nu) == (1, 12, 12, 6)
    assert mj.nbody == model.njoints + 1  # MuJoCo's world, the fixed link_0, one per joint
    assert mj.eq_type[0] == mujoco.mjtEq.mjEQ_WELD
    names = {mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(mj.nbody)}
    assert {"link_0", "link_6_ghost", "link_6"} <= names
    assert mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_BODY, mj.eq_obj1id[0]) == "link_6_ghost"
    assert mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_BODY, mj.eq_obj2id[0]) == "link_6"
    ghost = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "link_6_ghost")
    assert not (mj.geom_bodyid == ghost).any()
    # Motors on the active joints by name, gear 1, unlimited.
    driven = sorted(
        mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, mj.actuator_trnid[a, 0])
        for a in range(mj.nu)
    )
    assert driven == [f"joint_{robot.labels[i]}" for i in robot.actuation.active]
    assert (mj.actuator_gear[:, 0] == 1.0).all() and not mj.actuator_ctrllimited.any()
    # Pinocchio's total mass counts the moving bodies; the fixed link_0 is the universe's.
    root = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "link_0")
    moving = sum(mj.body_mass[b] for b in range(mj.nbody) if mj.body_jntnum[b] > 0)
    expected = pin.computeTotalMass(model)
    assert abs(moving - expected) <= 1e-12 * expected
    assert abs(mj.body_mass[root] - model.inertias[0].mass) <= 1e-12 * expected
    assert abs(mujoco.mj_getTotalmass(mj) - (expected + model.inertias[0].mass)) <= 1e-12 * expected


def test_units_are_si(robot, mj):
    """The longest stick's capsule is loop.scale * length_unit long, its radius scaled too."""
    u = unit(robot)
    capsules = mj.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE
    assert capsules.sum() == robot.n
    assert math.isclose(2.0 * mj.geom_size[capsules, 1].max(), robot.loop.scale * u, rel_tol=1e-12)
    assert np.allclose(mj.geom_size[capsules, 0], robot.loop.link_radius * u, rtol=1e-12)


def test_weld_closed_at_closed_configurations(robot, mj, closed):
    """MuJoCo's weld error vanishes where the package says the loop closes.

    MuJoCo measures the weld at the real link's origin, the package at the cut
    joint, less than one longest stick L away: the normalised error
    |angle| + |offset| / L of the one is at most twice the other's, plus rounding.
    """
    data = mujoco.MjData(mj)
    length = oracle.longest_stick(robot.loop)
    for q in closed:
        data.qpos[:] = oracle.qpos_of(mj, robot.loop, q)
        mujoco.mj_forward(mj, data)
        bound = 2.0 * robot.closure_error_norm(q) + ROUNDING
        assert oracle.weld_violation(mj, data, length) <= bound
        pos = data.efc_pos[oracle.weld_rows(mj, data)]
        assert np.abs(pos[:3]).max() <= bound * length and np.abs(pos[3:]).max() <= bound
    # And it sees an open configuration as open.
    data.qpos[:] = oracle.qpos_of(mj, robot.loop, np.full(robot.n, 0.1))
    mujoco.mj_forward(mj, data)
    assert oracle.weld_violation(mj, data, length) > 1e-2


def test_joint_names_map_loop_order(robot, mj, closed):
    q = closed[1]
    assert np.array_equal(oracle.loop_angles(mj, robot.loop, oracle.qpos_of(mj, robot.loop, q)), q)
    # The same angles place link 6 where Pinocchio's URDF model does (metres).
    data = mujoco.MjData(mj)
    data.qpos[:] = oracle.qpos_of(mj, robot.loop, q)
    mujoco.mj_kinematics(mj, data)
    model = robot.loop.model
    pdata = model.createData()
    pin.framesForwardKinematics(model, pdata, robot.loop.to_pinocchio(q))
    for name in ("link_3", "link_6", "link_6_ghost", "link_9"):
        frame = pdata.oMf[model.getFrameId(name, pin.FrameType.BODY)]
        body = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, name)
        assert np.allclose(data.xpos[body], frame.translation * unit(robot), rtol=0, atol=1e-15)
        assert np.allclose(data.xmat[body].reshape(3, 3), frame.rotation, rtol=0, atol=1e-14)


def test_adjacent_contacts_excluded(robot, text, mj):
    data = mujoco.MjData(mj)
    assert not mj.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    mujoco.mj_forward(mj, data)
    assert data.ncon == 0
    # Without the exclusions the capsules of adjacent links touch at every joint.
    root = ET.fromstring(text)
    root.remove(root.find("contact"))
    bare = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    bare_data = mujoco.MjData(bare)
    mujoco.mj_forward(bare, bare_data)
    assert bare_data.ncon > 0
    pairs = {
        frozenset(
            mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_BODY, b)
            for b in (mj.exclude_signature[e] >> 16, mj.exclude_signature[e] & 0xFFFF)
        )
        for e in range(mj.nexclude)
    }
    n = robot.n
    assert {frozenset((f"link_{k}", f"link_{(k + 1) % n}")) for k in range(n)} <= pairs
    assert all("link_6_ghost" in p for p in pairs if len(p) == 2 and not _adjacent(p, n))


def _adjacent(pair: frozenset[str], n: int) -> bool:
    if any("ghost" in name for name in pair):
        return False
    i, j = sorted(int(name.split("_")[1]) for name in pair)
    return j - i == 1 or (i, j) == (0, n - 1)


def _pinocchio_q(model: pin.Model, names: list[str], angles: np.ndarray) -> np.ndarray:
    q = pin.neutral(model)
    for name, angle in zip(names, angles, strict=True):
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 1:
            q[joint.idx_q] = angle
        else:
            q[joint.idx_q : joint.idx_q + 2] = (math.cos(angle), math.sin(angle))
    return q


def test_pinocchio_reads_the_loop_back(robot, text, closed):
    """Pinocchio's MJCF parser gives the same loop: its weld's Jacobian is Eq. 7 in metres.

    The FrameAnchor constraint's Jacobian J_c is the real link's velocity
    relative to the ghost in the weld frame c1, rows (v; w); minus its action
    by oMc1 is the ghost relative to the real link at the origin of the fixed
    frame, which is the package's J (rows (w; v), knot units) with linear rows
    times length_unit. Relative tolerance 1e-9 of the largest entry: both are
    sums of 12 products of rounded placements (~1e-15), so 1e-9 leaves room
    only for unit or sign errors to fail.
    """
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "trefoil.xml")
        with open(path, "w") as file:
            file.write(text)
        model, points, frames = pin.buildModelAndConstraintsFromMJCF(path)
    assert len(points) == 0 and len(frames) == 1
    weld = frames[0]
    assert model.names[weld.joint1_id] == "joint_F" and model.names[weld.joint2_id] == "joint_G"
    assert math.isclose(
        pin.computeTotalMass(model), pin.computeTotalMass(robot.loop.model), rel_tol=1e-12
    )
    names = [f"joint_{x}" for x in robot.labels]
    columns = [model.joints[model.getJointId(x)].idx_v for x in names]
    u = unit(robot)
    data, cdata = model.createData(), weld.createData()
    for q in closed[:4]:
        qp = _pinocchio_q(model, names, q)
        pin.forwardKinematics(model, data, qp)
        pin.computeJointJacobians(model, data, qp)
        weld.calc(model, data, cdata)
        assert (
            np.abs(cdata.constraint_position_error).max()
            <= 2.0 * robot.closure_error_norm(q) * robot.loop.scale * u + ROUNDING
        )
        Jc = pin.getConstraintJacobian(model, data, weld, cdata)
        oMc1 = data.oMi[weld.joint1_id] * weld.joint1_placement
        world = -oMc1.toActionMatrix() @ Jc  # (v; w), ghost relative to real
        J = np.vstack((world[3:], world[:3]))[:, columns]
        expected = robot.loop_jacobian(q).copy()
        expected[3:] *= u
        assert np.abs(J - expected).max() <= 1e-9 * np.abs(expected).max()


def test_mujoco_weld_jacobian_is_the_loop_jacobian(robot, mj, closed):
    """MuJoCo's weld rows are Eq. 7 moved to its weld point p and body2's frame.

    Rows 0-2: ghost minus real link velocity at p, v_O - p x w; rows 3-5: half
    the relative angular velocity in the real link's frame (MuJoCo's
    quaternion error). Checked against mj_jac as the oracle's docstring says.
    """
    data = mujoco.MjData(mj)
    dofs = oracle.dof_indices(mj, robot.loop)
    u = unit(robot)
    for q in closed[:4]:
        data.qpos[:] = oracle.qpos_of(mj, robot.loop, q)
        mujoco.mj_forward(mj, data)
        J_mj = oracle.weld_jacobian(mj, data)
        b1, b2, p1, p2 = oracle.weld_points(mj, data)
        jac = [np.zeros((3, mj.nv)) for _ in range(4)]
        mujoco.mj_jac(mj, data, jac[0], jac[1], p1, b1)
        mujoco.mj_jac(mj, data, jac[2], jac[3], p2, b2)
        R2 = data.xmat[b2].reshape(3, 3)
        assert np.abs(J_mj[:3] - (jac[0] - jac[2])).max() <= 1e-15
        assert np.abs(J_mj[3:] - 0.5 * R2.T @ (jac[1] - jac[3])).max() <= 1e-15
        J = robot.loop_jacobian(q)
        skew = np.array([[0, -p1[2], p1[1]], [p1[2], 0, -p1[0]], [-p1[1], p1[0], 0]])
        linear = J[3:] * u - skew @ J[:3]
        scale = np.abs(linear).max()
        assert np.abs(J_mj[:3][:, dofs] - linear).max() <= 1e-9 * scale
        assert np.abs(J_mj[3:][:, dofs] - 0.5 * R2.T @ J[:3]).max() <= 1e-9


def test_holding_torques_are_the_gradient_of_potential_energy(robot, mj, closed):
    """tau_a = dU/dq_a along the closed loop: central differences of MuJoCo's energy.

    The closed configurations at q_a +- h come from the package's closure
    solver (to ~1e-15), MuJoCo's potential energy U from mj_energyPos.
    With h = 1e-5 rad the truncation is ~h^2 |U'''| / 6 ~ 1e-11 of tau and the
    rounding ~1e-16 U / h ~ 1e-11 of tau, so 1e-7 relative is generous.
    """
    active = robot.actuation.active
    data = mujoco.MjData(mj)

    def energy(q: np.ndarray) -> float:
        data.qpos[:] = oracle.qpos_of(mj, robot.loop, q)
        mujoco.mj_kinematics(mj, data)
        mujoco.mj_comPos(mj, data)
        mujoco.mj_energyPos(mj, data)
        return float(data.energy[0])

    h = 1e-5
    for q in closed[1:3]:
        tau = oracle.holding_torques(mj, robot.loop, active, q)
        qa = q[list(active)]
        grad = np.empty(len(active))
        for k in range(len(active)):
            step = np.zeros(len(active))
            step[k] = h
            up = energy(robot.solve_closure(qa + step, q))
            down = energy(robot.solve_closure(qa - step, q))
            grad[k] = (up - down) / (2 * h)
        assert np.abs(tau - grad).max() <= 1e-7 * np.abs(tau).max()


def test_free_fall_keeps_the_loop_closed(robot):
    """One second of RK4 free fall at dt 1e-3 from a moved closed configuration.

    Measured on this model: the largest weld error |angle| + |offset| / L is
    3.5e-5 (it shrinks as dt^2 with the weld's time constant 2 dt). The bound
    1e-4 is three times that; MuJoCo's default weld (solimp 0.9, 0.95) gives
    2e-2, so the bound tests the solver settings.
    """
    mj = mujoco.MjModel.from_xml_string(
        build_mjcf(robot.loop, robot.actuation.active, timestep=1e-3, integrator="RK4")
    )
    q0 = robot.solve_closure(np.full(robot.n - 6, 0.2))
    times, Q, worst = oracle.free_fall(mj, robot.loop, q0, 1.0)
    assert times.shape == (1001,) and Q.shape == (1001, robot.n)
    assert np.array_equal(Q[0], q0)
    assert np.ptp(Q, axis=0).max() > 1.0  # the loop really falls
    assert worst <= 1e-4


@pytest.mark.parametrize("timestep", [0.0, -1e-3, math.nan, math.inf, "1e-3", True, None])
def test_bad_timestep(robot, timestep):
    with pytest.raises(InputError, match="timestep") as info:
        build_mjcf(robot.loop, robot.actuation.active, timestep=timestep)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "gravity", [(0.0, 0.0), (0.0, 0.0, math.nan), "0 0 -9.81", None, (0, 0, True), (1, 2, 3, 4)]
)
def test_bad_gravity(robot, gravity):
    with pytest.raises(InputError, match="gravity") as info:
        build_mjcf(robot.loop, robot.actuation.active, gravity=gravity)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("integrator", ["rk4", "Runge-Kutta", "", 4, None])
def test_bad_integrator(robot, integrator):
    with pytest.raises(InputError, match="integrator") as info:
        build_mjcf(robot.loop, robot.actuation.active, integrator=integrator)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("active", ["ABC", "ABCJKZ", (0, 1, 2, 3, 4, 4)])
def test_bad_active_set(robot, active):
    with pytest.raises(ActiveSetError):
        build_mjcf(robot.loop, active)


def test_options_and_limits(robot):
    limited = robot.replace(joint_limits=(-2.0, 1.5))
    mj = mujoco.MjModel.from_xml_string(
        build_mjcf(
            limited.loop, "ABCJKL", timestep=5e-4, gravity=(0, 9.81, 0), integrator="implicitfast"
        )
    )
    assert mj.opt.timestep == 5e-4 and list(mj.opt.gravity) == [0, 9.81, 0]
    assert mj.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert mj.jnt_limited.all() and np.array_equal(mj.jnt_range, np.tile([-2.0, 1.5], (12, 1)))
    # The weld's time constant is two steps, MuJoCo's smallest without refsafe off.
    assert tuple(mj.eq_solref[0]) == (1e-3, 1.0)
