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
from reference import poe_reference

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "urdf" / "trefoil_lkm.urdf"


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
    for i, name in enumerate(robot.joint_names):
        child = next(j.child for j in urdf.robot.joints if j.name == name)
        oMc = urdf.get_transform(child, urdf.base_link)
        np.testing.assert_allclose(oMc[:3, 3], positions[i], atol=1e-9)


@pytest.mark.parametrize("cut", range(12))
def test_round_trip_through_file(tmp_path, paper_knot, rng, cut):
    """Emit, save, load_urdf: the same closed loop (Jacobian, closure error, options) comes back."""
    robot = lkm_pin.KnotManipulator(paper_knot, active="ABCJKL", cut=cut)
    path = robot.save_urdf(tmp_path / "trefoil.urdf")
    loaded = lkm_pin.load_urdf(path)
    assert (loaded.active, loaded.fixed_link, loaded.end_effector_link, loaded.cut) == (
        "ABCJKL",
        0,
        6,
        "ABCDEFGHIJKL"[cut],
    )
    np.testing.assert_array_equal(loaded.knot.vertices, paper_knot.vertices)
    q = rng.uniform(-1, 1, 12)
    np.testing.assert_allclose(
        loaded.loop_jacobian(q, check_closed=False),
        robot.loop_jacobian(q, check_closed=False),
        atol=1e-12,
    )
    np.testing.assert_allclose(
        loaded.closure_error(q), poe_reference(paper_knot, q, cut)[0], atol=1e-9
    )
    # The options came back too: re-cutting the loaded robot gives the original's text.
    other = (cut + 3) % 12
    assert loaded.to_urdf(cut=other) == robot.to_urdf(cut=other)


def test_to_urdf_with_another_cut_is_the_same_mechanism(paper_robot):
    """to_urdf(cut=...) re-cuts the same loop: loading it gives the same loop Jacobian."""
    for cut in "ABKL":
        other = lkm_pin.KnotManipulator.from_urdf(paper_robot.to_urdf(cut=cut))
        assert other.cut == cut
        np.testing.assert_allclose(other.loop_jacobian(), paper_robot.loop_jacobian(), atol=1e-12)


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
    assert {c.radius for c in cylinders} == {paper_robot.link_radius}
    assert {s.radius for s in spheres} == {paper_robot.joint_radius}
    lengths = sorted(2 * c.halfLength for c in cylinders)
    np.testing.assert_allclose(lengths, sorted(paper_robot.knot.lengths), rtol=1e-12)
    assert visual.ngeoms == 24  # 12 sticks + 12 joint spheres
    masses = [paper_robot.model.inertias[j].mass for j in range(1, paper_robot.model.njoints)]
    assert sum(m > 0 for m in masses) == 11  # every real link; the ghost is massless
    lengths = paper_robot.knot.link_lengths
    total = sum(masses) + paper_robot.model.inertias[0].mass
    expected = np.pi * paper_robot.link_radius**2 * lengths.sum()  # density 1
    assert total == pytest.approx(expected, rel=1e-12)


def test_joint_spheres_are_red_where_active(paper_knot):
    """Active joints' spheres use the red material, passive ones the neutral one."""
    robot = lkm_pin.KnotManipulator(paper_knot, active="ABCJKL")
    urdf = _yourdfpy(robot.urdf)
    colours = {}
    for link in urdf.robot.links:
        for visual in link.visuals:
            if visual.name and visual.name.startswith("joint_"):
                colours[visual.name[-1]] = visual.material.name
    assert colours == {
        x: "active_joint" if x in "ABCJKL" else "passive_joint" for x in "ABCDEFGHIJKL"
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
    np.testing.assert_array_equal(limits[3], [-0.5, 1.0])
    np.testing.assert_array_equal(limits[7], [-2.0, 0.25])  # H is a reversed joint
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
        ('density="1.0"', 'density="-1"', "density"),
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
    """Saving into a missing directory names the path."""
    with pytest.raises(lkm_pin.InputError, match="writable file path"):
        paper_robot.save_urdf(tmp_path / "missing" / "x.urdf")
