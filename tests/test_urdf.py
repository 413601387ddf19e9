"""URDF: the committed file, round trips through yourdfpy and Pinocchio, bad files."""

from __future__ import annotations

import io
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import lkm_pin
from lkm_pin.errors import URDFError
from lkm_pin.paper import paper_manipulator
from reference import EXACT, expected_world_inertias, paper_jacobian, poe_reference, world_inertias

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "urdf" / "trefoil_lkm.urdf"

#: Numbers written to a URDF (repr) and parsed back by Pinocchio or ElementTree: one rounding.
ROUND_TRIP = 1e-15

#: Vertices recomputed by forward kinematics from the parsed joint origins (relative to L).
VERTEX_TOLERANCE = 1e-13

#: Options that differ from every default, so that a round trip must carry each of them.
OPTIONS = {
    "active": "BCDIJK",
    "end_effector_link": 4,
    "joint_limits": {"D": (-0.5, 1.0), "H": (-2.0, 0.25)},
    "link_radius": 3.0,
    "joint_radius": 4.5,
    "length_unit": 0.002,
    "density": 7800.0,
}


def test_committed_urdf_equals_generator_output():
    """urdf/trefoil_lkm.urdf is exactly what the generator emits for the paper's trefoil."""
    assert COMMITTED.read_text() == paper_manipulator().to_urdf(), (
        "regenerate with: lkm urdf -o urdf/trefoil_lkm.urdf"
    )


def _yourdfpy(text: str) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False)


@pytest.mark.parametrize("cut", range(12))
def test_yourdfpy_accepts_and_agrees_with_pinocchio(paper_knot, rng, cut):
    """Yourdfpy validates the file, and its forward kinematics matches Pinocchio's."""
    robot = lkm_pin.KnotManipulator(paper_knot, cut=cut)
    urdf = _yourdfpy(robot.urdf)
    assert urdf.validate()
    assert sorted(j.name for j in urdf.robot.joints) == sorted(f"joint_{x}" for x in "ABCDEFGHIJKL")
    q = rng.uniform(-np.pi, np.pi, 12)
    urdf.update_cfg({f"joint_{label}": q[i] for i, label in enumerate(robot.labels)})
    positions = robot.joint_positions(q)
    for i, jid in enumerate(robot.joint_ids):
        name = robot.model.names[jid]
        assert name == f"joint_{robot.labels[i]}"
        child = next(j.child for j in urdf.robot.joints if j.name == name)
        oMc = urdf.get_transform(child, urdf.base_link)
        np.testing.assert_allclose(oMc[:3, 3], positions[i], atol=1e-9)


