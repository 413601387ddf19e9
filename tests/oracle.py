"""A short, readable reference of the closure solve and of path tracking, for the tests.

It uses Pinocchio's Python API and numpy only, on Pinocchio data of its own:
the residual is the weld's constraint position error from
``FrameAnchorConstraintModel.calc`` (Pinocchio's own), its derivative
``Jlog6(c1Mc2^-1) J_c`` with J_c from ``pin.getConstraintJacobian``, and the
step a plain damped Newton step (halved until the error shrinks). Tracking is
that Newton solve from the previous row, on paths fine enough to stay on one
branch. It is slow and has none of the engine's safeguards; the tests compare
the engine with it on well-conditioned cases, within stated tolerances.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import lkm_pin

#: Convergence of the reference Newton solve (normalised error).
ORACLE_TOLERANCE = 1e-12


class Oracle:
    """The closure residual and its Newton solve for one manipulator."""

    def __init__(self, robot: lkm_pin.KnotManipulator) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.weld = robot.weld
        self.weld_data = self.weld.createData()
        # Pinocchio's velocity index of each joint, loop order, from the model's joint names.
        self.columns = np.array(
            [self.model.joints[self.model.getJointId(f"joint_{x}")].idx_v for x in robot.labels]
        )
        self.joints = [self.model.joints[self.model.getJointId(f"joint_{x}")] for x in robot.labels]
        self.scale = robot.knot.scale

    def residual(self, q: np.ndarray) -> np.ndarray:
        """The weld's position error at loop angles q, (linear; angular)."""
        q_pin = pin.neutral(self.model)
        for angle, joint in zip(q, self.joints, strict=True):
            if joint.nq == 2:  # continuous: (cos, sin)
                q_pin[joint.idx_q : joint.idx_q + 2] = np.cos(angle), np.sin(angle)
            else:
                q_pin[joint.idx_q] = angle
        pin.computeJointJacobians(self.model, self.data, q_pin)
        self.weld.calc(self.model, self.data, self.weld_data)
        return np.array(self.weld_data.constraint_position_error)

    def normalised(self, error: np.ndarray) -> float:
        """|linear| / L + |angular| of an error (linear; angular)."""
        return float(np.linalg.norm(error[:3]) / self.scale + np.linalg.norm(error[3:]))

    def derivative(self, q: np.ndarray) -> np.ndarray:
        """D e / d q at q (6 x n, loop columns)."""
        self.residual(q)
        jc = pin.getConstraintJacobian(self.model, self.data, self.weld, self.weld_data)
        return pin.Jlog6(self.weld_data.c1Mc2.inverse()) @ jc[:, self.columns]

    def solve(self, active: np.ndarray, guess: np.ndarray, iterations: int = 100) -> np.ndarray:
        """Loop angles closing the loop with these actives, by damped Newton from guess."""
        q = np.array(guess, dtype=float)
        q[self.robot.active_columns] = active
        passive = self.robot.passive_columns
        error = self.residual(q)
        for _ in range(iterations + 1):
            if self.normalised(error) <= ORACLE_TOLERANCE:
                return q
            step = np.linalg.solve(self.derivative(q)[:, passive], -error)
            alpha = 1.0
            while alpha > 1e-6:
                trial = q.copy()
                trial[passive] += alpha * step
                trial_error = self.residual(trial)
                if self.normalised(trial_error) < self.normalised(error):
                    q, error = trial, trial_error
                    break
                alpha /= 2
            else:
                break
        raise RuntimeError(f"the reference solve did not converge ({self.normalised(error):.3g})")

    def start(self, active: np.ndarray) -> np.ndarray:
        """Home moved along its tangent by the actives (Eq. 10 at home): a guess for solve."""
        D = self.derivative(np.zeros(self.robot.n))
        q = np.zeros(self.robot.n)
        q[self.robot.active_columns] = active
        passive, act = self.robot.passive_columns, self.robot.active_columns
        q[passive] = -np.linalg.solve(D[:, passive], D[:, act] @ active)
        return q

    def track(self, path: np.ndarray, q_start: np.ndarray | None = None) -> np.ndarray:
        """Each row solved from the previous row's solution."""
        q = np.zeros(self.robot.n) if q_start is None else np.array(q_start, dtype=float)
        out = [q]
        for row in path[1:]:
            q = self.solve(row, q)
            out.append(q)
        return np.array(out)


def spread_guesses(count: int, seed: int) -> np.ndarray:
    """Well spread passive-angle guesses in [-pi, pi)^6: a scrambled Halton set."""
    primes = (2, 3, 5, 7, 11, 13)
    rng = np.random.default_rng(seed)
    shifts = rng.uniform(size=6)
    points = np.empty((count, 6))
    for d, base in enumerate(primes):
        for i in range(count):
            f, r, k = 1.0, 0.0, i + 1
            while k > 0:
                f /= base
                r += f * (k % base)
                k //= base
            points[i, d] = r
    return (np.mod(points + shifts, 1.0) - 0.5) * 2.0 * np.pi


def multistart_modes(
    robot: lkm_pin.KnotManipulator, active: np.ndarray, starts: int = 256, seed: int = 0
) -> list[np.ndarray]:
    """Closed configurations found by Newton from home and from spread passive guesses.

    A search, independent of the elimination of ``lkm_pin.analysis.modes``:
    each start runs the engine's damped Newton solve; converged solutions with
    a regular J_p are wrapped to [-pi, pi) and merged when within 1e-6 rad.
    """
    from lkm_pin.engine import engine_for

    engine = engine_for(robot.loop, robot.actuation)
    active = np.asarray(active, dtype=float)
    guesses = np.zeros((starts + 1, robot.n))
    guesses[1:, robot.passive_columns] = spread_guesses(starts, seed)
    found: list[np.ndarray] = []
    for guess in guesses:
        result = engine.solve(active, guess, 60)
        if not result.converged or not engine.regular(result):
            continue
        q = np.asarray(result.angles).copy()
        q[robot.passive_columns] = np.mod(q[robot.passive_columns] + np.pi, 2 * np.pi) - np.pi
        if any(np.abs(np.mod(q - m + np.pi, 2 * np.pi) - np.pi).max() <= 1e-6 for m in found):
            continue
        found.append(q)
    return found
