"""Dynamics of the paper's trefoil in SI: masses, holding torques, a free fall, inverse dynamics.

Run: python examples/dynamics.py [--mjcf FILE.xml]

The trefoil's sticks are aluminium rods (2700 kg/m^3) and one knot unit is
1 mm (the longest stick measures 150 mm), the defaults of
:class:`lkm_pin.KnotManipulator`; gravity is 9.81 m/s^2 along -z.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import lkm_pin
from lkm_pin.errors import SimulationError


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mjcf", default=None, help="write the MJCF here (default: a temp dir)")
    args = parser.parse_args()

    # 1. The paper's trefoil; what it weighs.
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")
    props = robot.mass_properties()
    print(f"total mass {props.total * 1e3:.2f} g, {props.moving * 1e3:.2f} g of it moving")
    print("link masses [g]:", np.round(props.link_masses * 1e3, 3))
    print("centre of mass at home [mm]:", np.round(props.centre_of_mass * 1e3, 3))

    # 2. The torques at the active joints A, B, C, J, K, L that hold it still
    #    (the passive joints carry none), at home and at a moved configuration.
    q_moved = robot.solve_closure([0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    for name, q in (("home", None), ("moved", q_moved)):
        tau = robot.gravity_torques(q)
        print(f"holding torques at {name} [mN m]:", np.round(tau * 1e3, 4))

    # 3. Let it fall from the moved configuration, unactuated. With the default
    #    interference check the simulation stops before two links touch...
    try:
        robot.simulate(q_moved, duration=0.3, dt=1e-3)
    except SimulationError as stop:
        fallen = stop.simulation
        print(f"free fall stopped at t = {stop.time:.3f} s: {stop.reason.value}: {stop.detail}")
        print(f"  ({len(fallen)} states kept; the energy varies by {np.ptp(fallen.energy):.1e} J)")
    # ... without it (the model has no contact forces: the links pass through one
    # another) the loop swings for the whole 0.3 s, and the energy is conserved.
    began = time.perf_counter()
    sim = robot.simulate(q_moved, duration=0.3, dt=1e-3, check_interference=False)
    wall = time.perf_counter() - began
    drift = sim.energy[-1] - sim.energy[0]
    print(
        f"0.3 s of free fall in {len(sim) - 1} RK4 steps ({wall:.2f} s wall): energy "
        f"{sim.energy[0]:.6f} J -> {sim.energy[-1]:.6f} J, drift {drift:.1e} J "
        f"({abs(drift) / np.ptp(sim.kinetic):.1e} of the kinetic energy's range)"
    )
    print(
        f"  largest closure error {sim.closure.max():.1e}, "
        f"{sim.chart_switches} changes of integration coordinates"
    )

    # 4. Inverse dynamics: the torques that drive the tracked demonstration loop
    #    in 2 s (200 rows 10 ms apart; rates and accelerations by central differences).
    Q = robot.track(robot.demo_path(200))
    dt = 2.0 / (len(Q) - 1)
    inverse = robot.inverse_dynamics(Q, dt)
    peak = np.abs(inverse.torques).max(axis=0)
    holding = np.array([robot.gravity_torques(q) for q in Q])
    motion = np.abs(inverse.torques - holding).max(axis=0)
    print("driving the demo loop in 2 s, peak torques [mN m]:", np.round(peak * 1e3, 3))
    print("  of which beyond holding it still, at most [mN m]:", np.round(motion * 1e3, 3))
    force = np.linalg.norm(inverse.force, axis=1).max()
    print(f"  the weld at {robot.cut} transmits at most {force * 1e3:.2f} mN")

    # 5. The same loop for MuJoCo: an MJCF in SI, the cut closed by a weld.
    with tempfile.TemporaryDirectory() as folder:
        path = Path(args.mjcf or Path(folder) / "trefoil.xml")
        robot.save_mjcf(path, timestep=1e-3)
        text = path.read_text()
        where = path if args.mjcf else "a temporary file"
        print(f"MJCF: {len(text)} characters, {text.count('<joint ')} joints, written to {where}")
        try:
            import mujoco
        except ImportError:
            print("  (install mujoco to load it)")
        else:
            model = mujoco.MjModel.from_xml_string(text)
            print(f"  MuJoCo reads it: {model.njnt} joints, {model.neq} equality (the weld)")


if __name__ == "__main__":
    main()