def _assert_same_manipulator(loaded, robot, cut, rng):
    """Check loaded is robot cut at cut: OPTIONS, vertices, inertias, screws, closure error."""
    knot = robot.knot
    assert (loaded.active, loaded.fixed_link, loaded.end_effector_link, loaded.cut) == (
        OPTIONS["active"],
        0,
        OPTIONS["end_effector_link"],
        robot.labels[cut],
    )
    assert loaded.labels == robot.labels
    np.testing.assert_allclose(
        loaded.knot.vertices, knot.vertices, rtol=0, atol=VERTEX_TOLERANCE * knot.scale
    )
    # The options as requested in OPTIONS (not as the original holds them).
    limits = np.tile([-np.inf, np.inf], (12, 1))
    for label, bounds in OPTIONS["joint_limits"].items():
        limits[knot.index(label)] = bounds
    np.testing.assert_allclose(loaded.joint_limits, limits, rtol=ROUND_TRIP, atol=0)
    for option in ("link_radius", "joint_radius"):
        assert getattr(loaded, option) == pytest.approx(OPTIONS[option], rel=ROUND_TRIP)
    assert loaded.loop.density == pytest.approx(OPTIONS["density"], rel=ROUND_TRIP)
    assert loaded.loop.length_unit == pytest.approx(OPTIONS["length_unit"], rel=ROUND_TRIP)
    expected = expected_world_inertias(
        loaded.model, knot, OPTIONS["link_radius"], OPTIONS["density"], OPTIONS["length_unit"]
    )
    scale = max(float(np.abs(inertia.matrix()).max()) for inertia in expected)
    for got, want in zip(world_inertias(loaded.model), expected, strict=True):
        np.testing.assert_allclose(got.matrix(), want.matrix(), rtol=0, atol=EXACT * scale)
    # Home's clearance: the sticks 50 apart (test_interference) less two radii.
    assert loaded.clearance().distance == pytest.approx(50.0 - 2 * OPTIONS["link_radius"], abs=1e-6)
    # Closed at home the loop Jacobian does not depend on the cut: Eq. 7.
    np.testing.assert_allclose(loaded.loop_jacobian(), robot.loop_jacobian(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        loaded.loop_jacobian(), paper_jacobian(150, 100, 50), rtol=0, atol=EXACT * 150
    )
    # Open, it is the cut tree's: the PoE chain cut at the same joint.
    q = rng.uniform(-1, 1, 12)
    error, columns = poe_reference(knot, q, cut)
    np.testing.assert_allclose(
        loaded.loop_jacobian(q, check_closed=False), columns, rtol=0, atol=EXACT * 150
    )
    np.testing.assert_allclose(loaded.closure_error(q), error, rtol=0, atol=1e-9)
    return q


@pytest.mark.parametrize("cut", range(12))
def test_round_trip_through_file(tmp_path, paper_knot, rng, cut):
    """Emit, save, load_urdf: the same closed loop (Jacobian, closure error, options) comes back."""
    robot = lkm_pin.KnotManipulator(paper_knot, cut=cut, **OPTIONS)
    loaded = lkm_pin.load_urdf(robot.save_urdf(tmp_path / "trefoil.urdf"))
    q = _assert_same_manipulator(loaded, robot, cut, rng)
    np.testing.assert_allclose(
        loaded.loop_jacobian(q, check_closed=False),
        robot.loop_jacobian(q, check_closed=False),
        atol=1e-12,
    )
    np.testing.assert_allclose(loaded.closure_error(q), robot.closure_error(q), atol=1e-12)


@pytest.mark.parametrize("cut", range(12))
def test_to_urdf_with_another_cut_is_the_same_mechanism(paper_knot, rng, cut):
    """to_urdf(cut=...) re-cuts the same loop: from_urdf gives its options, screws and error."""
    robot = lkm_pin.KnotManipulator(paper_knot, **OPTIONS)
    _assert_same_manipulator(
        lkm_pin.KnotManipulator.from_urdf(robot.to_urdf(cut=cut)), robot, cut, rng
    )


def test_geometry_and_inertias_load_in_pinocchio(paper_robot):
    """Collision cylinders (one per stick), visual spheres (one per joint), positive inertias."""
    collision = pin.buildGeomFromUrdfString(
        paper_robot.model, paper_robot.urdf, pin.GeometryType.COLLISION
    )
    visual = pin.buildGeomFromUrdfString(
        paper_robot.model, paper_robot.urdf, pin.GeometryType.VISUAL
    )
    assert collision.ngeoms == 24  # 12 stick cylinders + 12 joint spheres
    cylinders = [
        g.geometry for g in collision.geometryObjects if isinstance(g.geometry, coal.Cylinder)
    ]
    spheres = [g.geometry for g in collision.geometryObjects if isinstance(g.geometry, coal.Sphere)]
    assert len(cylinders) == len(spheres) == 12
    np.testing.assert_allclose(
        [c.radius for c in cylinders], paper_robot.link_radius, rtol=ROUND_TRIP
    )
    np.testing.assert_allclose(
        [s.radius for s in spheres], paper_robot.joint_radius, rtol=ROUND_TRIP
    )
    lengths = sorted(2 * c.halfLength for c in cylinders)
    np.testing.assert_allclose(lengths, sorted(paper_robot.knot.lengths), rtol=1e-12)
    assert visual.ngeoms == 24  # 12 sticks + 12 joint spheres
    masses = [paper_robot.model.inertias[j].mass for j in range(1, paper_robot.model.njoints)]
    assert all(m > 0 for m in masses)  # every real link and the ghost, which holds half of one
    lengths = paper_robot.knot.link_lengths
    total = sum(masses) + paper_robot.model.inertias[0].mass
    radius = paper_robot.link_radius * 1e-3  # m
    expected = 2700.0 * np.pi * radius**2 * lengths.sum() * 1e-3  # aluminium sticks [kg]
    assert total == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("how", ["constructor", "set_active", "replace"])
@pytest.mark.parametrize("active", ["ABCJKL", "DEFGHI"])
def test_joint_spheres_are_red_where_active(paper_knot, how, active):
    """The URDF, emitted on demand, records the current active set in red and in <lkm:loop>."""
    if how == "constructor":
        robot = lkm_pin.KnotManipulator(paper_knot, active=active)
    else:
        robot = lkm_pin.KnotManipulator(paper_knot, active="BCDIJK")
        if how == "set_active":
            robot.set_active(active)
        else:
            robot = robot.replace(active=active)
    assert lkm_pin.KnotManipulator.from_urdf(robot.urdf).active == active
    urdf = _yourdfpy(robot.urdf)
    colours = {}
    for link in urdf.robot.links:
        for visual in link.visuals:
            if visual.name and visual.name.startswith("joint_"):
                colours[visual.name[-1]] = visual.material.name
    assert colours == {
        x: "active_joint" if x in active else "passive_joint" for x in "ABCDEFGHIJKL"
    }


def test_joint_limits_are_written_and_read_back(paper_knot, tmp_path):
    """Limited joints become revolute joints with <limit>; unlimited ones continuous."""
    robot = lkm_pin.KnotManipulator(paper_knot, joint_limits={"D": (-0.5, 1.0), "H": (-2, 0.25)})
    urdf = _yourdfpy(robot.urdf)
    types = {j.name: j.type for j in urdf.robot.joints}
    assert types["joint_D"] == types["joint_H"] == "revolute"
    assert types["joint_A"] == "continuous"
    loaded = lkm_pin.load_urdf(robot.save_urdf(tmp_path / "limited.urdf"))
    limits = loaded.joint_limits
    np.testing.assert_allclose(limits[3], [-0.5, 1.0], rtol=ROUND_TRIP, atol=0)
    np.testing.assert_allclose(limits[7], [-2.0, 0.25], rtol=ROUND_TRIP, atol=0)  # H is reversed
    assert np.all(np.isinf(np.delete(limits, [3, 7], axis=0)))
    np.testing.assert_allclose(loaded.loop_jacobian(), robot.loop_jacobian(), atol=1e-12)


@pytest.mark.parametrize(
    "limits", [(0.5, 1.0), (1.0, -1.0), {"Z": (-1, 1)}, np.zeros((3, 2)), (-np.inf, 1.0)]
)
def test_bad_joint_limits_are_rejected(paper_knot, limits):
    """Limits that exclude home, are reversed, name no joint or have the wrong shape."""
    with pytest.raises(lkm_pin.InputError):
        lkm_pin.KnotManipulator(paper_knot, joint_limits=limits)


def test_urdf_without_closure_element_is_rejected(paper_robot):
    """A plain open-tree URDF is not a closed-loop manipulator."""
    start = paper_robot.urdf.index("<lkm:loop")
    end = paper_robot.urdf.index("</lkm:loop>") + len("</lkm:loop>")
    with pytest.raises(URDFError, match="no <lkm:loop"):
        lkm_pin.KnotManipulator.from_urdf(paper_robot.urdf[:start] + paper_robot.urdf[end:])


def test_urdf_with_tampered_axis_is_rejected(paper_robot):
    """A joint axis that is not the normal of its sticks is caught on loading."""
    text = paper_robot.urdf.replace(
        '<child link="link_1" />\n    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />\n'
        '    <axis xyz="0.0 0.0 1.0" />',
        '<child link="link_1" />\n    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />\n'
        '    <axis xyz="1.0 0.0 0.0" />',
    )
    assert text != paper_robot.urdf
    with pytest.raises(URDFError, match="joint A's URDF axis"):
        lkm_pin.KnotManipulator.from_urdf(text)


def test_missing_file_is_a_urdf_error(tmp_path):
    """load_urdf on a missing path raises URDFError naming the path."""
    with pytest.raises(URDFError, match=r"nothing\.urdf"):
        lkm_pin.load_urdf(tmp_path / "nothing.urdf")


def test_malformed_xml_is_a_urdf_error():
    """Text that is not XML is rejected as such."""
    with pytest.raises(URDFError, match="not a valid XML"):
        lkm_pin.KnotManipulator.from_urdf("<robot")


def _edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (
            'link="link_6" xyz="100.0 0.0 0.0"',
            'link="link_6" xyz="100.0 1.0 0.0"',
            "does not close",
        ),
        (
            'rpy="0.0 0.0 0.0" />\n    </lkm:weld>',
            'rpy="0.0 0.0 0.1" />\n    </lkm:weld>',
            "does not close",
        ),
        ('<lkm:frame1 link="link_6_ghost"', '<lkm:frame1 link="link_5"', "must be type 6D between"),
        ('type="6D"', 'type="3D"', "must be type 6D"),
        ('end_effector_link="6"', 'end_effector_link="0"', "is the fixed link"),
        ('fixed_link="0"', 'fixed_link="12"', "fixed_link"),
        ('density="2700.0"', 'density="-1"', "density"),
        ('link_radius="2.5"', 'link_radius="nan"', "link_radius"),
        ('active="A B C J K L"', 'active="A B C J K"', "6 distinct joints"),
        ('cut="F"', 'cut="Q"', "cut joint"),
    ],
)
def test_hand_edited_closure_elements_are_rejected(paper_robot, old, new, match):
    """Edits that break the closure element are caught when the file is loaded."""
    with pytest.raises(URDFError, match=match):
        lkm_pin.KnotManipulator.from_urdf(_edit(paper_robot.urdf, old, new))


