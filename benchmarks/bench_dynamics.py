"""The closed loop's dynamics against MuJoCo and the unit, measured in the same run.

Run: python benchmarks/bench_dynamics.py [--rounds R] [--steps N]   (needs mujoco)

On the paper's trefoil (default mass model: aluminium sticks of radius 2.5,
1 unit = 1 mm), each round times, interleaved:

* the unit (the Pinocchio calls of one Newton iteration made from Python,
  as in bench_engine.py);
* one constrained forward-dynamics step of the package: the time of
  ``robot.simulate(q0, duration=N * dt, dt=dt)`` divided by N (dt = 1 ms,
  N = 100, q0 the closed configuration of actives 0.05 rad, from rest,
  unactuated), without and with interference checks (the loop falls into an
  interference after about 0.15 s, so the runs are short). A step runs in the
  engine: four ``constraintDynamics`` (RK4 on all joints), one closure Newton
  solve and the joint rates (the projection onto the closed set), the row's
  energies and, when checked, the clearance;
* the parts of a step on their own, each one call from Python: the engine's
  accelerations (``constraintDynamics`` on its SI model), Pinocchio's
  ``constraintDynamics`` from Python, the engine's closure solve from a
  nearby configuration and its joint rates;
* one inverse-dynamics row: ``robot.inverse_dynamics(Q, dt)`` over the tracked
  demonstration loop (200 rows) divided by the rows, and
  ``robot.gravity_torques(q)`` per call;
* MuJoCo's ``mj_step`` on the model of ``robot.to_mjcf()`` from the same
  closed q0, per call from Python, with RK4 (the file's default), Euler and
  implicitfast (``model.opt.integrator``), and RK4 with contacts disabled.

Every figure is a median over repetitions; the table gives the median over
rounds and the range of the ratios. The goals, reported and not asserted: a
simulation step no slower than MuJoCo's ``mj_step`` (RK4, like for like), and
an inverse-dynamics row within 2x of the unit.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import statistics
import time
from collections.abc import Callable

import mujoco
import numpy as np
import pinocchio as pin
from bench_engine import unit_calls
from timing import median_time

import lkm_pin
from lkm_pin.analysis.dynamics import PROXIMAL, dynamics_model
from lkm_pin.engine import engine_for

DT = 1e-3
INTEGRATORS = {
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def mujoco_stepper(
    robot: lkm_pin.KnotManipulator, q0: np.ndarray, integrator: str, contacts: bool = True
) -> Callable[[int], float]:
    """A function timing `steps` calls of mj_step from q0 at rest, per call [s]."""
    model = mujoco.MjModel.from_xml_string(robot.to_mjcf(timestep=DT))
    model.opt.integrator = INTEGRATORS[integrator]
    if not contacts:
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    data = mujoco.MjData(model)
    index = [
        model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"joint_{x}")]
        for x in robot.loop.labels
    ]
    qpos = np.array(model.qpos0, dtype=float)
    qpos[index] = q0

    def run(steps: int) -> float:
        mujoco.mj_resetData(model, data)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        return (time.perf_counter() - start) / steps

    return run


def median_of(fn: Callable[[], float], repeat: int) -> float:
    """Median of repeat values of fn (each already a time per call) [s]."""
    fn()
    return statistics.median(fn() for _ in range(repeat))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=100)
    args = parser.parse_args()
    n_steps = args.steps
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")
    unit = unit_calls(robot)
    q0 = robot.solve_closure(np.full(6, 0.05))
    Q = robot.track(robot.demo_path(200))
    dt_path = 2.0 / (len(Q) - 1)

    def step(check: bool) -> Callable[[], float]:
        def run() -> float:
            start = time.perf_counter()
            sim = robot.simulate(q0, duration=n_steps * DT, dt=DT, check_interference=check)
            elapsed = time.perf_counter() - start
            assert len(sim) == n_steps + 1
            return elapsed / n_steps

        return run

    def id_row() -> float:
        start = time.perf_counter()
        robot.inverse_dynamics(Q, dt_path)
        return (time.perf_counter() - start) / len(Q)

    # The parts of one step, at the states of a short simulation.
    sim = robot.simulate(q0, duration=0.02, dt=DT, check_interference=False)
    q_a, q_b, v_b = sim.configurations[-2], sim.configurations[-1], sim.velocities[-1]
    engine = engine_for(robot.loop, robot.actuation)
    cols = list(robot.actuation.active_columns)
    x_b = q_b[cols].copy()
    va_b = v_b[cols].copy()
    dyn = dynamics_model(robot.loop)
    zero = np.zeros(robot.n)
    qp = robot.loop.to_pinocchio(q_b)
    vp = np.zeros(dyn.model.nv)
    vp[robot.loop.idx_v] = v_b
    tp = np.zeros(dyn.model.nv)
    cdata = dyn.model.createData()
    cmodels = pin.StdVec_RigidConstraintModel()
    cmodels.append(dyn.constraint)
    cdatas = pin.StdVec_RigidConstraintData()
    cdatas.append(dyn.constraint.createData())
    pin.initConstraintDynamics(dyn.model, cdata, cmodels, cdatas)
    settings = pin.ProximalSettings(*PROXIMAL)

    def constraint_dynamics() -> None:
        pin.constraintDynamics(dyn.model, cdata, qp, vp, tp, cmodels, cdatas, settings)

    mj = {
        "mj_step RK4": mujoco_stepper(robot, q0, "RK4"),
        "mj_step Euler": mujoco_stepper(robot, q0, "Euler"),
        "mj_step implicitfast": mujoco_stepper(robot, q0, "implicitfast"),
        "mj_step RK4, contacts off": mujoco_stepper(robot, q0, "RK4", contacts=False),
    }
    rows: dict[str, list[float]] = {}
    ratios: dict[str, list[float]] = {}
    for _ in range(args.rounds):
        u = median_time(unit, 2000)
        figures = {
            "unit (one Newton iteration's Pinocchio calls)": u,
            f"simulate step, no interference ({n_steps} steps)": median_of(step(False), 7),
            f"simulate step, interference checked ({n_steps} steps)": median_of(step(True), 7),
            "  engine.accelerations (constraintDynamics in C++)": median_time(
                lambda: engine.accelerations(dyn.compiled, q_b, v_b, zero), 2000
            ),
            "  pin.constraintDynamics from Python": median_time(constraint_dynamics, 2000),
            "  engine.solve from the previous row": median_time(
                lambda: engine.solve(x_b, q_a, 20), 2000
            ),
            "  engine.joint_rates": median_time(lambda: engine.joint_rates(q_b, va_b), 2000),
            "inverse_dynamics row (200-row demo loop)": median_of(id_row, 7),
            "gravity_torques": median_time(lambda: robot.gravity_torques(q_b), 500),
        }
        for name, run in mj.items():
            figures[name] = median_of(lambda run=run: run(n_steps), 41)
        for name, seconds in figures.items():
            rows.setdefault(name, []).append(seconds)
            ratios.setdefault(name, []).append(seconds / u)
        free = figures[f"simulate step, no interference ({n_steps} steps)"]
        checked = figures[f"simulate step, interference checked ({n_steps} steps)"]
        pairs = {
            "step, interference checked / mj_step RK4 (contacts)": checked / figures["mj_step RK4"],
            "step, no interference / mj_step RK4, contacts off": free
            / figures["mj_step RK4, contacts off"],
            "step, no interference / mj_step Euler": free / figures["mj_step Euler"],
            "step, no interference / mj_step implicitfast": free / figures["mj_step implicitfast"],
        }
        for name, ratio in pairs.items():
            ratios.setdefault(name, []).append(ratio)
    print(
        f"paper's trefoil, default mass model ({robot.mass_properties().total * 1e3:.1f} g), "
        f"dt = {DT * 1e3:g} ms, {args.rounds} rounds"
    )
    print(f"{'':56s} {'median':>10s} {'x unit (range)':>22s}")
    for name, values in rows.items():
        r = ratios[name]
        print(
            f"{name:56s} {statistics.median(values) * 1e6:8.2f} us "
            f"{statistics.median(r):8.2f}x ({min(r):.2f}-{max(r):.2f})"
        )
    print()
    for name in pairs:
        r = ratios[name]
        print(f"{name:56s} {statistics.median(r):8.2f}x ({min(r):.2f}-{max(r):.2f})")
    step_ratio = max(
        statistics.median(ratios["step, interference checked / mj_step RK4 (contacts)"]),
        statistics.median(ratios["step, no interference / mj_step RK4, contacts off"]),
    )
    id_ratio = statistics.median(ratios["inverse_dynamics row (200-row demo loop)"])
    print()
    print(
        "goal: a simulation step no slower than MuJoCo's mj_step (RK4, like for like; the "
        f"worse pair): {step_ratio:.2f}x, {'met' if step_ratio <= 1.0 else 'NOT met'}"
    )
    print(
        f"goal: an inverse-dynamics row within 2x of the unit: {id_ratio:.2f}x, "
        f"{'met' if id_ratio <= 2.0 else 'NOT met'}"
    )
    print(
        "note: a package step runs in the engine: 4 constraintDynamics (RK4 on all joints), "
        "1 closure Newton solve and the joint rates (the projection), the row's energies"
    )


if __name__ == "__main__":
    main()
