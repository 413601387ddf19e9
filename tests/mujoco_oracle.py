"""MuJoCo as an independent oracle for the MJCF export (test helpers only).

Everything here is computed with MuJoCo's own API from the MJCF text of
:func:`lkm_pin.model.mjcf.build_mjcf`: joints are found by their URDF names
(``joint_A``...), so loop order never depends on MuJoCo's tree order.

The weld's constraint Jacobian is read from ``efc_J`` (the model asks for the
dense Jacobian) after ``mj_forward``, rather than assembled from
``mj_jacBody``: it is the Jacobian MuJoCo's solver uses. Its first three rows
are the translational Jacobian of the weld point on body1 minus that of body2
(``mj_jac`` at each body's weld point), its last three the rotational
Jacobian difference mapped through the orientation error's quaternion
product: at a closed configuration half the difference in body2's frame,
0.5 R2^T (J_r1 - J_r2), times ``torquescale`` (1). The tests check both
against ``mj_jac``. Only its row space matters to the statics below: a left
factor T cancels in J_a^T J_p^-T = J_a^T T^T (T^T)^-1 J_p^-T.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

import lkm_pin
from lkm_pin.model.mjcf import build_mjcf


def load(robot_or_text: lkm_pin.KnotManipulator | str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """MuJoCo model and data of a robot (its MJCF with default options) or of MJCF text."""
    if isinstance(robot_or_text, str):
        text = robot_or_text
    else:
        text = build_mjcf(robot_or_text.loop, robot_or_text.actuation.active)
    model = mujoco.MjModel.from_xml_string(text)
    return model, mujoco.MjData(model)


def _joint_ids(mjmodel: mujoco.MjModel, loop: lkm_pin.LoopModel) -> list[int]:
    ids = [mujoco.mj_name2id(mjmodel, mujoco.mjtObj.mjOBJ_JOINT, f"joint_{x}") for x in loop.labels]
    if min(ids) < 0:
        missing = [x for x, i in zip(loop.labels, ids, strict=True) if i < 0]
        raise KeyError(f"MuJoCo model lacks joints {missing}")
    return ids


def qpos_indices(mjmodel: mujoco.MjModel, loop: lkm_pin.LoopModel) -> NDArray[np.intp]:
    """Index in qpos of each joint, loop order."""
    return np.array([mjmodel.jnt_qposadr[j] for j in _joint_ids(mjmodel, loop)])


def dof_indices(mjmodel: mujoco.MjModel, loop: lkm_pin.LoopModel) -> NDArray[np.intp]:
    """Index in qvel (dofs) of each joint, loop order."""
    return np.array([mjmodel.jnt_dofadr[j] for j in _joint_ids(mjmodel, loop)])


def qpos_of(
    mjmodel: mujoco.MjModel, loop: lkm_pin.LoopModel, q_loop: NDArray[np.float64]
) -> NDArray[np.float64]:
    """MuJoCo qpos of loop angles (hinge qpos is the angle) [rad]."""
    qpos = np.array(mjmodel.qpos0, dtype=float)
    qpos[qpos_indices(mjmodel, loop)] = q_loop
    return qpos


def loop_angles(
    mjmodel: mujoco.MjModel, loop: lkm_pin.LoopModel, qpos: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Loop-order angles of a MuJoCo qpos [rad]."""
    return np.asarray(qpos, dtype=float)[qpos_indices(mjmodel, loop)].copy()


