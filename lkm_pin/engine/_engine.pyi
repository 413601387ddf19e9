"""Type stubs of the compiled engine (lkm_pin/engine/bindings/*.cpp)."""

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

PINOCCHIO_VERSION: str

class Settings:
    tolerance: float
    rounding_floor: float
    max_iterations: int
    armijo: float
    min_step: float
    singular_tolerance: float
    closure_tolerance: float
    corrector_iterations: int
    chord_iterations: int
    chord_contraction: float
    max_joint_step: float
    reach_safety: float
    remeasure_turn: float
    predicted_share: float
    clearance_margin: float
    max_halvings: int
    track_singular_tolerance: float
    near_singular: float
    correction_ratio: float
    absolute_step: float
    tie_tolerance: float
    branch_reach: float
    branch_residual: float
    continuation_step: float
    max_line: float
    def __init__(self) -> None: ...

class SolveStatus(int):
    CONVERGED: SolveStatus
    BUDGET: SolveStatus
    STAGNATED: SolveStatus
    SINGULAR: SolveStatus

class StopReason(int):
    NONE: StopReason
    SINGULARITY: StopReason
    INTERFERENCE: StopReason
    JOINT_LIMIT: StopReason
    NO_CONVERGENCE: StopReason

class StopCause(int):
    NONE: StopCause
    SIGMA: StopCause
    DETERMINANT: StopCause
    CLEARANCE: StopCause
    LIMIT: StopCause
    CORRECTOR: StopCause
    JOINT_STEP: StopCause
    BRANCH: StopCause

class VelocityStatus(int):
    OK: VelocityStatus
    NOT_CLOSED: VelocityStatus
    SINGULAR: VelocityStatus
    NOT_FINITE: VelocityStatus
    values: dict[int, VelocityStatus]

class VelocityResult:
    values: NDArray[np.float64]
    status: VelocityStatus
    sigma: float
    closure_norm: float
    ok: bool

class BatchResult:
    values: NDArray[np.float64]
    status: NDArray[np.int32]
    sigma: NDArray[np.float64]
    closure_norm: NDArray[np.float64]

class LoopJacobian:
    jacobian: NDArray[np.float64]
    closure_norm: float

class Placements:
    joint_positions: NDArray[np.float64]
    end_effector: NDArray[np.float64]

class BatchSolution:
    configurations: NDArray[np.float64]
    status: NDArray[np.int32]
    iterations: NDArray[np.int32]

class Clearance:
    distance: float
    pair: int
    link1: int
    link2: int

class ModeResult:
    configurations: NDArray[np.float64]
    error_norm: NDArray[np.float64]
    sigma: NDArray[np.float64]
    clearance: NDArray[np.float64]
    link1: NDArray[np.int32]
    link2: NDArray[np.int32]
    iterations: NDArray[np.int32]
    complex_count: int
    real_eigenvalues: int
    merged: int
    complete: bool
    problem: str
    first: int
    reversed: bool
    attempts: int

class SolveResult:
    angles: NDArray[np.float64]
    iterations: int
    error_norm: float
    normalised_error: float
    status: SolveStatus
    sigma_bound: float
    passive_matrix: NDArray[np.float64]
    converged: bool

class TrackResult:
    configurations: NDArray[np.float64]
    rows: int
    reason: StopReason
    cause: StopCause
    inner: StopCause
    value: float
    inner_value: float
    joint: int
    joint_value: float
    clearance: Clearance
    last_configuration: NDArray[np.float64]
    sigma: float
    stopped: bool

class BranchPath(int):
    NEWTON: BranchPath
    CONTINUATION: BranchPath
    STOPPED: BranchPath
    NOT_CLOSED: BranchPath
    TOO_LONG: BranchPath

class BranchResult:
    path: BranchPath
    solve: SolveResult
    track: TrackResult
    tracked: bool
    start: NDArray[np.float64]
    line: float
    fraction: float
    fast_tried: bool
    fast_iterations: int
    residual: float
    det_same: bool
    ok: bool

class BranchBatch:
    configurations: NDArray[np.float64]
    path: NDArray[np.int32]
    ok: NDArray[np.int32]
    first_failure: int
    failure: BranchResult

class Tracker:
    start_sigma: float
    start_clearance: Clearance
    angles: NDArray[np.float64]
    def run(self, path: NDArray[np.float64], first: int, last: int) -> TrackResult: ...

