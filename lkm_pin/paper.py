"""The paper's numerical cases (Section 3.1) and their comparison with the computation.

The printed figures below are transcribed from the paper, with the number of
decimals they were printed with; they are what the computation is compared
against, never an input to it. A computed value *agrees* with a printed one
when it rounds to it (within half a unit of the last printed digit; exact
figures such as sqrt(2) within :data:`EXACT_TOLERANCE`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .knots import trefoil
from .manipulator import KnotManipulator

#: The paper's link lengths a, b, c [units].
PAPER_DIMENSIONS = {"a": 150.0, "b": 100.0, "c": 50.0}
#: The paper's active set, fixed link and end-effector link.
PAPER_ACTIVE = "ABCJKL"
PAPER_FIXED_LINK = 0
PAPER_END_EFFECTOR_LINK = 6

#: Agreement tolerance for printed figures that are exact (sqrt(2), 0).
EXACT_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Printed:
    """A figure as the paper prints it.

    Attributes:
        value: The value (scalar or vector).
        decimals: Decimals printed; None for an exact figure.
        text: The figure as printed.
    """

    value: tuple[float, ...]
    decimals: int | None
    text: str

    @property
    def tolerance(self) -> float:
        """Half a unit of the last printed digit (EXACT_TOLERANCE for exact figures)."""
        if self.decimals is None:
            return EXACT_TOLERANCE
        return 0.5 * 10.0 ** (-self.decimals) + EXACT_TOLERANCE


@dataclass(frozen=True)
class PaperCase:
    """One of the paper's numerical cases: the input and the printed results."""

    number: int
    description: str
    active_rates: tuple[float, ...]
    passive_rates: Printed
    twist: Printed
    amplitude: Printed
    pitch: Printed
    equations: str


PAPER_CASES: tuple[PaperCase, ...] = (
    PaperCase(
        1,
        "all six active rates 1 rad/s",
        (1, 1, 1, 1, 1, 1),
        Printed((0.0, -1.0, 0.0, -2.0, -1.0, -2.0), 1, "[0.0, -1.0, 0.0, -2.0, -1.0, -2.0]"),
        Printed((0, 1, 1, 100, 100, -100), None, "[0, 1, 1; 100, 100, -100]"),
        Printed((math.sqrt(2.0),), None, "sqrt(2)"),
        Printed((0.0,), None, "zero"),
        "Eq. 14, 16",
    ),
    PaperCase(
        2,
        "left active rates (A, B, C) 1 rad/s, right (J, K, L) 2 rad/s",
        (1, 1, 1, 2, 2, 2),
        Printed((-1.5, -1.0, -1.5, -1.5, -2.0, -1.5), 1, "[-1.5, -1.0, -1.5, -1.5, -2.0, -1.5]"),
        Printed((0, -0.5, -0.5, -50, 325, -325), None, "[0, -0.5, -0.5; -50, 325, -325]"),
        Printed((1.0 / math.sqrt(2.0),), None, "1/sqrt(2)"),
        Printed((0.0,), None, "zero"),
        "Eq. 17, 18",
    ),
    PaperCase(
        3,
        "active rates (A, B, C, J, K, L) = (1, 2, 3, 4, 5, 6) rad/s",
        (1, 2, 3, 4, 5, 6),
        Printed((-6.5, 2.0, -10.5, 1.5, -9.0, 1.5), 1, "[-6.5, 2.0, -10.5, 1.5, -9.0, 1.50]"),
        Printed((4.0, -7.5, -5.5, -550, 775, -1575), 2, "[4.00, -7.50, -5.50; -550, 775, -1575]"),
        Printed((10.12,), 2, "10.12"),
        Printed((65.0,), 0, "h ~ 65"),
        "Eq. 19, 20",
    ),
)


@dataclass(frozen=True)
class Comparison:
    """One computed quantity next to the paper's printed figure.

    Attributes:
        case: Case number (1-3).
        quantity: "passive rates", "twist", "amplitude" or "pitch".
        computed: The computed value.
        printed: The printed figure.
        agrees: Whether the computed value rounds to the printed figure.
        note: Why they differ and which is right (empty when they agree).
    """

    case: int
    quantity: str
    computed: NDArray[np.float64]
    printed: Printed
    agrees: bool
    note: str = ""


def paper_manipulator() -> KnotManipulator:
    """The paper's trefoil LKM.

    a, b, c = 150, 100, 50, active ABCJKL, link 0 fixed, link 6 the end-effector.
    """
    return KnotManipulator(
        trefoil(**PAPER_DIMENSIONS),
        active=PAPER_ACTIVE,
        fixed_link=PAPER_FIXED_LINK,
        end_effector_link=PAPER_END_EFFECTOR_LINK,
    )


def _agrees(computed: NDArray[np.float64], printed: Printed) -> bool:
    return bool(np.all(np.abs(computed - np.array(printed.value)) <= printed.tolerance))


def _pitch_note(omega: NDArray[np.float64], v: NDArray[np.float64], printed: float) -> str:
    dot, ww = float(omega @ v), float(omega @ omega)
    amplitude = math.sqrt(ww)
    return (
        f"pitch is h = w.v / w.w = {dot:g} / {ww:g} = {dot / ww:.4f} units/rad, a length "
        f"independent of how fast the screw turns. The printed {printed:g} is about ten times "
        f"larger; the nearest reading is w.v / |w| = {dot / amplitude:.2f} units/s, the speed "
        "of translation along the screw axis (h times the amplitude), not the pitch. The "
        "computed value is right: a body point on the axis moves with velocity h w, "
        "which the test suite checks from the screw's axis point."
    )


def compare_with_paper(robot: KnotManipulator | None = None) -> list[Comparison]:
    """Compute Cases 1-3 and compare each figure with the paper's printed one."""
    robot = paper_manipulator() if robot is None else robot
    rows: list[Comparison] = []
    for case in PAPER_CASES:
        passive = robot.passive_rates(case.active_rates)
        twist = robot.end_effector_twist(case.active_rates)
        values = {
            "passive rates": (passive, case.passive_rates),
            "twist": (twist.vector, case.twist),
            "amplitude": (np.array([twist.amplitude]), case.amplitude),
            "pitch": (np.array([twist.pitch]), case.pitch),
        }
        for quantity, (computed, printed) in values.items():
            agrees = _agrees(computed, printed)
            note = ""
            if not agrees and quantity == "pitch":
                note = _pitch_note(twist.angular, twist.linear, printed.value[0])
            elif not agrees:
                note = "the computed value differs from the printed figure"
            rows.append(Comparison(case.number, quantity, computed, printed, agrees, note))
    return rows
