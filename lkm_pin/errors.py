"""Exceptions raised by lkm-pin.

Every error derives from :class:`LKMError` and keeps the offending values as
attributes, so that callers can react programmatically as well as read the
message. Errors about bad input also derive from :class:`ValueError`.
"""

from __future__ import annotations

from collections.abc import Sequence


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