def test_limits_excluding_home_in_a_file_are_rejected(paper_knot):
    """A file whose limits exclude q = 0 does not load (home must be admissible)."""
    robot = lkm_pin.KnotManipulator(paper_knot, joint_limits={"D": (-0.5, 1.0)})
    text = _edit(robot.urdf, 'lower="-0.5" upper="1.0"', 'lower="0.5" upper="1.0"')
    with pytest.raises(URDFError, match="joint D's limits"):
        lkm_pin.KnotManipulator.from_urdf(text)


def test_two_closure_elements_are_rejected(paper_robot):
    """A URDF with two <lkm:loop> elements is ambiguous and rejected."""
    start = paper_robot.urdf.index("<lkm:loop")
    end = paper_robot.urdf.index("</lkm:loop>") + len("</lkm:loop>")
    element = paper_robot.urdf[start:end]
    with pytest.raises(URDFError, match="2 <lkm:loop> elements"):
        lkm_pin.KnotManipulator.from_urdf(_edit(paper_robot.urdf, element, element + element))


@pytest.mark.parametrize("value", [None, 3, ["a.urdf"]])
def test_load_urdf_rejects_non_paths(value):
    """load_urdf of something that is not a path is a URDFError."""
    with pytest.raises(URDFError, match="expected a file path"):
        lkm_pin.load_urdf(value)


def test_from_urdf_accepts_bytes_and_rejects_other_types(paper_robot):
    """URDF text may be bytes; anything else is a URDFError."""
    robot = lkm_pin.KnotManipulator.from_urdf(paper_robot.urdf.encode())
    assert robot.cut == "F"
    with pytest.raises(URDFError, match="expected URDF text"):
        lkm_pin.KnotManipulator.from_urdf(None)


def test_save_to_an_unwritable_path_is_an_input_error(paper_robot, tmp_path):
    """Saving into a missing directory, or over a directory, names the path."""
    with pytest.raises(lkm_pin.InputError, match=r"x\.urdf'; expected a file in an existing"):
        paper_robot.save_urdf(tmp_path / "missing" / "x.urdf")
    with pytest.raises(lkm_pin.InputError, match="expected a file path, not a directory"):
        paper_robot.save_urdf(tmp_path)
    assert list(tmp_path.iterdir()) == []