class Engine:
    settings: Settings
    raw_tolerance: float
    def __init__(
        self,
        model: pin.Model,
        weld: pin.FrameAnchorConstraintModel,
        geometry: pin.GeometryModel,
        joint_ids: list[int],
        capsule_links: list[int],
        end_effector_frame: int,
        length_scale: float,
        limits: NDArray[np.float64],
        active: list[int],
        settings: Settings,
    ) -> None: ...
    def closure_error(self, angles: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def closure_norm(self, angles: NDArray[np.float64]) -> float: ...
    def loop_jacobian(self, angles: NDArray[np.float64]) -> LoopJacobian: ...
    def closure_error_jacobian(self, angles: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def joint_rates(
        self, angles: NDArray[np.float64], active_rates: NDArray[np.float64]
    ) -> VelocityResult: ...
    def end_effector_twist(
        self, angles: NDArray[np.float64], active_rates: NDArray[np.float64]
    ) -> VelocityResult: ...
    def joint_rates_batch(self, Q: NDArray[np.float64], R: NDArray[np.float64]) -> BatchResult: ...
    def end_effector_twist_batch(
        self, Q: NDArray[np.float64], R: NDArray[np.float64]
    ) -> BatchResult: ...
    def solve(
        self, actives: NDArray[np.float64], guess: NDArray[np.float64] | None, max_iterations: int
    ) -> SolveResult: ...
    def close(self, actives: NDArray[np.float64]) -> NDArray[np.float64] | None: ...
    def solve_batch(self, A: NDArray[np.float64], max_iterations: int) -> BatchSolution: ...
    def regular(self, result: SolveResult) -> bool: ...
    def solve_branch(
        self,
        actives: NDArray[np.float64],
        guess: NDArray[np.float64] | None,
        check_interference: bool,
    ) -> BranchResult: ...
    def close_on_branch(
        self, actives: NDArray[np.float64]
    ) -> NDArray[np.float64] | BranchResult: ...
    def solve_branch_batch(
        self,
        actives: NDArray[np.float64],
        guess: NDArray[np.float64] | None,
        check_interference: bool,
    ) -> BranchBatch: ...
    def clearance(self, angles: NDArray[np.float64]) -> Clearance: ...
    def distances(self, angles: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def placements(self, angles: NDArray[np.float64]) -> Placements: ...
    def primitive_times(self, angles: NDArray[np.float64], count: int) -> dict[str, Any]: ...
    def assembly_modes(self, actives: NDArray[np.float64]) -> ModeResult: ...
    def simulate(
        self,
        dynamics: Dynamics,
        q0: NDArray[np.float64],
        v0: NDArray[np.float64],
        columns: list[int],
        constant: NDArray[np.float64],
        law: Any,
        t0: float,
        dt: float,
        steps: int,
        check_interference: bool,
        switch_below: float,
        singular_sigma: float,
        stage_iterations: int,
    ) -> SimChunk: ...
    def inverse_rows(
        self,
        dynamics: Dynamics,
        Q: NDArray[np.float64],
        V: NDArray[np.float64],
        A: NDArray[np.float64],
    ) -> InverseRows: ...
    def accelerations(
        self,
        dynamics: Dynamics,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        tau: NDArray[np.float64],
    ) -> NDArray[np.float64]: ...

def tracker(engine: Engine, start: NDArray[np.float64], check_interference: bool) -> Tracker: ...

class Dynamics:
    def __init__(
        self, model: Any, weld: Any, accuracy: float, mu: float, max_iterations: int
    ) -> None: ...

class SimStatus(int):
    DONE: SimStatus
    CHART: SimStatus
    SINGULARITY: SimStatus
    NO_CONVERGENCE: SimStatus
    JOINT_LIMIT: SimStatus
    INTERFERENCE: SimStatus

class SimChunk:
    rows: int
    Q: NDArray[np.float64]
    V: NDArray[np.float64]
    T: NDArray[np.float64]
    kinetic: NDArray[np.float64]
    potential: NDArray[np.float64]
    closure: NDArray[np.float64]
    clearance: Clearance
    status: SimStatus
    sigma: float
    value: float
    joint: int

class InverseRows:
    status: NDArray[np.int32]
    sigma: NDArray[np.float64]
    closure_norm: NDArray[np.float64]
    torques: NDArray[np.float64]
    force: NDArray[np.float64]
    moment: NDArray[np.float64]

def neutral_kinematics(
    model: pin.Model,
) -> tuple[list[pin.SE3], NDArray[np.float64]]: ...
def neutral_clearance(
    model: pin.Model,
    geometry: pin.GeometryModel,
    capsule_links: list[int],
    length_scale: float,
    tie_tolerance: float,
) -> Clearance: ...
