"""The dynamics figures of the README: holding torques over the workspace, their scaling, a plot.

Run: python benchmarks/dynamics_figures.py [--samples K] [--seed S] [-o docs/torques_demo_path.png]

On the paper's trefoil (active ABCJKL, default mass model: aluminium sticks,
2700 kg/m^3, radius 2.5 units, 1 unit = 1 mm, no joint masses or payload):

* **Holding torques over a workspace sample**: K seeded actives within
  +-0.5 rad, closed by ``robot.solve_closure`` on home's branch (inputs with
  no closure there, ``BranchError`` / ``ClosureError``, are skipped, and so
  are configurations where the active set is singular,
  ``SingularActiveSetError``); per active joint the largest and the median
  |``robot.gravity_torques(q)``| [N m].
* **A check of the statics** against the potential energy: at a few of those
  configurations, central differences of U (Pinocchio's potential energy of
  the SI model) along closed configurations, dU / dq_a, against the torques.
* **Scaling**: the torques recomputed with length_unit, density and
  link_radius each doubled, at a few configurations, and the exponent
  log2(tau' / tau) per joint (min and max over joints and configurations);
  the same for inverse-dynamics torques along the demonstration loop, where
  the rotational inertia (terms in r^4 and in u^5) enters.
* **A free fall** from rest at the closed configuration of actives 0.05 rad,
  interference checked: where it stops, the largest closure error and the
  energy drift.
* **The plot**: the active torques along the tracked demonstration loop
  (``robot.track(robot.demo_path(200))``, traversed in 2 s) from
  ``robot.inverse_dynamics``, and the gravity torques alone (dashed), saved
  as a PNG.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

import lkm_pin
from lkm_pin.analysis.dynamics import dynamics_model

ROOT = Path(__file__).resolve().parent.parent
PATH_SECONDS = 2.0


def workspace_torques(
    robot: lkm_pin.KnotManipulator, samples: int, seed: int
) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """Closed configurations of seeded actives within +-0.5 rad and their holding torques."""
    rng = np.random.default_rng(seed)
    skipped = {"no closure on home's branch": 0, "singular active set": 0}
    configurations, torques = [], []
    for actives in rng.uniform(-0.5, 0.5, (samples, len(robot.active))):
        try:
            q = robot.solve_closure(actives)
        except lkm_pin.ClosureError:  # BranchError is one
            skipped["no closure on home's branch"] += 1
            continue
        try:
            tau = robot.gravity_torques(q)
        except lkm_pin.SingularActiveSetError:
            skipped["singular active set"] += 1
            continue
        configurations.append(q)
        torques.append(tau)
    return np.array(configurations), np.array(torques), skipped


def potential_check(robot: lkm_pin.KnotManipulator, Q: np.ndarray, h: float = 1e-6) -> float:
    """Largest |dU/dq_a - tau_a| / max |tau_a| over Q, U by central differences along closure."""
    dyn = dynamics_model(robot.loop)
    columns = list(robot.actuation.active_columns)

    def energy(q: np.ndarray) -> float:
        return float(pin.computePotentialEnergy(dyn.model, dyn.data, robot.loop.to_pinocchio(q)))

    worst = 0.0
    for q in Q:
        tau = robot.gravity_torques(q)
        grad = np.empty(len(columns))
        for k, c in enumerate(columns):
            up, down = q[columns].copy(), q[columns].copy()
            up[k] += h
            down[k] -= h
            qu = robot.solve_closure(up, q_guess=q)
            qd = robot.solve_closure(down, q_guess=q)
            grad[k] = (energy(qu) - energy(qd)) / (2 * h)
            assert abs(qu[c] - q[c] - h) < 1e-12
        worst = max(worst, float(np.abs(grad - tau).max() / np.abs(tau).max()))
    return worst


def sigma_ratio(robot: lkm_pin.KnotManipulator, q: np.ndarray) -> float:
    """sigma_min / sigma_max of the length-normalised J_p at q."""
    values = robot.singularity(q).jp_singular_values
    return float(values[-1] / values[0])


def kinetic_energy(robot: lkm_pin.KnotManipulator, path: np.ndarray, dt: float) -> np.ndarray:
    """Kinetic energy [J] at each row of a path traversed with rows dt apart."""
    dyn = dynamics_model(robot.loop)
    rates = robot.inverse_dynamics(path, dt).rates
    return np.array(
        [
            pin.computeKineticEnergy(
                dyn.model, dyn.data, robot.loop.to_pinocchio(q), dyn.tangent(v)
            )
            for q, v in zip(path, rates, strict=True)
        ]
    )


def exponents(base: np.ndarray, scaled: np.ndarray, floor: float) -> tuple[float, float, int]:
    """Min and max of log2(|scaled| / |base|) over entries with |base| above floor."""
    keep = np.abs(base) > floor
    values = np.log2(np.abs(scaled[keep]) / np.abs(base[keep]))
    return float(values.min()), float(values.max()), int((~keep).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("-o", "--output", default=str(ROOT / "docs" / "torques_demo_path.png"))
    args = parser.parse_args()
    start = time.perf_counter()
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")
    labels = list(robot.active)
    mass = robot.mass_properties()
    print(
        f"paper's trefoil, active {robot.active}: total {mass.total * 1e3:.2f} g, "
        f"moving {mass.moving * 1e3:.2f} g, centre of mass at home "
        f"{np.round(mass.centre_of_mass * 1e3, 3)} mm"
    )
    home = robot.gravity_torques()
    print(
        "holding torques at home [N m]: "
        + ", ".join(f"{x} {t:+.5f}" for x, t in zip(labels, home, strict=True))
    )

    # ------------------------------------------------------------ workspace sample
    Q, T, skipped = workspace_torques(robot, args.samples, args.seed)
    A = np.abs(T)
    print()
    print(
        f"{len(Q)} of {args.samples} seeded actives within +-0.5 rad (seed {args.seed}) "
        f"closed and regular; skipped: {skipped}"
    )
    print("| joint | largest abs holding torque [N m] | median [N m] |")
    print("| --- | --- | --- |")
    for k, label in enumerate(labels):
        print(f"| {label} | {A[:, k].max():.4f} | {np.median(A[:, k]):.4f} |")
    hardest = int(np.argmax(A.max(axis=0)))
    by_median = int(np.argmax(np.median(A, axis=0)))
    print(
        f"hardest worked: {labels[hardest]} (largest peak), {labels[by_median]} (largest median); "
        f"the largest joint in {np.bincount(A.argmax(axis=1), minlength=6).tolist()} "
        f"configurations per joint {labels}"
    )
    sigma = np.array([sigma_ratio(robot, q) for q in Q])
    for k, label in enumerate(labels):
        i = int(np.argmax(A[:, k]))
        print(
            f"  {label}: largest {A[i, k]:.4f} N m where sigma_min / sigma_max of J_p is "
            f"{sigma[i]:.4f}"
        )
    regular = sigma > 0.01
    print(
        f"over the {int(regular.sum())} configurations with sigma_min / sigma_max of J_p "
        "above 0.01: largest [N m] "
        + ", ".join(f"{x} {A[regular, k].max():.4f}" for k, x in enumerate(labels))
    )
    print(
        f"sigma_min / sigma_max of J_p over the sample: median {np.median(sigma):.3f}, "
        f"smallest {sigma.min():.4f}; correlation of log max|tau| with log sigma "
        f"{np.corrcoef(np.log(A.max(axis=1)), np.log(sigma))[0, 1]:.2f}"
    )
    peak_q = Q[int(np.argmax(A.max(axis=1)))]
    worst = potential_check(robot, np.vstack([Q[:5], peak_q]))
    print(
        "statics against dU/dq_a by central differences at 5 configurations and at the "
        f"largest torque's: {worst:.1e} (relative to the largest torque of each)"
    )

    # ------------------------------------------------------------ scaling
    probe = Q[:: max(1, len(Q) // 8)][:8]
    base = np.array([robot.gravity_torques(q) for q in probe])
    path = robot.track(robot.demo_path(200))
    dt = PATH_SECONDS / (len(path) - 1)
    base_id = robot.inverse_dynamics(path, dt).torques
    floor = 1e-3 * np.abs(base).max()
    floor_id = 1e-3 * np.abs(base_id).max()
    print()
    print(
        f"scaling, {len(probe)} configurations (statics) and the {len(path)}-row loop (dynamics):"
    )
    print(
        "| doubled | expected, statics | measured, statics | inertial part "
        "tau_ID - tau_g | inverse dynamics tau_ID |"
    )
    print("| --- | --- | --- | --- | --- |")
    base_g = np.array([robot.gravity_torques(q) for q in path])
    base_inertial = base_id - base_g
    floor_inertial = 1e-3 * np.abs(base_inertial).max()
    changes = {
        "length_unit": ({"length_unit": 2 * robot.loop.mass.length_unit}, 4),
        "density": ({"density": 2 * robot.loop.mass.density}, 1),
        "link_radius": ({"link_radius": 2 * robot.loop.link_radius}, 2),
    }
    for name, (options, expected) in changes.items():
        other = robot.replace(**options)
        scaled = np.array([other.gravity_torques(q) for q in probe])
        scaled_id = other.inverse_dynamics(path, dt).torques
        scaled_inertial = scaled_id - np.array([other.gravity_torques(q) for q in path])
        lo, hi, _ = exponents(base, scaled, floor)
        lo_id, hi_id, _ = exponents(base_id, scaled_id, floor_id)
        lo_in, hi_in, _ = exponents(base_inertial, scaled_inertial, floor_inertial)
        print(
            f"| {name} | {expected} | {lo:.12f} to {hi:.12f} | {lo_in:.6f} to {hi_in:.6f} "
            f"| {lo_id:.4f} to {hi_id:.4f} |"
        )
    kinetic = kinetic_energy(robot, path, dt)
    for name, (options, _) in changes.items():
        ratio = kinetic_energy(robot.replace(**options), path, dt)[1:-1] / kinetic[1:-1]
        values = np.log2(ratio)
        print(
            f"kinetic energy along the loop, {name} doubled: exponent "
            f"{values.min():.6f} to {values.max():.6f}"
        )

    # ------------------------------------------------------------ a free fall
    q0 = robot.solve_closure(np.full(len(labels), 0.05))
    try:
        fall = robot.simulate(q0, duration=1.0, dt=1e-3)
        stop = "ran the full 1 s"
    except lkm_pin.SimulationError as error:
        fall = error.simulation
        stop = f"stopped at t = {error.time:.3f} s ({error.reason.name}: {error.detail})"
    energy = fall.energy
    print()
    print(
        f"free fall from rest at actives 0.05 rad, dt 1 ms: {stop}; {len(fall)} rows, "
        f"largest closure error {fall.closure.max():.1e}, energy drift "
        f"{np.abs(energy - energy[0]).max():.1e} J of kinetic {fall.kinetic.max():.1e} J"
    )

    # ------------------------------------------------------------ the plot
    ids = robot.inverse_dynamics(path, dt)
    gravity = base_g
    times = np.arange(len(path)) * dt
    peak = np.abs(ids.torques).max(axis=0)
    print()
    print(
        f"along the demonstration loop in {PATH_SECONDS:g} s: peak |tau| [N m] "
        + ", ".join(f"{x} {p:.4f}" for x, p in zip(labels, peak, strict=True))
        + f"; largest |tau - tau_gravity| {np.abs(ids.torques - gravity).max():.2e} N m"
    )
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=120)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, label in enumerate(labels):
        ax.plot(times, ids.torques[:, k] * 1e3, color=colours[k], lw=1.6, label=f"joint {label}")
        ax.plot(times, gravity[:, k] * 1e3, color=colours[k], lw=1.0, ls="--")
    ax.plot([], [], color="0.4", ls="--", lw=1.0, label="gravity only")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("active joint torque [mN m]")
    ax.set_title(
        f"Trefoil LKM, demonstration loop in {PATH_SECONDS:g} s: inverse dynamics "
        "(solid), holding torques (dashed)",
        fontsize=9,
    )
    ax.axhline(0.0, color="0.8", lw=0.8, zorder=0)
    ax.grid(True, alpha=0.3)
    ax.legend(ncol=4, fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(args.output)
    print(f"wrote {args.output}; {time.perf_counter() - start:.1f} s in all")
    assert math.isfinite(float(peak.max()))


if __name__ == "__main__":
    main()
