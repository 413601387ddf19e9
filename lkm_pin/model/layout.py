"""How a loop is cut into a tree: the two branches, link frames and URDF names.

The fixed link f is the root; branch 1 runs forward through joints f, f+1, ...
up to and including the cut joint k, whose child is the *ghost* of link k+1;
branch 2 runs backward through joints f-1, f-2, ..., k+1 to the real link k+1
(see :mod:`lkm_pin.model.urdf`). Every link frame is parallel to the fixed
frame at home and sits at its tree parent joint.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray


def link_name(k: int) -> str:
    """URDF name of link k."""
    return f"link_{k}"


def ghost_name(k: int) -> str:
    """URDF name of the ghost copy of link k that ends branch 1."""
    return f"link_{k}_ghost"


def joint_name(label: str) -> str:
    """URDF name of the joint with this label."""
    return f"joint_{label}"


@dataclass(frozen=True)
class TreeLayout:
    """How the loop is cut into a tree.

    Attributes:
        n: Number of joints.
        fixed_link: The root link f.
        cut: Loop index of the cut joint k.
        forward: Joints of branch 1 in tree order (f, f+1, ..., k).
        backward: Joints of branch 2 in tree order (f-1, f-2, ..., k+1).
    """

    n: int
    fixed_link: int
    cut: int

    @cached_property
    def forward(self) -> tuple[int, ...]:
        """Joints of branch 1 in tree order (f, f+1, ..., k)."""
        count = (self.cut - self.fixed_link) % self.n + 1
        return tuple((self.fixed_link + t) % self.n for t in range(count))

    @cached_property
    def backward(self) -> tuple[int, ...]:
        """Joints of branch 2 in tree order (f-1, f-2, ..., k+1)."""
        count = self.n - len(self.forward)
        return tuple((self.fixed_link - 1 - t) % self.n for t in range(count))

    @cached_property
    def _backward_set(self) -> frozenset[int]:
        return frozenset(self.backward)

    @cached_property
    def _forward_parents(self) -> frozenset[int]:
        return frozenset(self.forward[:-1])

    def is_reversed(self, joint: int) -> bool:
        """True for a joint of branch 2 (parent link i+1, child link i)."""
        return joint in self._backward_set

    @property
    def closed_link(self) -> int:
        """The link k+1 that the weld closes (ghost in branch 1, real in branch 2)."""
        return (self.cut + 1) % self.n

    def link_origins(self, vertices: NDArray[np.float64]) -> dict[int, NDArray[np.float64]]:
        """Each link's frame origin (its tree parent joint; the root at the origin) at home."""
        origins: dict[int, NDArray[np.float64]] = {self.fixed_link: np.zeros(3)}
        for j in self.forward[:-1]:
            origins[(j + 1) % self.n] = vertices[j]
        for j in self.backward:
            origins[j] = vertices[j]
        return origins

    def link_joint(self, k: int) -> int | None:
        """The loop joint whose tree child is link k (None for the root)."""
        if k == self.fixed_link:
            return None
        return (k - 1) % self.n if (k - 1) % self.n in self._forward_parents else k


def sphere_joints(layout: TreeLayout) -> dict[int, tuple[int, ...]]:
    """The joints whose spheres each link carries, per link.

    A joint's sphere sits on its tree child; the cut joint's on the real link k+1.
    """
    n = layout.n
    owner = {(j + 1) % n: j for j in layout.forward[:-1]}
    owner.update({j: j for j in layout.backward})
    return {
        k: tuple(
            j
            for j in (owner.get(k), layout.cut if k == layout.closed_link else None)
            if j is not None
        )
        for k in range(n)
    }


def default_cut(n: int, fixed_link: int) -> int:
    """The cut that splits the loop into two branches of n/2 joints (halving tree depth).

    For the trefoil with link 0 fixed this is joint F (index 5).
    """
    return (fixed_link + n // 2 - 1) % n
