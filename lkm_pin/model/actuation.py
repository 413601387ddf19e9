"""The actuation: which joints are driven, and the column split of the loop Jacobian.

With the loop Jacobian J (6 x n, loop order) split into the columns of the
active and the passive joints (Eq. 9), ``J[:, actuation.active_columns]`` is
J_a and ``J[:, actuation.passive_columns]`` is J_p. An actuation is a small
immutable value: choosing another active set changes nothing in the loop model.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ..errors import ActiveSetError
from ..inputs import LOOP_CONSTRAINTS, format_joint_set


@dataclass(frozen=True)
class Actuation:
    """The n - 6 active joints of an n-joint loop.

    Attributes:
        labels: All joint labels in loop order.
        active: Loop indices of the active joints, ascending.
    """

    labels: tuple[str, ...]
    active: tuple[int, ...]

    def __post_init__(self) -> None:
        n = len(self.labels)
        try:
            active = tuple(int(i) for i in self.active if int(i) == i)
        except (TypeError, ValueError):
            active = ()
        if (
            len(active) != len(self.active)
            or len(active) != n - LOOP_CONSTRAINTS
            or len(set(active)) != len(active)
            or list(active) != sorted(active)
            or not all(0 <= i < n for i in active)
        ):
            raise ActiveSetError(
                "active",
                self.active,
                f"{n - LOOP_CONSTRAINTS} distinct joint indices 0..{n - 1}, ascending "
                "(lkm_pin.inputs.parse_active reads labels)",
            )
        object.__setattr__(self, "active", active)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.labels)

    @cached_property
    def passive(self) -> tuple[int, ...]:
        """Loop indices of the six passive joints, ascending."""
        return tuple(i for i in range(self.n) if i not in self.active)

    @cached_property
    def active_columns(self) -> NDArray[np.intp]:
        """The active indices as a read-only array (the columns of J_a)."""
        columns = np.array(self.active, dtype=np.intp)
        columns.setflags(write=False)
        return columns

    @cached_property
    def passive_columns(self) -> NDArray[np.intp]:
        """The passive indices as a read-only array (the columns of J_p)."""
        columns = np.array(self.passive, dtype=np.intp)
        columns.setflags(write=False)
        return columns

    @cached_property
    def name(self) -> str:
        """The active set as a string of labels, e.g. "ABCJKL"."""
        return format_joint_set(self.labels, self.active)
