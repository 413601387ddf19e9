"""Exceptions raised by lkm-pin.

Every error derives from :class:`LKMError` and keeps the offending values as
attributes, so that callers can react programmatically as well as read the
message. Errors about bad input also derive from :class:`ValueError`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence


class StopReason(enum.Enum):
    """Why path tracking stopped: the kind of obstacle, for programs to act on."""

    SINGULARITY = "singularity"
    INTERFERENCE = "interference"
    JOINT_LIMIT = "joint limit"
    NO_CONVERGENCE = "no convergence"

    def __str__(self) -> str:
        return self.value


class LKMError(Exception):
    """Base class of every error raised by lkm-pin."""


class KnotGeometryError(LKMError, ValueError):
    """A lattice polygon is invalid (not on the lattice, degenerate, self-touching...).

    Attributes:
        where: The offending stick or vertex, in words ("stick 3 (D->E)").
        values: The values that were given.
    """

    def __init__(self, message: str, where: str = "", values: object = None) -> None:
        super().__init__(message)
        self.where = where
        self.values = values


class ClosureConditionError(KnotGeometryError):
    """Stick lengths for which a parametrised lattice knot does not close.

    Attributes:
        condition: The closure condition, as text ("a + c = 2 b").
        values: Mapping of the parameter names to the values given.
    """

    def __init__(self, message: str, condition: str, values: dict[str, float]) -> None:
        super().__init__(message, where="closure", values=values)
        self.condition = condition


class InputError(LKMError, ValueError):
    """A joint vector, rate vector or option has the wrong shape or value.

    Attributes:
        name: Name of the argument.
        value: The value given.
        expected: What would be valid, in words.
    """

    def __init__(self, name: str, value: object, expected: str) -> None:
        super().__init__(f"invalid {name}: got {value!r}; expected {expected}")
        self.name = name
        self.value = value
        self.expected = expected


class ActiveSetError(InputError):
    """An active joint set that is not a valid choice of joints."""


class SingularActiveSetError(LKMError, ValueError):
    """The passive-joint Jacobian J_p of an active set is singular.

    Attributes:
        active: The active set, as a string of joint labels.
        smallest_singular_value: Of the length-normalised J_p.
        admissible: Some active sets whose J_p is invertible at the same
            configuration (possibly empty if none was found).
    """

    def __init__(
        self, active: str, smallest_singular_value: float, admissible: Sequence[str]
    ) -> None:
        hint = (
            "admissible active sets here include " + ", ".join(admissible)
            if admissible
            else "no 6-joint complement is invertible at this configuration"
        )
        super().__init__(
            f"active set {active!r} is singular at this configuration: its passive "
            f"Jacobian J_p has smallest singular value {smallest_singular_value:.3g} "
            f"(relative to the largest, lengths normalised); {hint}"
        )
        self.active = active
        self.smallest_singular_value = smallest_singular_value
        self.admissible = tuple(admissible)


class NotClosedError(LKMError, ValueError):
    """A configuration does not satisfy the loop-closure constraint.

    Attributes:
        error_norm: Length-normalised norm of the 6D closure error.
        tolerance: The tolerance it exceeded.
    """

    def __init__(self, error_norm: float, tolerance: float) -> None:
        super().__init__(
            f"configuration does not close the loop: normalised closure error "
            f"{error_norm:.3g} exceeds {tolerance:.1g}; pass a closed configuration "
            "(home q = 0 always closes)"
        )
        self.error_norm = error_norm
        self.tolerance = tolerance


class URDFError(LKMError, ValueError):
    """A URDF file or string cannot be read as a lattice knot manipulator."""


class InterferenceError(LKMError, ValueError):
    """Two non-adjacent stick capsules touch at the home configuration.

    Attributes:
        links: The two links by name ("LA", "CD").
        clearance: Their capsule distance at home [length] (<= 0).
        largest_radius: The largest stick radius at which home is interference-free
            (its supremum: radii below it fit), 0.0 if no positive radius fits.
    """

    def __init__(
        self, links: tuple[str, str], clearance: float, radius: float, largest_radius: float
    ) -> None:
        fits = math.isfinite(largest_radius) and largest_radius > 0.0
        if fits:
            bound = (
                f"the largest radius that fits is {largest_radius:.6g} "
                f"(valid: 0 < link_radius < {largest_radius:.6g})"
            )
        elif largest_radius <= 0.0:
            bound = "no positive stick radius fits: their axes touch"
        else:
            bound = "no stick radius is known to fit"
        super().__init__(
            f"with stick radius {radius:g} links {links[0]} and {links[1]} already touch at "
            f"home (capsule distance {clearance:.4g}); {bound}"
        )
        self.links = links
        self.clearance = clearance
        self.largest_radius = float(largest_radius) if fits else 0.0


class ClosureError(LKMError):
    """The loop-closure solve failed or ended at a singular passive Jacobian.

    Attributes:
        reason: What went wrong, in words.
        iterations: Iterations used.
        error_norm: Norm of the 6D closure error reached (linear part in length units).
        smallest_singular_value: sigma_min / sigma_max of the length-normalised
            passive Jacobian at the last iterate.
    """

    def __init__(
        self,
        reason: str,
        iterations: int,
        error_norm: float,
        smallest_singular_value: float,
        configuration: object = None,
    ) -> None:
        super().__init__(
            f"loop closure failed: {reason} (after {iterations} iterations, closure error "
            f"{error_norm:.3g}, smallest singular value of J_p {smallest_singular_value:.3g})"
        )
        self.configuration = configuration
        self.reason = reason
        self.iterations = iterations
        self.error_norm = error_norm
        self.smallest_singular_value = smallest_singular_value


class BranchError(ClosureError):
    """No closed configuration on the branch of the start for the active angles asked for.

    The branch solve (:func:`lkm_pin.analysis.closure.solve_branch`) tracks the
    straight line of active angles from its start (home or the guess) to the
    angles asked for; this is raised when that tracking stops or cannot begin
    (``stop`` says why), or when the line is too long to track (``stop`` None).

    Attributes:
        stop: What stopped the tracking, a :class:`StopReason`, or None.
        detail: The cause in words ("sigma_min / sigma_max of J_p would fall to 9.2e-05").
        fraction: The share s of the line reached, 0 at the start and 1 at the
            angles asked for.
        smallest_singular_value: sigma_min / sigma_max of the normalised J_p at
            the furthest configuration reached.
        configuration: The furthest closed configuration reached, loop order.
        links: For a stop at an interference, the two links that would touch.
        reason: ``"<stop>: <detail>"`` (the detail alone without a stop).
    """

    def __init__(
        self,
        stop: StopReason | None,
        detail: str,
        fraction: float,
        smallest_singular_value: float,
        configuration: object,
        start: str = "home",
        links: tuple[str, str] | None = None,
    ) -> None:
        if stop is None:
            message = f"loop closure failed: {detail}"
        else:
            message = (
                f"loop closure failed: no closed configuration on the branch of {start}: "
                f"tracking the straight line of active angles from {start} stops at "
                f"s = {fraction:.4g} of it, {stop.value}: {detail} (smallest singular value of "
                f"J_p there {smallest_singular_value:.3g}; the furthest configuration reached "
                "is in .configuration)"
            )
        LKMError.__init__(self, message)
        self.stop = stop
        self.detail = detail
        self.fraction = fraction
        self.reason = detail if stop is None else f"{stop.value}: {detail}"
        self.iterations = 0
        self.error_norm = math.nan
        self.smallest_singular_value = smallest_singular_value
        self.configuration = configuration
        self.links = links


class TrackingError(LKMError):
    """Path tracking stopped before the end of the path.

    Attributes:
        reason: What stopped it, a :class:`StopReason`.
        detail: The cause in words ("sigma_min / sigma_max of J_p would fall to 9.2e-05").
        step: Index of the path row that could not be reached.
        smallest_singular_value: sigma_min / sigma_max of the normalised J_p at
            the nearest approach, ``last_configuration``.
        configurations: (step, n) configurations of the rows tracked so far, loop order.
        last_configuration: The furthest closed configuration reached (on the
            way from row step - 1 towards row step), loop order.
        links: For a stop at an interference, the two links that would touch.
    """

    def __init__(
        self,
        reason: StopReason,
        detail: str,
        step: int,
        smallest_singular_value: float,
        configurations: object,
        last_configuration: object,
        links: tuple[str, str] | None = None,
    ) -> None:
        super().__init__(
            f"tracking stopped before path row {step}: {reason.value}: {detail}; the furthest "
            f"configuration reached has smallest singular value of J_p "
            f"{smallest_singular_value:.3g} (rows tracked so far are in .configurations, the "
            "furthest point in .last_configuration)"
        )
        self.reason = reason
        self.detail = detail
        self.step = step
        self.smallest_singular_value = smallest_singular_value
        self.configurations = configurations
        self.last_configuration = last_configuration
        self.links = links


class SimulationError(LKMError):
    """A simulation stopped before its end, before a singularity, limit or interference.

    Attributes:
        reason: What stopped it, a :class:`StopReason`.
        detail: The cause in words.
        time: The simulated time of the last state accepted [s].
        smallest_singular_value: sigma_min / sigma_max of the normalised J_p there
            (nan if not measured).
        simulation: The :class:`~lkm_pin.analysis.dynamics.Simulation` up to there.
        links: For a stop at an interference, the two links that would touch.
    """

    def __init__(
        self,
        reason: StopReason,
        detail: str,
        time: float,
        smallest_singular_value: float,
        simulation: object,
        links: tuple[str, str] | None = None,
    ) -> None:
        super().__init__(
            f"simulation stopped at t = {time:.6g} s: {reason.value}: {detail} (the states "
            "simulated so far are in .simulation)"
        )
        self.reason = reason
        self.detail = detail
        self.time = time
        self.smallest_singular_value = smallest_singular_value
        self.simulation = simulation
        self.links = links


class ViewerError(LKMError):
    """The Meshcat server or the browser could not be started or reached."""


class SweepError(LKMError):
    """A sweep of active sets stopped by a failed task: a worker died, a cluster went away.

    Attributes:
        partial: The :class:`~lkm_pin.analysis.actuation.Ranking` of the sets
            finished (also in the sweep's output file, if it has one).
    """

    def __init__(self, message: str, partial: object) -> None:
        super().__init__(message)
        self.partial = partial


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during a long computation, with what was finished before it.

    A :class:`KeyboardInterrupt`, so that code which stops on Ctrl-C still
    stops; code that wants the partial result catches this class.

    Attributes:
        done: Items finished (tracked path rows, workspace samples).
        total: Items asked for.
        partial: The result of the finished items: the (done, n) configurations
            of a track, the :class:`~lkm_pin.analysis.workspace.WorkspaceResult`
            of the samples finished.
    """

    def __init__(self, what: str, done: int, total: int, partial: object) -> None:
        super().__init__(f"interrupted after {done} of {total} {what}")
        self.what = what
        self.done = done
        self.total = total
        self.partial = partial
