"""The paper's Cases 1-3 against an independent computation from Eq. 4-5."""

from __future__ import annotations

import numpy as np
import pytest

from lkm_pin.paper import PAPER_CASES, compare_with_paper
from reference import paper_jacobian

#: Required agreement of the package's Cases 1-3 with the independent solution.
CASE_TOLERANCE = 1e-9

ACTIVE, PASSIVE = [0, 1, 2, 9, 10, 11], [3, 4, 5, 6, 7, 8]


def _independent_case(rates):
    """Eq. 10 and Eq. 16 from the transcribed screws: (passive rates, twist (w; v_O))."""
    J = paper_jacobian(150, 100, 50)
    passive = -np.linalg.solve(J[:, PASSIVE], J[:, ACTIVE] @ np.asarray(rates, float))
    theta = np.zeros(12)
    theta[ACTIVE], theta[PASSIVE] = rates, passive
    return passive, J[:, :6] @ theta[:6]


@pytest.mark.parametrize("case", PAPER_CASES, ids=lambda c: f"case{c.number}")
def test_case_rates_and_twist_to_1e9(paper_robot, case):
    """Passive rates and end-effector twist agree with the independent solution to 1e-9."""
    passive, twist = _independent_case(case.active_rates)
    np.testing.assert_allclose(
        paper_robot.passive_rates(case.active_rates), passive, rtol=0, atol=CASE_TOLERANCE
    )
    computed = paper_robot.end_effector_twist(case.active_rates)
    np.testing.assert_allclose(computed.vector, twist, rtol=0, atol=CASE_TOLERANCE)
    w, v = twist[:3], twist[3:]
    assert computed.amplitude == pytest.approx(np.linalg.norm(w), abs=CASE_TOLERANCE)
    assert computed.pitch == pytest.approx(w @ v / (w @ w), abs=CASE_TOLERANCE)


@pytest.mark.parametrize(("number", "kind"), [(1, "rotation"), (2, "rotation"), (3, "screw")])
def test_case_twist_kinds_match_observations(paper_robot, number, kind):
    """Observations 1-3: Cases 1 and 2 are pure rotations, Case 3 a general screw."""
    case = PAPER_CASES[number - 1]
    assert paper_robot.end_effector_twist(case.active_rates).kind == kind


def test_case3_pitch_disagrees_with_print_and_why(paper_robot):
    """Case 3's pitch is 650/102.5 = 6.34, not the printed 65; 64.2 = w.v/|w| is a speed."""
    twist = paper_robot.end_effector_twist(PAPER_CASES[2].active_rates)
    assert twist.pitch == pytest.approx(650.0 / 102.5, abs=1e-9)
    assert (twist.angular @ twist.linear) / twist.amplitude == pytest.approx(650 / 102.5**0.5)
    # The body point on the screw axis moves along it at h w (the pitch's meaning).
    p = twist.axis_point
    np.testing.assert_allclose(
        twist.linear + np.cross(twist.angular, p), twist.pitch * twist.angular, atol=1e-9
    )


def test_comparison_flags_exactly_the_case3_pitch(paper_robot):
    """Of the 12 printed figures, only Case 3's pitch disagrees, and it carries a note."""
    rows = compare_with_paper(paper_robot)
    assert len(rows) == 12
    disagreements = [(r.case, r.quantity) for r in rows if not r.agrees]
    assert disagreements == [(3, "pitch")]
    note = next(r.note for r in rows if not r.agrees)
    assert "6.3415" in note and "64.20" in note
