"""The closed-loop manipulator: a Pinocchio model parsed from the knot's URDF.

:class:`KnotManipulator` turns a :class:`~lkm_pin.lattice.LatticeKnot` into URDF
text (:mod:`lkm_pin.urdf`), parses that text with Pinocchio, and holds the loop
closure as a ``pin.FrameAnchorConstraintModel`` (a 6D weld). It also owns the
maps between loop order (joints A, B, C, ... as in the paper) and Pinocchio's
tree order, which depends on the cut. The analyses live in
:mod:`lkm_pin.velocity`; the methods here delegate to them.

Conventions: q[i] is the rotation of link i+1 relative to link i about joint
i's home axis [rad], in loop order, home q = 0; 6-vectors are in the paper's
order (angular; linear), expressed in the fixed frame at joint A.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .errors import (
    ActiveSetError,
    InputError,
    InterferenceError,
    KnotGeometryError,
    LKMError,
    URDFError,
)
from .lattice import GEOMETRY_TOLERANCE, LatticeKnot
from .screws import swap_halves
from .urdf import (
    TreeLayout,
    build_urdf,
    default_cut,
    ghost_name,
    link_name,
    read_loop,
)

if TYPE_CHECKING:
    from .closure import ClosureProblem, SingularityReport
    from .interference import Clearance, InterferenceModel
    from .screws import Twist
    from .velocity import Mobility

#: Normalised closure error below which a configuration counts as closed.
CLOSURE_TOLERANCE = 1e-8

#: Default stick radius as a fraction of the shortest stick.
DEFAULT_RADIUS_FRACTION = 0.05

#: Largest deviation of a URDF joint axis from its sticks' normal accepted on loading.
AXIS_TOLERANCE = 1e-9

#: Degrees of freedom removed by closing one spatial loop.
LOOP_CONSTRAINTS = 6

JointSpec = str | int
LimitSpec = tuple[float, float] | Mapping[str, tuple[float, float]] | ArrayLike | None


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
        density: Stick density for the inertias [mass/length^3].

    Attributes:
        knot: The lattice knot.
        urdf: The URDF text the model was parsed from.
        model: Pinocchio model of the open tree.
        data: Pinocchio data.
        constraint_model: The closure weld, ``pin.FrameAnchorConstraintModel``.
        constraint_data: Its data.
        active_columns: Loop indices of the active joints (read-only array,
            ascending): ``J[:, robot.active_columns]`` is J_a.
        passive_columns: Same for the passive joints: J_p.
    """

    knot: LatticeKnot
    urdf: str
    model: pin.Model
    data: pin.Data
    constraint_model: pin.FrameAnchorConstraintModel
    constraint_data: pin.FrameAnchorConstraintData
    active_columns: NDArray[np.intp]
    passive_columns: NDArray[np.intp]
    _closure_problem: ClosureProblem | None
    interference: InterferenceModel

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
        density: float = 1.0,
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
        fixed = _link_index(fixed_link, n, "fixed_link")
        ee = _link_index(
            (fixed + n // 2) % n if end_effector_link is None else end_effector_link,
            n,
            "end_effector_link",
        )
        if ee == fixed:
            raise InputError(
                "end_effector_link", end_effector_link, f"a link other than the fixed link {fixed}"
            )
        cut_index = default_cut(n, fixed) if cut is None else parse_joint(knot, cut, "cut")
        shortest = float(knot.lengths.min())
        radius = DEFAULT_RADIUS_FRACTION * shortest if link_radius is None else link_radius
        _check_positive("link_radius", radius)
        sphere = 2.0 * radius if joint_radius is None else joint_radius
        _check_positive("joint_radius", sphere)
        _check_positive("density", density)
        limits = parse_limits(knot, joint_limits)
        with np.errstate(over="ignore", under="ignore"):
            r, length = np.float64(radius), np.float64(knot.scale)
            mass = np.float64(density) * np.pi * r * r * length
            inertia = mass * (3.0 * r * r + length * length)
        if not (np.isfinite(inertia) and mass > 0.0 and inertia > 0.0):
            raise InputError(
                "density, link_radius",
                (density, radius),
                "values for which stick masses and inertias are finite and non-zero",
            )
        if active is None:
            active_indices: tuple[int, ...] = ()
        else:
            active_indices = parse_active(knot, active)

        def emit(radius: float, sphere: float) -> str:
            return build_urdf(
                knot,
                cut=cut_index,
                fixed_link=fixed,
                end_effector_link=ee,
                active=active_indices or _nearest_joints(n, fixed),
                joint_limits=limits,
                link_radius=float(radius),
                joint_radius=float(sphere),
                density=float(density),
            )

        try:
            self._load(emit(radius, sphere))
        except InterferenceError as exc:
            if link_radius is not None:
                raise
            # The default radius does not fit this knot: take half of the largest that does.
            radius = 0.5 * exc.largest_radius
            self._load(emit(radius, 2.0 * radius if joint_radius is None else sphere))
        if not np.allclose(
            self.knot.vertices, knot.vertices, rtol=0.0, atol=GEOMETRY_TOLERANCE * knot.scale
        ):
            raise LKMError("internal error: the URDF does not reproduce the knot's vertices")
        if active is None:
            from .velocity import default_active_set

            chosen = default_active_set(self)
            if chosen != self._active:
                self.set_active(chosen)

    # ------------------------------------------------------------------ loading

    @classmethod
    def from_urdf(cls, urdf_text: str) -> KnotManipulator:
        """Rebuild a manipulator from URDF text written by :meth:`to_urdf`.

        The Pinocchio model is parsed from the text, the closure weld and the
        loop order come from its ``<lkm:loop>`` element, and the lattice knot
        is read off the model's home joint placements.

        Raises:
            URDFError: If the text is not such a URDF.
        """
        if isinstance(urdf_text, bytes):
            urdf_text = urdf_text.decode()
        if not isinstance(urdf_text, str):
            raise URDFError(f"expected URDF text (str or bytes), got {type(urdf_text).__name__}")
        robot = cls.__new__(cls)
        robot._load(urdf_text)
        return robot

    def _load(self, urdf_text: str) -> None:
        spec = read_loop(urdf_text)
        try:
            model = pin.buildModelFromXML(urdf_text)
        except (RuntimeError, ValueError) as exc:
            raise URDFError(f"Pinocchio cannot parse the URDF: {exc}") from None
        n = len(spec.labels)
        joint_ids = []
        for name in spec.joint_names:
            if not model.existJointName(name):
                raise URDFError(f"the <lkm:loop> element names joint {name!r}, not in the URDF")
            joint_ids.append(model.getJointId(name))
        if model.njoints - 1 != n:
            raise URDFError(f"the URDF has {model.njoints - 1} joints but its <lkm:loop> lists {n}")
        data = model.createData()
        q0 = pin.neutral(model)
        pin.forwardKinematics(model, data, q0)
        vertices = np.array([data.oMi[j].translation for j in joint_ids])
        # Forward kinematics adds rounding of order 1e-16 L; lattice coordinates
        # are relative to joint A, and a coordinate that small is zero.
        vertices = vertices - vertices[0]
        size = float(np.abs(vertices).max()) if np.isfinite(vertices).all() else math.inf
        vertices[np.abs(vertices) <= GEOMETRY_TOLERANCE * size] = 0.0
        urdf_axes = []
        for i, j in enumerate(joint_ids):
            subspace = np.asarray(data.joints[j].S).reshape(6, -1)[3:6, 0]
            axis = data.oMi[j].rotation @ subspace
            urdf_axes.append(-axis if spec.reversed[i] else axis)
        try:
            knot = LatticeKnot(vertices=vertices, labels=spec.labels, name=spec.knot_name)
        except KnotGeometryError as exc:
            raise URDFError(f"the URDF's joints do not form a valid lattice knot: {exc}") from None
        if not np.allclose(np.array(urdf_axes), knot.home_axes, atol=AXIS_TOLERANCE):
            bad = int(np.argmax(np.abs(np.array(urdf_axes) - knot.home_axes).max(axis=1)))
            raise URDFError(
                f"joint {spec.labels[bad]}'s URDF axis {urdf_axes[bad].round(12).tolist()} is not "
                f"the home axis {knot.home_axes[bad].tolist()} of its two sticks"
                + (" (reversed joints carry minus the home axis)" if spec.reversed[bad] else "")
            )
        if spec.cut not in knot.labels:
            raise URDFError(f"the <lkm:loop> cut joint {spec.cut!r} is not one of {knot.labels}")
        cut = knot.index(spec.cut)
        try:
            fixed = _link_index(spec.fixed_link, n, "fixed_link")
            ee = _link_index(spec.end_effector_link, n, "end_effector_link")
            for name, value in (
                ("link_radius", spec.link_radius),
                ("joint_radius", spec.joint_radius),
                ("density", spec.density),
            ):
                _check_positive(name, value)
        except InputError as exc:
            raise URDFError(f"the <lkm:loop> element is invalid: {exc}") from None
        if ee == fixed:
            raise URDFError(f"the <lkm:loop> end-effector link {ee} is the fixed link")
        layout = TreeLayout(n, fixed, cut)
        closed = layout.closed_link
        if spec.weld_type != "6D" or (spec.frame1.link, spec.frame2.link) != (
            ghost_name(closed),
            link_name(closed),
        ):
            raise URDFError(
                f"the closure weld must be type 6D between {ghost_name(closed)!r} and "
                f"{link_name(closed)!r} (cut at {spec.cut}); got type {spec.weld_type!r} between "
                f"{spec.frame1.link!r} and {spec.frame2.link!r}"
            )
        if tuple(layout.is_reversed(i) for i in range(n)) != spec.reversed:
            raise URDFError("the <lkm:loop> element's reversed flags do not match its cut")

        frames = []
        for side in (spec.frame1, spec.frame2):
            if not model.existFrame(side.link):
                raise URDFError(f"the closure weld names link {side.link!r}, not in the URDF")
            frame = model.frames[model.getFrameId(side.link)]
            offset = pin.SE3(pin.rpy.rpyToMatrix(side.rpy), side.xyz)
            frames.append((frame.parentJoint, frame.placement * offset))
        constraint_model = pin.FrameAnchorConstraintModel(
            model, frames[0][0], frames[0][1], frames[1][0], frames[1][1]
        )
        constraint_model.name = "loop_closure"
        ee_name = link_name(spec.end_effector_link)
        if not model.existFrame(ee_name):
            raise URDFError(f"the end-effector link {ee_name!r} is not in the URDF")

        self.knot = knot
        self.urdf = urdf_text
        self.model = model
        self.data = data
        self.constraint_model = constraint_model
        self.constraint_data = constraint_model.createData()
        self._spec = spec
        self._layout = layout
        self._fixed_link = spec.fixed_link
        self._end_effector_link = spec.end_effector_link
        self._ee_frame = model.getFrameId(ee_name)
        self._joint_ids = tuple(int(j) for j in joint_ids)
        self._idx_v = np.array([model.joints[j].idx_v for j in joint_ids])
        self._idx_v.setflags(write=False)
        nqs = np.array([model.joints[j].nq for j in joint_ids])
        idx_q = np.array([model.joints[j].idx_q for j in joint_ids])
        self._revolute = np.flatnonzero(nqs == 1)
        self._continuous = np.flatnonzero(nqs == 2)
        self._idx_q_revolute = idx_q[self._revolute]
        self._idx_q_cos = idx_q[self._continuous]
        self._q_template = q0.copy()
        lower = np.full(n, -math.inf)
        upper = np.full(n, math.inf)
        lower[self._revolute] = model.lowerPositionLimit[self._idx_q_revolute]
        upper[self._revolute] = model.upperPositionLimit[self._idx_q_revolute]
        self._limits = np.column_stack((lower, upper))
        try:
            for i in range(n):
                _bounds(self._limits[i], f"joint {knot.labels[i]}'s limits")
            active = parse_active(knot, spec.active)
        except InputError as exc:
            raise URDFError(f"the URDF is not a valid manipulator: {exc}") from None
        self._set_active(active)
        home_error = self.closure_error_norm()
        if not home_error <= CLOSURE_TOLERANCE:
            raise URDFError(
                f"the closure weld does not close at home (normalised error {home_error:.3g} > "
                f"{CLOSURE_TOLERANCE:g}): its two frames are not the same placement"
            )
        from .interference import InterferenceModel

        self.interference = InterferenceModel(self)
        home = self.clearance()
        if home.touching:
            raise InterferenceError(
                home.names, home.distance, self.link_radius, self.link_radius + 0.5 * home.distance
            )

    # ------------------------------------------------------------------ properties

    @property
    def n(self) -> int:
        """Number of joints (= links)."""
        return self.knot.n

    @property
    def labels(self) -> tuple[str, ...]:
        """Joint labels in loop order."""
        return self.knot.labels

    @property
    def fixed_link(self) -> int:
        """Index of the fixed link."""
        return self._fixed_link

    @property
    def end_effector_link(self) -> int:
        """Index of the end-effector link."""
        return self._end_effector_link

    @property
    def cut(self) -> str:
        """Label of the joint at which the URDF tree is cut."""
        return self.labels[self._layout.cut]

    @property
    def active_indices(self) -> tuple[int, ...]:
        """Loop indices of the active joints, ascending."""
        return self._active

    @property
    def passive_indices(self) -> tuple[int, ...]:
        """Loop indices of the passive joints, ascending."""
        return self._passive

    @property
    def active(self) -> str:
        """The active set as a string of labels, e.g. "ABCJKL"."""
        return format_joint_set(self.knot, self._active)

    @property
    def joint_limits(self) -> NDArray[np.float64]:
        """(n, 2) lower and upper joint limits in loop order [rad]; +-inf where unlimited."""
        return self._limits.copy()

    @property
    def link_radius(self) -> float:
        """Stick radius of the collision and visual cylinders [length]."""
        return self._spec.link_radius

    @property
    def joint_radius(self) -> float:
        """Radius of the joint spheres [length]."""
        return self._spec.joint_radius

    @property
    def joint_names(self) -> tuple[str, ...]:
        """URDF joint names in loop order."""
        return self._spec.joint_names

    @property
    def reversed_joints(self) -> tuple[bool, ...]:
        """Per joint in loop order: whether its URDF joint runs backward (axis -s)."""
        return self._spec.reversed

    @property
    def joint_ids(self) -> tuple[int, ...]:
        """Pinocchio joint ids in loop order."""
        return self._joint_ids

    @property
    def end_effector_frame(self) -> int:
        """Pinocchio frame id of the end-effector link."""
        return int(self._ee_frame)

    def set_active(self, active: str | Sequence[JointSpec]) -> None:
        """Choose the n - 6 active joints (see the class docstring for the forms accepted).

        The URDF text is re-emitted so that it records the new set (the model
        does not change: actuation is not part of the kinematics).
        """
        self._set_active(parse_active(self.knot, active))
        self.urdf = self._emit(self._layout.cut)

    def _set_active(self, indices: tuple[int, ...]) -> None:
        self._closure_problem = None  # solver cache of lkm_pin.closure, per active set
        self._active = indices
        self._passive = tuple(i for i in range(self.n) if i not in indices)
        self.active_columns = np.array(self._active)
        self.passive_columns = np.array(self._passive)
        self.active_columns.setflags(write=False)
        self.passive_columns.setflags(write=False)

    # ------------------------------------------------------------------ index maps

    def neutral(self) -> NDArray[np.float64]:
        """The home configuration, q = 0 in loop order."""
        return np.zeros(self.n)

    def check_configuration(self, q: ArrayLike | None) -> NDArray[np.float64]:
        """Validate a loop-order configuration (None means home) and return it as an array."""
        if q is None:
            return np.zeros(self.n)
        arr = as_real_array(q)
        if arr.shape != (self.n,) or not np.isfinite(arr).all():
            raise InputError(
                "q", q, f"{self.n} finite joint angles in loop order {''.join(self.labels)} [rad]"
            )
        return arr

    def to_pinocchio(self, q: ArrayLike | None = None) -> NDArray[np.float64]:
        """Pinocchio configuration vector (tree order, cos/sin for continuous joints)."""
        angles = self.check_configuration(q)
        q_pin = self._q_template.copy()
        q_pin[self._idx_q_revolute] = angles[self._revolute]
        continuous = angles[self._continuous]
        q_pin[self._idx_q_cos] = np.cos(continuous)
        q_pin[self._idx_q_cos + 1] = np.sin(continuous)
        return q_pin

    def from_pinocchio(self, q_pin: ArrayLike) -> NDArray[np.float64]:
        """Loop-order angles from a Pinocchio configuration (continuous joints in (-pi, pi])."""
        qp = np.asarray(q_pin, dtype=float)
        if qp.shape != (self.model.nq,):
            raise InputError("q_pin", q_pin, f"a Pinocchio configuration of size {self.model.nq}")
        angles = np.empty(self.n)
        angles[self._revolute] = qp[self._idx_q_revolute]
        angles[self._continuous] = np.arctan2(qp[self._idx_q_cos + 1], qp[self._idx_q_cos])
        return angles

    def velocity_columns(self) -> NDArray[np.intp]:
        """Pinocchio velocity index of each joint in loop order (read-only).

        ``J[:, robot.velocity_columns()]`` reorders the columns of a 6 x nv
        Pinocchio Jacobian into loop order.
        """
        return self._idx_v

    # ------------------------------------------------------------------ kinematics

    def update_kinematics(self, q: ArrayLike | None = None) -> None:
        """Run forward kinematics, joint Jacobians and the constraint at q (loop order)."""
        q_pin = self.to_pinocchio(q)
        pin.computeJointJacobians(self.model, self.data, q_pin)
        pin.updateFramePlacements(self.model, self.data)
        self.constraint_model.calc(self.model, self.data, self.constraint_data)

    def closure_error(self, q: ArrayLike | None = None) -> NDArray[np.float64]:
        """6D closure error log6(c1Mc2) in the weld frame, ordered (angular; linear).

        Zero exactly when the ghost of the cut link coincides with the real link.
        """
        self.update_kinematics(q)
        return swap_halves(np.array(self.constraint_data.constraint_position_error))

    def closure_error_norm(self, q: ArrayLike | None = None) -> float:
        """|angular error| + |linear error| / (longest stick): unit-free."""
        self.update_kinematics(q)
        return self.current_closure_error_norm()

    def current_closure_error_norm(self) -> float:
        """:meth:`closure_error_norm` of the kinematics last computed in ``data``."""
        err = self.constraint_data.constraint_position_error  # (linear; angular)
        return float(np.linalg.norm(err[:3]) / self.knot.scale + np.linalg.norm(err[3:]))

    def check_active_vector(
        self, values: ArrayLike, name: str, what: str, unit: str
    ) -> NDArray[np.float64]:
        """Values as one finite number per active joint, or an InputError saying so."""
        count = len(self._active)
        if (
            type(values) is np.ndarray
            and values.dtype == np.float64
            and values.shape == (count,)
            and np.isfinite(values).all()
        ):
            return values
        array = as_real_array(values)
        if array.shape != (count,) or not np.isfinite(array).all():
            raise InputError(
                name,
                values,
                f"{count} finite {what} for the active joints {self.active} in loop order [{unit}]",
            )
        return array

    def is_closed(self, q: ArrayLike | None = None) -> bool:
        """Whether q satisfies the loop closure to :data:`CLOSURE_TOLERANCE`."""
        return self.closure_error_norm(q) <= CLOSURE_TOLERANCE

    def clearance(self, q: ArrayLike | None = None) -> Clearance:
        """Smallest distance between non-adjacent stick capsules, and the pair.

        See :mod:`lkm_pin.interference`.
        """
        from .interference import compute_clearance

        return compute_clearance(self, q)

    def limit_violations(self, q: ArrayLike) -> list[str]:
        """Joints of q (loop order) outside their limits, as "D=1.2 not in [-0.5, 1]"."""
        angles = self.check_configuration(q)
        low, high = self._limits[:, 0], self._limits[:, 1]
        bad = np.flatnonzero((angles < low) | (angles > high))
        return [f"{self.labels[i]}={angles[i]:.6g} not in [{low[i]:g}, {high[i]:g}]" for i in bad]

    def end_effector_placement(self, q: ArrayLike | None = None) -> pin.SE3:
        """Placement oMe of the end-effector link frame in the fixed frame."""
        self.update_kinematics(q)
        return pin.SE3(self.data.oMf[self._ee_frame])

    def joint_positions(self, q: ArrayLike | None = None) -> NDArray[np.float64]:
        """(n, 3) positions of the joints in loop order [length] (the vertices at home)."""
        self.update_kinematics(q)
        return np.array([self.data.oMi[j].translation for j in self._joint_ids])

    # ------------------------------------------------------------------ analyses

    def loop_jacobian(
        self, q: ArrayLike | None = None, check_closed: bool = True
    ) -> NDArray[np.float64]:
        """6 x n loop Jacobian in the paper's convention (Eq. 7).

        See :func:`lkm_pin.velocity.compute_loop_jacobian`.
        """
        from .velocity import compute_loop_jacobian

        return compute_loop_jacobian(self, q, check_closed)

    def passive_rates(
        self, active_rates: ArrayLike, q: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Passive joint rates from the active ones (Eq. 10), ascending loop order [rad/s]."""
        from .velocity import compute_passive_rates

        return compute_passive_rates(self, active_rates, q)

    def joint_rates(
        self, active_rates: ArrayLike, q: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """All n joint rates in loop order [rad/s]."""
        from .velocity import compute_joint_rates

        return compute_joint_rates(self, active_rates, q)

    def end_effector_twist(self, active_rates: ArrayLike, q: ArrayLike | None = None) -> Twist:
        """Twist of the end-effector link relative to the fixed link (Eq. 15)."""
        from .velocity import compute_end_effector_twist

        return compute_end_effector_twist(self, active_rates, q)

    def mobility(self, q: ArrayLike | None = None) -> Mobility:
        """(grubler, instantaneous) mobility; see :func:`lkm_pin.velocity.compute_mobility`."""
        from .velocity import compute_mobility

        return compute_mobility(self, q)

    # ------------------------------------------------------------------ finite motion

    def solve_closure(
        self, active_angles: ArrayLike, q_guess: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """All joint angles closing the loop for these active angles.

        See :func:`lkm_pin.closure.solve`.
        """
        return closure.solve_angles(self, active_angles, q_guess)

    def assembly_modes(
        self, active_angles: ArrayLike, starts: int = 256, seed: int = 0, within_limits: bool = True
    ) -> list[NDArray[np.float64]]:
        """Distinct closed configurations for these active angles.

        See :func:`lkm_pin.closure.assembly_modes`.
        """
        from .closure import assembly_modes

        modes = assembly_modes(self, active_angles, starts, seed, within_limits)
        return [mode.q for mode in modes]

    def track(
        self,
        active_path: ArrayLike,
        q_start: ArrayLike | None = None,
        check_interference: bool = True,
    ) -> NDArray[np.float64]:
        """(T, n) configurations along a path of active angles.

        See :func:`lkm_pin.closure.track`.
        """
        from .closure import track

        return track(self, active_path, q_start, check_interference=check_interference)

    def singularity(self, q: ArrayLike | None = None) -> SingularityReport:
        """Singular values of J_p and of the loop Jacobian at q.

        See :func:`lkm_pin.closure.compute_singularity`.
        """
        from .closure import compute_singularity

        return compute_singularity(self, q)

    # ------------------------------------------------------------------ URDF

    def replace(self, **options: object) -> KnotManipulator:
        """The same knot as a new manipulator with some options changed.

        Accepts the keyword arguments of the constructor (active, fixed_link,
        end_effector_link, cut, joint_limits, link_radius, joint_radius, density).
        """
        current: dict[str, object] = {
            "active": self.active,
            "fixed_link": self._fixed_link,
            "end_effector_link": self._end_effector_link,
            "cut": self.cut,
            "joint_limits": self._limits,
            "link_radius": self._spec.link_radius,
            "joint_radius": self._spec.joint_radius,
            "density": self._spec.density,
        }
        unknown = set(options) - set(current)
        if unknown:
            raise InputError("options", sorted(unknown), f"some of {sorted(current)}")
        current.update(options)
        return KnotManipulator(self.knot, **current)  # type: ignore[arg-type]

    def to_urdf(self, cut: JointSpec | None = None) -> str:
        """The URDF text; with ``cut``, the same manipulator cut at another joint."""
        if cut is None or parse_joint(self.knot, cut, "cut") == self._layout.cut:
            return self.urdf
        return self._emit(parse_joint(self.knot, cut, "cut"))

    def _emit(self, cut: int) -> str:
        return build_urdf(
            self.knot,
            cut=cut,
            fixed_link=self._fixed_link,
            end_effector_link=self._end_effector_link,
            active=self._active,
            joint_limits=self._limits,
            link_radius=self._spec.link_radius,
            joint_radius=self._spec.joint_radius,
            density=self._spec.density,
        )

    def save_urdf(self, path: str | Path, cut: JointSpec | None = None) -> Path:
        """Write :meth:`to_urdf` to a file and return its path."""
        target = Path(path)
        try:
            target.write_text(self.to_urdf(cut))
        except OSError as exc:
            raise InputError("path", str(path), f"a writable file path ({exc.strerror})") from None
        return target

    def __repr__(self) -> str:
        return (
            f"KnotManipulator(knot={self.knot.name or 'lattice knot'!r}, n={self.n}, "
            f"active={self.active!r}, fixed_link={self._fixed_link}, "
            f"end_effector_link={self._end_effector_link}, cut={self.cut!r})"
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


# ---------------------------------------------------------------------- parsing helpers


def as_real_array(value: object) -> NDArray[np.float64]:
    """Value as a float array, or an empty array if it is not an array of real numbers.

    Strings, booleans, complex numbers and ragged sequences come back empty,
    so that the caller's shape check rejects them with its own message.
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        return np.full(0, np.nan)
    if raw.dtype.kind not in "iuf":
        return np.full(0, np.nan)
    return np.asarray(raw, dtype=float)


def format_joint_set(knot: LatticeKnot, indices: Iterable[int]) -> str:
    """Labels of a joint set as one string ("ABCJKL"; space-separated for long labels)."""
    labels = [knot.labels[i] for i in sorted(indices)]
    return "".join(labels) if all(len(x) == 1 for x in knot.labels) else " ".join(labels)


def parse_joint(knot: LatticeKnot, joint: JointSpec, name: str) -> int:
    """Loop index of a joint given by label or index."""
    if isinstance(joint, (int, np.integer)) and not isinstance(joint, bool):
        if 0 <= int(joint) < knot.n:
            return int(joint)
    elif isinstance(joint, str) and joint in knot.labels:
        return knot.labels.index(joint)
    raise InputError(
        name, joint, f"a joint label in {''.join(knot.labels)} or an index 0..{knot.n - 1}"
    )


def parse_active(knot: LatticeKnot, active: str | Sequence[JointSpec]) -> tuple[int, ...]:
    """Loop indices (ascending) of an active set given as labels or indices.

    Raises:
        ActiveSetError: Unknown or repeated joints, or not exactly n - 6 of them.
    """
    n = knot.n
    expected = f"{n - LOOP_CONSTRAINTS} distinct joints out of {''.join(knot.labels)}"
    if isinstance(active, str):
        text = active.replace(",", " ")
        items: list[JointSpec] = list(text.split()) if " " in text.strip() else list(text.strip())
        if not all(len(x) == 1 for x in knot.labels) and " " not in text.strip():
            items = [text.strip()]
    else:
        try:
            items = list(active)
        except TypeError:
            raise ActiveSetError("active", active, expected) from None
    indices = []
    for item in items:
        try:
            indices.append(parse_joint(knot, item, "active"))
        except InputError:
            raise ActiveSetError("active", active, f"{expected} (unknown joint {item!r})") from None
    if len(set(indices)) != len(indices) or len(indices) != n - LOOP_CONSTRAINTS:
        raise ActiveSetError("active", active, expected)
    return tuple(sorted(indices))


def parse_limits(knot: LatticeKnot, limits: LimitSpec) -> NDArray[np.float64]:
    """(n, 2) joint limits in loop order from the accepted forms (see KnotManipulator)."""
    n = knot.n
    table = np.tile([-math.inf, math.inf], (n, 1))
    if limits is None:
        return table
    if isinstance(limits, Mapping):
        for label, bounds in limits.items():
            table[parse_joint(knot, label, "joint_limits")] = _bounds(
                bounds, f"joint_limits[{label!r}]"
            )
        return table
    arr = as_real_array(limits)
    if arr.shape == (2,):
        table[:] = _bounds(arr, "joint_limits")
        return table
    if arr.shape == (n, 2):
        for i in range(n):
            table[i] = _bounds(arr[i], f"joint_limits[{i}] (joint {knot.labels[i]})")
        return table
    raise InputError(
        "joint_limits",
        limits,
        f"None, a (lower, upper) pair, a mapping label -> "
        f"(lower, upper) or an ({n}, 2) array [rad]",
    )


def _bounds(bounds: ArrayLike, name: str) -> NDArray[np.float64]:
    arr = as_real_array(bounds)
    unlimited = arr.shape == (2,) and arr[0] == -math.inf and arr[1] == math.inf
    if arr.shape != (2,) or not (
        unlimited or (np.all(np.isfinite(arr)) and arr[0] <= 0.0 <= arr[1] and arr[0] < arr[1])
    ):
        raise InputError(
            name,
            bounds,
            "(lower, upper) [rad], finite with lower <= 0 <= upper and "
            "lower < upper (home q = 0 must be inside), or (-inf, inf) for unlimited",
        )
    return arr


def _link_index(link: int, n: int, name: str) -> int:
    if isinstance(link, (int, np.integer)) and not isinstance(link, bool) and 0 <= int(link) < n:
        return int(link)
    raise InputError(name, link, f"a link index 0..{n - 1}")


def _check_positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not (
        isinstance(value, (int, float, np.floating, np.integer))
        and math.isfinite(value)
        and value > 0
    ):
        raise InputError(name, value, "a positive finite number")


def _nearest_joints(n: int, fixed_link: int) -> tuple[int, ...]:
    """The n - 6 joints nearest the fixed link, alternating sides (ABCJKL for the trefoil)."""
    count = n - LOOP_CONSTRAINTS
    forward = [(fixed_link + t) % n for t in range((count + 1) // 2)]
    backward = [(fixed_link - 1 - t) % n for t in range(count // 2)]
    return tuple(sorted(forward + backward))


# At the end: lkm_pin.closure imports this module.
from . import closure  # noqa: E402
