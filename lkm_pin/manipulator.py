"""The closed-loop manipulator: one object for the user, delegating to the layers below.

:class:`KnotManipulator` is a thin facade over a :class:`~lkm_pin.model.LoopModel`
(the Pinocchio model, weld and capsules, built once from URDF text) and an
:class:`~lkm_pin.model.Actuation` (which joints are active). Every method is
one operation of :mod:`lkm_pin.analysis` with the facade's loop model and
actuation filled in; it holds no logic of its own beyond the constructor's
choice of defaults.

Conventions: q[i] is the rotation of link i+1 relative to link i about joint
i's home axis [rad], in loop order, home q = 0; 6-vectors are in the paper's
order (angular; linear), expressed in the fixed frame at joint A.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .analysis import (
    closure,
    dynamics,
    interference,
    kinematics,
    modes,
    singularity,
    velocity,
    workspace,
)
from .analysis.closure import ClosureResult
from .analysis.dynamics import InverseDynamics, MassProperties, Simulation, Torque
from .analysis.interference import Clearance
from .analysis.modes import ModeSet, PathModes
from .analysis.singularity import SingularityReport
from .analysis.velocity import Mobility
from .analysis.workspace import WorkspaceResult
from .errors import InputError, InterferenceError, URDFError
from .files import write_text
from .inputs import (
    LOOP_CONSTRAINTS,
    JointSpec,
    LimitSpec,
    as_real_array,
    check_configuration,
    check_link_index,
    check_positive,
    nearest_joints,
    parse_active,
    parse_joint,
    parse_limits,
)
from .knots import LatticeKnot
from .model import CLOSURE_TOLERANCE, Actuation, LoopModel, default_cut
from .model.mass import DEFAULT_DENSITY, DEFAULT_LENGTH_UNIT, JointMassSpec, MassModel
from .model.mjcf import build_mjcf
from .screws import Twist

#: Default stick radius as a fraction of the shortest stick.
DEFAULT_RADIUS_FRACTION = 0.05

_MASS_OPTIONS = frozenset(("length_unit", "density", "joint_masses", "payload", "payload_point"))


class KnotManipulator:
    """A lattice knot read as a spatial closed chain of revolute joints.

    Args:
        knot: The lattice knot (at least 7 sticks, so that it can move).
        active: The n - 6 active joints: a string of labels ("ABCJKL" or
            "A B C J K L"), or a sequence of labels or loop indices. Default:
            the joints nearest the fixed link on either side (ABCJKL for the
            trefoil with link 0 fixed), or the first admissible set if those
            leave J_p singular.
        fixed_link: Index of the fixed link (link k runs from joint k-1 to joint k).
        end_effector_link: Index of the end-effector link (default: the link
            opposite the fixed one, link 6 of the trefoil).
        cut: The joint at which the loop is cut for the URDF tree (label or
            index; default: the joint n/2 - 1 after the fixed link, joint F of
            the trefoil, which splits the loop into two equal branches).
        joint_limits: None (all unlimited), one (lower, upper) pair for every
            joint, a mapping label -> (lower, upper), or an (n, 2) array [rad].
        link_radius: Stick radius [length]; default 5 % of the shortest stick, or half
            the largest radius at which home is interference-free if that is smaller.
        joint_radius: Joint sphere radius [length]; default twice the stick radius.
        length_unit: Metres per knot unit, for the dynamics (default 0.001: the
            paper's trefoil measures 150 mm).
        density: Stick density [kg/m^3] (default 2700, aluminium).
        joint_masses: Point masses at the joints [kg] (actuators): one for every
            joint, a mapping label -> kg, or one per joint in loop order.
        payload: A point mass on the end-effector link [kg].
        payload_point: Where it sits, fixed frame at home [length]; default the
            midpoint of the end-effector link's stick.

    Attributes:
        loop: The :class:`~lkm_pin.model.LoopModel` (Pinocchio model, weld, capsules).
        actuation: The :class:`~lkm_pin.model.Actuation` (active and passive joints).
    """

    loop: LoopModel
    actuation: Actuation

    def __init__(
        self,
        knot: LatticeKnot,
        active: str | Sequence[JointSpec] | None = None,
        fixed_link: int = 0,
        end_effector_link: int | None = None,
        *,
        cut: JointSpec | None = None,
        joint_limits: LimitSpec = None,
        link_radius: float | None = None,
        joint_radius: float | None = None,
        length_unit: float = DEFAULT_LENGTH_UNIT,
        density: float = DEFAULT_DENSITY,
        joint_masses: JointMassSpec = None,
        payload: float = 0.0,
        payload_point: ArrayLike | None = None,
    ) -> None:
        if not isinstance(knot, LatticeKnot):
            raise InputError("knot", knot, "a LatticeKnot (for example lkm_pin.trefoil())")
        n = knot.n
        if n < LOOP_CONSTRAINTS + 1:
            raise InputError(
                "knot",
                knot,
                f"a lattice knot with at least {LOOP_CONSTRAINTS + 1} sticks "
                f"(a closed loop of n revolute joints has n - 6 degrees of freedom; got n = {n})",
            )
        fixed = check_link_index(fixed_link, n, "fixed_link")
        ee = check_link_index(
            (fixed + n // 2) % n if end_effector_link is None else end_effector_link,
            n,
            "end_effector_link",
        )
        if ee == fixed:
            raise InputError(
                "end_effector_link", end_effector_link, f"a link other than the fixed link {fixed}"
            )
        cut_index = default_cut(n, fixed) if cut is None else parse_joint(knot.labels, cut, "cut")
        radius = (
            DEFAULT_RADIUS_FRACTION * float(knot.lengths.min())
            if link_radius is None
            else link_radius
        )
        check_positive("link_radius", radius)
        sphere = 2.0 * radius if joint_radius is None else joint_radius
        check_positive("joint_radius", sphere)
        mass = MassModel.of(
            knot.labels,
            length_unit=length_unit,
            density=density,
            joint_masses=joint_masses,
            payload=payload,
            payload_point=payload_point,  # type: ignore[arg-type]
        )
        limits = parse_limits(knot.labels, joint_limits)
        chosen = None if active is None else parse_active(knot.labels, active)

        def build(radius: float, sphere: float) -> LoopModel:
            return LoopModel.from_knot(
                knot,
                cut=cut_index,
                fixed_link=fixed,
                end_effector_link=ee,
                limits=limits,
                link_radius=float(radius),
                joint_radius=float(sphere),
                mass=mass,
                active=chosen or nearest_joints(n, fixed),
            )

        try:
            loop = build(radius, sphere)
        except InterferenceError as exc:
            if link_radius is not None:
                raise
            # The default radius does not fit this knot: take half of the largest that does.
            radius = 0.5 * exc.largest_radius
            loop = build(radius, 2.0 * radius if joint_radius is None else sphere)
        self.loop = loop
        self.actuation = Actuation(
            knot.labels, chosen if chosen is not None else velocity.default_active_set(loop)
        )

    # ------------------------------------------------------------------ URDF edges

    @classmethod
    def from_urdf(cls, urdf_text: str) -> KnotManipulator:
        """Rebuild a manipulator from URDF text written by :meth:`to_urdf`.

        Raises:
            URDFError: If the text is not such a URDF.
        """
        loop, active = LoopModel.from_urdf(urdf_text)
        try:
            indices = parse_active(loop.labels, list(active))
        except InputError as exc:
            raise URDFError(f"the URDF is not a valid manipulator: {exc}") from None
        return cls._of(loop, Actuation(loop.labels, indices))

    @classmethod
    def _of(cls, loop: LoopModel, actuation: Actuation) -> KnotManipulator:
        robot = cls.__new__(cls)
        robot.loop, robot.actuation = loop, actuation
        return robot

    @property
    def urdf(self) -> str:
        """The URDF text of this manipulator (emitted from the loop model and actuation)."""
        return self.to_urdf()

    def to_urdf(self, cut: JointSpec | None = None) -> str:
        """The URDF text; with ``cut``, the same manipulator cut at another joint."""
        index = None if cut is None else parse_joint(self.labels, cut, "cut")
        return self.loop.to_urdf(self.actuation.active, index)

    def save_urdf(self, path: str | Path, cut: JointSpec | None = None) -> Path:
        """Write :meth:`to_urdf` to a file (whole or not at all) and return its path."""
        if not isinstance(path, (str, Path)):
            raise InputError("path", path, "a file path (str or pathlib.Path)")
        return write_text(path, self.to_urdf(cut))

    def to_mjcf(
        self,
        *,
        timestep: float = 1e-3,
        gravity: ArrayLike | None = None,
        integrator: str = "RK4",
    ) -> str:
        """MJCF text of the closed loop in SI (the weld native, adjacent contacts excluded).

        See :mod:`lkm_pin.model.mjcf`; MuJoCo and Pinocchio's MJCF parser read it.
        """
        return build_mjcf(
            self.loop,
            self.actuation.active,
            timestep=timestep,
            gravity=dynamics.check_gravity(gravity),
            integrator=integrator,
        )

    def save_mjcf(self, path: str | Path, **options: object) -> Path:
        """Write :meth:`to_mjcf` to a file (whole or not at all) and return its path."""
        if not isinstance(path, (str, Path)):
            raise InputError("path", path, "a file path (str or pathlib.Path)")
        return write_text(path, self.to_mjcf(**options))  # type: ignore[arg-type]

    # ------------------------------------------------------------------ options

    def set_active(self, active: str | Sequence[JointSpec]) -> None:
        """Choose the n - 6 active joints (see the class docstring for the forms accepted)."""
        self.actuation = Actuation(self.labels, parse_active(self.labels, active))

    def replace(self, **options: object) -> KnotManipulator:
        """The same knot with some options changed (the constructor's keyword arguments).

        Changing only ``active``, ``joint_limits``, ``link_radius``,
        ``joint_radius`` or the mass options (``length_unit``, ``density``,
        ``joint_masses``, ``payload``, ``payload_point``) reuses the loop model (no URDF is
        emitted or parsed); ``fixed_link``, ``end_effector_link`` or ``cut``
        make a new one. None means what it means to the constructor:
        ``joint_limits=None`` removes every limit, and ``active``, ``link_radius``
        or ``joint_radius`` None take the constructor's default (a new loop model).
        """
        current: dict[str, object] = {
            "active": self.active,
            "fixed_link": self.fixed_link,
            "end_effector_link": self.end_effector_link,
            "cut": self.cut,
            "joint_limits": self.joint_limits,
            "link_radius": self.link_radius,
            "joint_radius": self.joint_radius,
            "length_unit": self.loop.mass.length_unit,
            "density": self.loop.mass.density,
            "joint_masses": self.loop.mass.joint_masses,
            "payload": self.loop.mass.payload,
            "payload_point": self.loop.mass.payload_point,
        }
        unknown = set(options) - set(current)
        if unknown:
            raise InputError("options", sorted(unknown), f"some of {sorted(current)}")
        defaults = {key for key, value in options.items() if value is None} - {
            "joint_limits",
            "joint_masses",
            "payload_point",
        }
        if {"fixed_link", "end_effector_link", "cut"} & set(options) or defaults:
            current.update(options)
            return KnotManipulator(self.knot, **current)  # type: ignore[arg-type]
        loop = self.loop.replace(
            limits=(
                parse_limits(self.labels, options["joint_limits"])  # type: ignore[arg-type]
                if "joint_limits" in options
                else None
            ),
            link_radius=options.get("link_radius"),  # type: ignore[arg-type]
            joint_radius=options.get("joint_radius"),  # type: ignore[arg-type]
            mass=MassModel.of(
                self.labels,
                **{key: options.get(key, current[key]) for key in _MASS_OPTIONS},  # type: ignore[arg-type]
            )
            if _MASS_OPTIONS & set(options)
            else None,
        )
        active = options.get("active")
        actuation = (
            self.actuation
            if active is None
            else Actuation(self.labels, parse_active(self.labels, active))  # type: ignore[arg-type]
        )
        return KnotManipulator._of(loop, actuation)

    # ------------------------------------------------------------------ properties

    @property
    def knot(self) -> LatticeKnot:
        """The lattice knot."""
        return self.loop.knot

    @property
    def model(self) -> pin.Model:
        """Pinocchio model of the open tree (the loop model's; do not modify)."""
        return self.loop.model

    @property
    def weld(self) -> pin.FrameAnchorConstraintModel:
        """The closure weld, a 6D ``pin.FrameAnchorConstraintModel``."""
        return self.loop.weld

    @property
    def n(self) -> int:
        """Number of joints (= links)."""
        return self.loop.n

    @property
    def labels(self) -> tuple[str, ...]:
        """Joint labels in loop order."""
        return self.loop.labels

    @property
    def fixed_link(self) -> int:
        """Index of the fixed link."""
        return self.loop.fixed_link

    @property
    def end_effector_link(self) -> int:
        """Index of the end-effector link."""
        return self.loop.end_effector_link

    @property
    def cut(self) -> str:
        """Label of the joint at which the URDF tree is cut."""
        return self.labels[self.loop.cut]

    @property
    def active(self) -> str:
        """The active set as a string of labels, e.g. "ABCJKL"."""
        return self.actuation.name

    @property
    def active_indices(self) -> tuple[int, ...]:
        """Loop indices of the active joints, ascending."""
        return self.actuation.active

    @property
    def passive_indices(self) -> tuple[int, ...]:
        """Loop indices of the passive joints, ascending."""
        return self.actuation.passive

    @property
    def active_columns(self) -> NDArray[np.intp]:
        """The active indices as a read-only array: ``J[:, robot.active_columns]`` is J_a."""
        return self.actuation.active_columns

    @property
    def passive_columns(self) -> NDArray[np.intp]:
        """The passive indices as a read-only array: ``J[:, robot.passive_columns]`` is J_p."""
        return self.actuation.passive_columns

    @property
    def joint_limits(self) -> NDArray[np.float64]:
        """(n, 2) lower and upper joint limits in loop order [rad]; +-inf where unlimited."""
        return self.loop.limits.copy()

    @property
    def link_radius(self) -> float:
        """Stick radius of the collision and visual cylinders [length]."""
        return self.loop.link_radius

    @property
    def joint_radius(self) -> float:
        """Radius of the joint spheres [length]."""
        return self.loop.joint_radius

    @property
    def mass(self) -> MassModel:
        """The mass model: length unit, stick density, joint masses, payload."""
        return self.loop.mass

    def mass_properties(self) -> MassProperties:
        """Each link's mass [kg], the total and the centre of mass at home (SI)."""
        return dynamics.mass_properties(self.loop)

    @property
    def joint_ids(self) -> tuple[int, ...]:
        """Pinocchio joint ids in loop order."""
        return self.loop.joint_ids

    @property
    def reversed_joints(self) -> tuple[bool, ...]:
        """Per joint in loop order: whether its URDF joint runs backward (axis -s)."""
        return self.loop.reversed

    @property
    def end_effector_frame(self) -> int:
        """Pinocchio frame id of the end-effector link."""
        return self.loop.end_effector_frame

    def to_pinocchio(self, q: ArrayLike | None = None) -> NDArray[np.float64]:
        """Pinocchio configuration vector (tree order, cos/sin for continuous joints)."""
        return self.loop.to_pinocchio(check_configuration(q, self.labels))

    def from_pinocchio(self, q_pin: ArrayLike) -> NDArray[np.float64]:
        """Loop-order angles from a Pinocchio configuration (continuous joints in (-pi, pi])."""
        qp = as_real_array(q_pin)
        if qp.shape != (self.model.nq,) or not np.isfinite(qp).all():
            raise InputError(
                "q_pin", q_pin, f"a finite Pinocchio configuration of size {self.model.nq}"
            )
        return self.loop.from_pinocchio(qp)

    # ------------------------------------------------------------------ kinematics

    def closure_error(self, q: ArrayLike | None = None) -> NDArray[np.float64]:
        """6D closure error log6(c1Mc2) in the weld frame, ordered (angular; linear)."""
        return velocity.compute_closure_error(self.loop, self.actuation, q)

    def closure_error_norm(self, q: ArrayLike | None = None) -> float:
        """|angular error| + |linear error| / (longest stick): unit-free."""
        return velocity.compute_closure_error_norm(self.loop, self.actuation, q)

    def closure_error_jacobian(self, q: ArrayLike | None = None) -> NDArray[np.float64]:
        """Exact derivative of :meth:`closure_error` (rows (angular; linear), loop columns)."""
        return velocity.compute_closure_error_jacobian(self.loop, self.actuation, q)

    def is_closed(self, q: ArrayLike | None = None) -> bool:
        """Whether q satisfies the loop closure to ``CLOSURE_TOLERANCE``."""
        return self.closure_error_norm(q) <= CLOSURE_TOLERANCE

    def joint_positions(self, q: ArrayLike | None = None) -> NDArray[np.float64]:
        """(n, 3) positions of the joints in loop order [length] (the vertices at home)."""
        return kinematics.compute_joint_positions(self.loop, self.actuation, q)

    def end_effector_placement(self, q: ArrayLike | None = None) -> pin.SE3:
        """Placement oMe of the end-effector link frame in the fixed frame."""
        return kinematics.compute_end_effector_placement(self.loop, self.actuation, q)

    def clearance(self, q: ArrayLike | None = None) -> Clearance:
        """Smallest distance between non-adjacent stick capsules, and the pair."""
        return interference.compute_clearance(self.loop, self.actuation, q)

    def limit_violations(self, q: ArrayLike) -> list[str]:
        """Joints of q (loop order) outside their limits, as "D=1.2 not in [-0.5, 1]"."""
        return closure.limit_violations(self.loop, check_configuration(q, self.labels))

    # ------------------------------------------------------------------ velocity

    def loop_jacobian(
        self, q: ArrayLike | None = None, check_closed: bool = True
    ) -> NDArray[np.float64]:
        """6 x n loop Jacobian in the paper's convention (Eq. 7)."""
        return velocity.compute_loop_jacobian(self.loop, self.actuation, q, check_closed)

    def passive_rates(
        self, active_rates: ArrayLike, q: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Passive joint rates from the active ones (Eq. 10), ascending loop order [rad/s].

        A (k, n - 6) batch of rates with (k, n) configurations gives (k, 6).
        """
        return velocity.compute_passive_rates(self.loop, self.actuation, active_rates, q)

    def joint_rates(
        self, active_rates: ArrayLike, q: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """All n joint rates in loop order [rad/s] (a (k, n) batch for (k, n - 6) rates)."""
        return velocity.compute_joint_rates(self.loop, self.actuation, active_rates, q)

    def end_effector_twist(self, active_rates: ArrayLike, q: ArrayLike | None = None) -> Twist:
        """Twist of the end-effector link relative to the fixed link (Eq. 15)."""
        return velocity.compute_end_effector_twist(self.loop, self.actuation, active_rates, q)

    def end_effector_twists(
        self, active_rates: ArrayLike, q: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """(k, 6) twists (w; v_O) for (k, n - 6) active rates at (k, n) configurations."""
        return velocity.compute_end_effector_twists(self.loop, self.actuation, active_rates, q)

    def mobility(self, q: ArrayLike | None = None) -> Mobility:
        """(grubler, instantaneous) mobility."""
        return velocity.compute_mobility(self.loop, self.actuation, q)

    def admissible_active_sets(
        self, q: ArrayLike | None = None, limit: int | None = None
    ) -> list[str]:
        """Every active set whose J_p is invertible at the closed q (lexicographic order)."""
        return velocity.admissible_active_sets(self.loop, self.actuation, q, limit)

    def count_admissible_active_sets(
        self, q: ArrayLike | None = None, samples: int = velocity.COUNT_SAMPLES, seed: int = 0
    ) -> velocity.AdmissibleCount:
        """How many active sets are admissible at q: exact, or estimated for large knots."""
        return velocity.count_admissible_active_sets(self.loop, self.actuation, q, samples, seed)

    def singularity(self, q: ArrayLike | None = None) -> SingularityReport:
        """Singular values of J_p and of the loop Jacobian at q."""
        return singularity.compute_singularity(self.loop, self.actuation, q)

    # ------------------------------------------------------------------ finite motion

    def solve_closure(
        self,
        active_angles: ArrayLike,
        q_guess: ArrayLike | None = None,
        branch: str = "guess",
        check_interference: bool = False,
    ) -> NDArray[np.float64]:
        """All joint angles closing the loop for these active angles.

        By default the closed configuration on the branch through q_guess
        (home when omitted): the one that tracking the straight line of active
        angles from the guess's to these reaches (``branch="any"``: the nearest
        solution Newton finds). A (k, n - 6) batch gives (k, n). See
        :func:`lkm_pin.analysis.closure.solve_closure`, and
        :func:`~lkm_pin.analysis.closure.solve_branch` for the full result
        (iterations, singular values, whether continuation was needed).
        """
        return closure.solve_closure(
            self.loop, self.actuation, active_angles, q_guess, branch, check_interference
        )

    def assembly_modes(self, active_angles: ArrayLike) -> ModeSet:
        """Every real closed configuration for these active angles, certified complete.

        See :mod:`lkm_pin.analysis.modes` (an elimination to a generalized
        eigenvalue problem; ``.complete`` says whether every check passed).
        """
        return modes.assembly_modes(self.loop, self.actuation, active_angles)

    def path_modes(self, configurations: ArrayLike, near: float = 0.25) -> PathModes:
        """Stable mode labels along a tracked path, and where it passes near two modes meeting."""
        return modes.path_modes(self.loop, self.actuation, configurations, near)

    def track(
        self,
        active_path: ArrayLike,
        q_start: ArrayLike | None = None,
        check_interference: bool = True,
        progress: Callable[[int, int], None] | None = None,
    ) -> NDArray[np.float64]:
        """(T, n) configurations along a path of active angles, on one branch."""
        return closure.track(
            self.loop, self.actuation, active_path, q_start, check_interference, progress
        )

    def demo_path(self, rows: int = 200) -> NDArray[np.float64]:
        """A closed loop of active motion from home and back (see ``closure.demo_path``)."""
        return closure.demo_path(self.actuation, rows)

    def line_path(
        self, target: ArrayLike, rows: int = 200, start: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Active angles on the straight line from start (default home) to target."""
        return closure.line_path(self.actuation, target, rows, start)

    def sample_workspace(
        self,
        n: int,
        active_range: float | ArrayLike,
        limits: LimitSpec = None,
        seed: int = 0,
        executor: Executor | None = None,
        check_interference: bool = True,
        progress: bool | Callable[[int, int], None] | None = None,
    ) -> WorkspaceResult:
        """Sample the end-effector workspace (see :mod:`lkm_pin.analysis.workspace`).

        ``limits`` takes any form the constructor's ``joint_limits`` does.
        """
        table = None if limits is None else parse_limits(self.labels, limits)
        return workspace.sample(
            self.loop,
            self.actuation,
            n,
            active_range,
            table,
            seed,
            executor,
            check_interference,
            progress,
        )

    # ------------------------------------------------------------------ dynamics

    def gravity_torques(
        self, q: ArrayLike | None = None, gravity: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Active torques [N m] that hold closed q still (see :mod:`lkm_pin.analysis.dynamics`)."""
        return dynamics.gravity_torques(self.loop, self.actuation, q, gravity)

    def inverse_dynamics(
        self,
        q: ArrayLike,
        dt: float | None = None,
        *,
        rates: ArrayLike | None = None,
        accelerations: ArrayLike | None = None,
        gravity: ArrayLike | None = None,
    ) -> InverseDynamics:
        """Active torques and weld wrench along a path (rows dt apart, or with rates)."""
        return dynamics.inverse_dynamics(
            self.loop,
            self.actuation,
            q,
            dt,
            rates=rates,
            accelerations=accelerations,
            gravity=gravity,
        )

    def simulate(
        self,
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
        """Forward dynamics from a closed configuration (see :func:`lkm_pin.dynamics.simulate`)."""
        return dynamics.simulate(
            self.loop,
            self.actuation,
            q0,
            v0,
            torque,
            duration,
            dt,
            gravity=gravity,
            check_interference=check_interference,
            progress=progress,
        )

    def __repr__(self) -> str:
        return (
            f"KnotManipulator(knot={self.knot.name or 'lattice knot'!r}, n={self.n}, "
            f"active={self.active!r}, fixed_link={self.fixed_link}, "
            f"end_effector_link={self.end_effector_link}, cut={self.cut!r})"
        )


def load_urdf(path: str | Path) -> KnotManipulator:
    """Load a closed-loop knot manipulator from a URDF file written by lkm-pin.

    Raises:
        URDFError: If the file cannot be read or has no lkm closure element.
    """
    if not isinstance(path, (str, Path)):
        raise URDFError(f"expected a file path, got {path!r}")
    try:
        text = Path(path).read_text()
    except UnicodeDecodeError:
        raise URDFError(f"{str(path)!r} is not a text (URDF) file") from None
    except OSError as exc:
        raise URDFError(f"cannot read URDF file {str(path)!r}: {exc.strerror}") from None
    return KnotManipulator.from_urdf(text)


__all__ = ["ClosureResult", "KnotManipulator", "load_urdf"]
