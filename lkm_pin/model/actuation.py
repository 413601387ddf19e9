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
        if (
            len(self.active) != n - LOOP_CONSTRAINTS
            or len(set(self.active)) != len(self.active)
            or list(self.active) != sorted(self.active)
            or not all(0 <= i < n for i in self.active)
        ):
            raise ValueError(f"an actuation needs {n - LOOP_CONSTRAINTS} distinct ascending joints")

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

    @cached_property
    def passive_name(self) -> str:
        """The passive set as a string of labels, e.g. "DEFGHI"."""
        return format_joint_set(self.labels, self.passive)
