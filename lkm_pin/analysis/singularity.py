"""How close a configuration is to a singularity of the chosen actuation.

The passive Jacobian J_p (the six passive columns of the loop Jacobian, Eq. 9)
must be invertible for the active joints to determine the motion (Eq. 10).
Singular values are those of the Jacobians with their linear rows divided by
the longest stick L, so that they do not depend on the unit of length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model import Actuation, LoopModel
from .velocity import (
    compute_loop_jacobian,
    count_nonzero_singular_values,
    is_regular,
    normalise_lengths,
)


@dataclass(frozen=True)
class SingularityReport:
    """Singular values of J_p and J at a configuration.

    Attributes:
        active: The active set.
        jp_singular_values: Singular values of the normalised J_p (6,), descending.
        loop_singular_values: Singular values of the normalised 6 x n loop Jacobian (6,).
        jp_determinant: det J_p of the unnormalised J_p [length^3].
        condition: sigma_max / sigma_min of the normalised J_p (inf if singular).
        length_scale: The length used to normalise [length].
    """

    active: str
    jp_singular_values: NDArray[np.float64]
    loop_singular_values: NDArray[np.float64]
    jp_determinant: float
    condition: float
    length_scale: float

    @property
    def jp_singular(self) -> bool:
        """Whether J_p is singular (sigma_min / sigma_max <= SINGULAR_TOLERANCE)."""
        return not bool(is_regular(self.jp_singular_values))

    @property
    def loop_rank(self) -> int:
        """Rank of the loop Jacobian (6 unless the whole chain is singular)."""
        return int(count_nonzero_singular_values(self.loop_singular_values))


def compute_singularity(
    loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None
) -> SingularityReport:
    """Singular values, determinant and condition of J_p and of the loop Jacobian at q."""
    J = compute_loop_jacobian(loop, actuation, q)
    scaled = normalise_lengths(J, loop.scale)
    passive = actuation.passive_columns
    jp_sigma = np.asarray(np.linalg.svd(scaled[:, passive], compute_uv=False), float)
    loop_sigma = np.asarray(np.linalg.svd(scaled, compute_uv=False), float)
    condition = math.inf if jp_sigma[-1] == 0.0 else float(jp_sigma[0] / jp_sigma[-1])
    return SingularityReport(
        active=actuation.name,
        jp_singular_values=jp_sigma,
        loop_singular_values=loop_sigma,
        jp_determinant=float(np.linalg.det(J[:, passive])),
        condition=condition,
        length_scale=loop.scale,
    )