def weld_rows(mjmodel: mujoco.MjModel, mjdata: mujoco.MjData) -> NDArray[np.intp]:
    """Rows of efc_* holding the weld (after mj_forward): the equality rows of equality 0."""
    rows = np.flatnonzero(
        (mjdata.efc_type[: mjdata.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        & (mjdata.efc_id[: mjdata.nefc] == 0)
    )
    if len(rows) != 6:
        raise AssertionError(f"expected 6 weld rows, found {len(rows)}")
    return rows


def weld_jacobian(mjmodel: mujoco.MjModel, mjdata: mujoco.MjData) -> NDArray[np.float64]:
    """The weld's 6 x nv constraint Jacobian from efc_J (after mj_forward, dense Jacobian)."""
    if mjmodel.opt.jacobian != mujoco.mjtJacobian.mjJAC_DENSE:
        raise AssertionError("the oracle reads efc_J as a dense matrix")
    efc_j = np.asarray(mjdata.efc_J).reshape(-1, mjmodel.nv)[: mjdata.nefc]
    return efc_j[weld_rows(mjmodel, mjdata)].copy()


def weld_points(
    mjmodel: mujoco.MjModel, mjdata: mujoco.MjData
) -> tuple[int, int, NDArray[np.float64], NDArray[np.float64]]:
    """The weld's bodies and the world positions of its point on each (after kinematics).

    MuJoCo's engine places the weld point at ``relpose``'s position in body1
    (eq_data[3:6]) and at ``anchor`` in body2 (eq_data[0:3]).
    """
    data = mjmodel.eq_data[0]
    b1, b2 = int(mjmodel.eq_obj1id[0]), int(mjmodel.eq_obj2id[0])
    p1 = mjdata.xpos[b1] + mjdata.xmat[b1].reshape(3, 3) @ data[3:6]
    p2 = mjdata.xpos[b2] + mjdata.xmat[b2].reshape(3, 3) @ data[0:3]
    return b1, b2, p1, p2


def weld_violation(mjmodel: mujoco.MjModel, mjdata: mujoco.MjData, length: float) -> float:
    """|angle| + |offset| / length of the weld's two frames (after kinematics), dimensionless.

    The offset [m] is between the weld points on the two bodies, the angle
    [rad] that of body1's rotation times relpose's against body2's (from the
    skew part, asin of |vee(R - R^T)| / 2, exact for angles below pi / 2);
    ``length`` is the longest stick [m]. The package's closure norm has the
    same form (:data:`lkm_pin.model.CLOSURE_TOLERANCE`).
    """
    b1, b2, p1, p2 = weld_points(mjmodel, mjdata)
    relative = np.empty(9)
    mujoco.mju_quat2Mat(relative, mjmodel.eq_data[0][6:10])
    r1 = mjdata.xmat[b1].reshape(3, 3) @ relative.reshape(3, 3)
    r = r1.T @ mjdata.xmat[b2].reshape(3, 3)
    skew = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    angle = float(np.arcsin(min(1.0, np.linalg.norm(skew))))
    return angle + float(np.linalg.norm(p1 - p2)) / length


def longest_stick(loop: lkm_pin.LoopModel) -> float:
    """The longest stick [m]."""
    return loop.scale * getattr(loop, "length_unit", 1e-3)


def holding_torques(
    mjmodel: mujoco.MjModel,
    loop: lkm_pin.LoopModel,
    active: tuple[int, ...] | list[int],
    q_loop: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Active joint torques [N m] holding a closed configuration still, from MuJoCo alone.

    ``mj_inverse`` at qvel = qacc = 0 with constraints disabled gives the
    tree's generalized forces g (gravity; no velocity terms, and passive
    joints have no springs or damping). With the weld Jacobian J (efc_J after
    ``mj_forward``) split into active and passive columns, the weld force
    lambda = J_p^-T g_p leaves no torque on the passive joints and the active
    ones carry tau_a = g_a - J_a^T lambda.
    """
    data = mujoco.MjData(mjmodel)
    data.qpos[:] = qpos_of(mjmodel, loop, q_loop)
    data.qvel[:] = 0.0
    data.qacc[:] = 0.0
    mujoco.mj_forward(mjmodel, data)
    dofs = dof_indices(mjmodel, loop)
    J = weld_jacobian(mjmodel, data)[:, dofs]  # loop-order columns
    saved = mjmodel.opt.disableflags
    try:
        mjmodel.opt.disableflags = saved | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
        data.qvel[:] = 0.0
        data.qacc[:] = 0.0
        mujoco.mj_inverse(mjmodel, data)
        g = np.array(data.qfrc_inverse)[dofs]
    finally:
        mjmodel.opt.disableflags = saved
    active = sorted(int(i) for i in active)
    passive = [i for i in range(loop.n) if i not in active]
    lam = np.linalg.solve(J[:, passive].T, g[passive])
    return np.asarray(g[active] - J[:, active].T @ lam)


def free_fall(
    mjmodel: mujoco.MjModel,
    loop: lkm_pin.LoopModel,
    q0_loop: NDArray[np.float64],
    duration: float,
    *,
    contacts: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Simulate the unactuated, undamped loop from rest at q0 for a duration [s].

    Contacts are disabled (``opt.disableflags``) unless asked for; the
    model's timestep and integrator are used. Returns the times [s] (0, dt,
    ...), the joint angles in loop order at each (k + 1, n), and the largest
    :func:`weld_violation` seen (dimensionless: |angle| + |offset| / longest stick).
    """
    saved = mjmodel.opt.disableflags
    data = mujoco.MjData(mjmodel)
    try:
        if not contacts:
            mjmodel.opt.disableflags = saved | mujoco.mjtDisableBit.mjDSBL_CONTACT
        data.qpos[:] = qpos_of(mjmodel, loop, q0_loop)
        data.qvel[:] = 0.0
        data.ctrl[:] = 0.0
        mujoco.mj_forward(mjmodel, data)
        steps = round(duration / mjmodel.opt.timestep)
        index = qpos_indices(mjmodel, loop)
        length = longest_stick(loop)
        angles = np.empty((steps + 1, loop.n))
        angles[0] = data.qpos[index]
        worst = weld_violation(mjmodel, data, length)
        for k in range(steps):
            mujoco.mj_step(mjmodel, data)
            mujoco.mj_kinematics(mjmodel, data)  # mj_step leaves xpos of the previous state
            angles[k + 1] = data.qpos[index]
            worst = max(worst, weld_violation(mjmodel, data, length))
    finally:
        mjmodel.opt.disableflags = saved
    return np.arange(steps + 1) * mjmodel.opt.timestep, angles, worst
