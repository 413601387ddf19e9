"""URDF files: links, shapes, inertials and numbers checked against the knot they describe.

Each bad file is a URDF written by the package with one edit. It must be
rejected with one URDFError on one line that names the link or joint, the
offending value and the expected one, before Pinocchio's geometry parser reads
the text (so that no mesh file is ever opened) and without anything printed by
the C++ URDF parser.
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import lkm_pin
from lkm_pin.errors import InterferenceError, URDFError
from lkm_pin.model import LoopModel
from lkm_pin.model.mass import MassModel
from lkm_pin.model.urdf import NAMESPACE, build_urdf

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "urdf" / "trefoil_lkm.urdf"
LOOP = f"{{{NAMESPACE}}}loop"

Edit = Callable[[ET.Element], None]


def _edited(text: str, edit: Edit) -> str:
    root = ET.fromstring(text)
    edit(root)
    return ET.tostring(root, encoding="unicode")


def _link(root: ET.Element, name: str) -> ET.Element:
    found = root.find(f"link[@name='{name}']")
    assert found is not None, name
    return found


def _stick(root: ET.Element, link: str, tag: str = "collision") -> ET.Element:
    """The stick element (the one holding a cylinder) of a link."""
    return next(
        e for e in _link(root, link).findall(tag) if e.find("geometry/cylinder") is not None
    )


def _sphere(root: ET.Element, link: str, tag: str = "collision") -> ET.Element:
    return next(e for e in _link(root, link).findall(tag) if e.find("geometry/sphere") is not None)


def _set(
    path: str, attribute: str, value: str, link: str = "link_3", tag: str = "collision"
) -> Edit:
    """Set an attribute of the stick element's sub-element at path (e.g. geometry/cylinder)."""

    def edit(root: ET.Element) -> None:
        element = _stick(root, link, tag)
        target = element if path == "." else element.find(path)
        assert target is not None, path
        target.set(attribute, value)

    return edit


def _every_cylinder(attribute: str, value: str, tag: str = "collision") -> Edit:
    def edit(root: ET.Element) -> None:
        for cylinder in root.findall(f"link/{tag}/geometry/cylinder"):
            cylinder.set(attribute, value)

    return edit


def _shape(new: str, link: str = "link_3", tag: str = "collision") -> Edit:
    """Replace the stick's cylinder by another shape element (XML text)."""

    def edit(root: ET.Element) -> None:
        geometry = _stick(root, link, tag).find("geometry")
        assert geometry is not None
        geometry.remove(geometry[0])
        geometry.append(ET.fromstring(new))

    return edit


def _remove_stick(link: str = "link_3", tag: str = "collision") -> Edit:
    def edit(root: ET.Element) -> None:
        _link(root, link).remove(_stick(root, link, tag))

    return edit


def _remove_sphere(link: str = "link_3") -> Edit:
    def edit(root: ET.Element) -> None:
        _link(root, link).remove(_sphere(root, link))

    return edit


def _duplicate_stick(link: str = "link_3") -> Edit:
    def edit(root: ET.Element) -> None:
        _link(root, link).append(copy.deepcopy(_stick(root, link)))

    return edit


def _sphere_radius(value: str, link: str = "link_3") -> Edit:
    def edit(root: ET.Element) -> None:
        sphere = _sphere(root, link).find("geometry/sphere")
        assert sphere is not None
        sphere.set("radius", value)

    return edit


def _sphere_origin(xyz: str, link: str = "link_3") -> Edit:
    def edit(root: ET.Element) -> None:
        origin = _sphere(root, link).find("origin")
        assert origin is not None
        origin.set("xyz", xyz)

    return edit


def _inertial(path: str, attribute: str, value: str, link: str = "link_3") -> Edit:
    def edit(root: ET.Element) -> None:
        target = _link(root, link).find(f"inertial/{path}")
        assert target is not None, path
        target.set(attribute, value)

    return edit


def _joint(path: str, attribute: str, value: str, joint: str = "joint_C") -> Edit:
    def edit(root: ET.Element) -> None:
        element = root.find(f"joint[@name='{joint}']")
        assert element is not None, joint
        target = element if path == "." else element.find(path)
        assert target is not None, path
        target.set(attribute, value)

    return edit


def _loop(attribute: str, value: str) -> Edit:
    def edit(root: ET.Element) -> None:
        loop = root.find(LOOP)
        assert loop is not None
        loop.set(attribute, value)

    return edit


def _append(parent: str, xml: str) -> Edit:
    """Append an element (XML text) to the element at path parent ("." for the robot)."""

    def edit(root: ET.Element) -> None:
        target = root if parent == "." else root.find(parent)
        assert target is not None, parent
        target.append(ET.fromstring(xml))

    return edit


def _rename_link_element(old: str, new: str) -> Edit:
    def edit(root: ET.Element) -> None:
        _link(root, old).set("name", new)

    return edit


def _remove_link(name: str) -> Edit:
    def edit(root: ET.Element) -> None:
        root.remove(_link(root, name))

    return edit


@pytest.fixture(scope="module")
def committed() -> str:
    return COMMITTED.read_text()


@pytest.fixture
def geometry_parse_forbidden(monkeypatch):
    """Pinocchio's URDF geometry parser (the one that opens mesh files) fails the test if called."""

    def forbidden(*args, **kwargs):
        raise AssertionError("the geometry parser read a file that should have been rejected")

    monkeypatch.setattr(pin, "buildGeomFromUrdfString", forbidden)


def _rejected(text: str, capfd) -> str:
    """Load text; the one-line URDFError message (nothing printed by the C++ parser)."""
    with pytest.raises(URDFError) as info:
        LoopModel.from_urdf(text)
    message = str(info.value)
    assert "\n" not in message
    assert capfd.readouterr().err == ""
    return message


# Each case: an edit of the committed trefoil file and fragments its message must contain.
ISSUE_CASES = {
    "nan radius": (_set("geometry/cylinder", "radius", "nan"), ["'link_3'", "'nan'", "2.5"]),
    "negative radius": (_set("geometry/cylinder", "radius", "-2.5"), ["'link_3'", "-2.5", "2.5"]),
    "tiny radius": (_set("geometry/cylinder", "radius", "1e-12"), ["'link_3'", "1e-12", "2.5"]),
    "radius other than link_radius": (
        _every_cylinder("radius", "3.0"),
        ["'link_0'", "radius 3", "link_radius 2.5"],
    ),
    "oversized cylinder": (
        _every_cylinder("radius", "1000"),
        ["'link_0'", "radius 1000", "link_radius 2.5"],
    ),
    "removed stick collision": (
        _remove_stick(),
        ["'link_3'", "0 collision cylinders", "length 150"],
    ),
    "box instead of cylinder": (
        _shape('<box size="5 5 150" />'),
        ["'link_3'", "<box size='5 5 150'>", "cylinder of radius 2.5"],
    ),
    "renamed link": (None, ["missing 'link_3'", "unexpected 'linkthree'"]),
    "mesh /etc/hostname": (
        _shape('<mesh filename="/etc/hostname" />'),
        ["'link_3'", "filename='/etc/hostname'", "cylinder of radius 2.5"],
    ),
    "mesh ../../etc/passwd": (
        _shape('<mesh filename="../../etc/passwd" />'),
        ["'link_3'", "filename='../../etc/passwd'"],
    ),
    "mesh /dev/zero": (
        _shape('<mesh filename="/dev/zero" scale="1 1 1" />'),
        ["'link_3'", "filename='/dev/zero'"],
    ),
    "package:// mesh": (
        _shape('<mesh filename="package://lkm_pin/meshes/stick.stl" />'),
        ["'link_3'", "filename='package://lkm_pin/meshes/stick.stl'"],
    ),
    "visual mesh": (
        _shape('<mesh filename="/etc/hostname" />', tag="visual"),
        ["'link_3'", "visual", "filename='/etc/hostname'"],
    ),
}


@pytest.mark.parametrize("case", ISSUE_CASES)
def test_issue_cases_are_rejected_before_the_geometry_parse(
    committed, case, geometry_parse_forbidden, capfd
):
    """Each file of the issue is one URDFError naming the link, the value and the expected one."""
    edit, fragments = ISSUE_CASES[case]
    text = (
        committed.replace('"link_3"', '"linkthree"') if edit is None else _edited(committed, edit)
    )
    assert text != committed
    message = _rejected(text, capfd)
    for fragment in fragments:
        assert fragment in message, (fragment, message)


OTHER_CASES = {
    "second stick cylinder": (_duplicate_stick(), ["'link_3'", "2 collision cylinders"]),
    "missing joint sphere": (_remove_sphere(), ["'link_3'", "0 collision spheres", "joint(s) C"]),
    "sphere radius": (_sphere_radius("4.0"), ["'link_3'", "radius 4", "joint_radius 5"]),
    "sphere away from its joint": (
        _sphere_origin("1.0 0.0 0.0"),
        ["'link_3'", "(1, 0, 0)", "joint C at (0, 0, 0)"],
    ),
    "cylinder length": (_set("geometry/cylinder", "length", "140.0"), ["length 140", "150"]),
    "cylinder off its stick": (
        _set("origin", "xyz", "75.0 1.0 0.0"),
        ["'link_3'", "(75, 1, 0)", "midpoint (75, 0, 0)"],
    ),
    "cylinder across its stick": (
        _set("origin", "rpy", "0.0 0.0 0.0"),
        ["'link_3'", "along (0, 0, 1)", "along the stick (1, 0, 0)"],
    ),
    "empty radius": (_set("geometry/cylinder", "radius", ""), ["'link_3'", "radius=''"]),
    "garbage length": (_set("geometry/cylinder", "length", "long"), ["'link_3'", "'long'"]),
    "infinite radius": (_set("geometry/cylinder", "radius", "inf"), ["'link_3'", "'inf'"]),
    "two numbers for a radius": (_set("geometry/cylinder", "radius", "2.5 2.5"), ["'2.5 2.5'"]),
    "hexadecimal radius": (_set("geometry/cylinder", "radius", "0x2"), ["'0x2'"]),
    "nan in an origin": (_set("origin", "xyz", "nan 0 0"), ["'link_3'", "'nan 0 0'"]),
    "capsule": (_shape('<capsule radius="2.5" length="150" />'), ["'link_3'", "<capsule"]),
    "texture": (
        _append("material[@name='stick']", '<texture filename="/etc/hostname" />'),
        ["'stick'", "<texture>"],
    ),
    "ghost with a shape": (
        _append(
            "link[@name='link_6_ghost']",
            '<collision><geometry><sphere radius="1" /></geometry></collision>',
        ),
        ["'link_6_ghost'", "no geometry"],
    ),
    "extra robot element": (_append(".", "<gazebo />"), ["<gazebo>"]),
    "mass nan": (_inertial("mass", "value", "nan"), ["'link_3'", "value='nan'"]),
    "mass negative": (_inertial("mass", "value", "-1"), ["'link_3'", "mass -1", "0.007952156"]),
    "mass other than the density's": (
        _inertial("mass", "value", "0.008"),
        ["'link_3'", "mass 0.008", "0.007952156", "density 2700 kg/m^3", "length_unit 0.001 m"],
    ),
    "ghost without its half": (
        _inertial("mass", "value", "0.0053", link="link_6_ghost"),
        ["'link_6_ghost'", "mass 0.0053", "0.002650718", "half of link 6's"],
    ),
    "inertia garbage": (_inertial("inertia", "ixx", "abc"), ["'link_3'", "ixx='abc'"]),
    "inertia empty": (_inertial("inertia", "iyy", ""), ["'link_3'", "iyy=''"]),
    "inertia other": (_inertial("inertia", "ixy", "5.0"), ["'link_3'", "ixy=5", "ixy=0"]),
    "inertial origin inf": (_inertial("origin", "xyz", "inf 0 0"), ["'link_3'", "'inf 0 0'"]),
    "joint origin nan": (_joint("origin", "xyz", "nan 0 0"), ["'joint_C'", "'nan 0 0'"]),
    "joint axis garbage": (_joint("axis", "xyz", "a b c"), ["'joint_C'", "'a b c'"]),
    "joint type": (_joint(".", "type", "prismatic"), ["'joint_C'", "'prismatic'"]),
    "joint child": (_joint("child", "link", "link_4"), ["'joint_C'", "'link_4'", "'link_3'"]),
    "revolute without limit": (_joint(".", "type", "revolute"), ["'joint_C'", "<limit>"]),
    "mimic": (_append("joint[@name='joint_C']", '<mimic joint="joint_B" />'), ["<mimic>"]),
    "renamed joint": (_joint(".", "name", "joint_X"), ["missing 'joint_C'", "'joint_X'"]),
    "renamed link element": (
        _rename_link_element("link_3", "link_3x"),
        ["missing 'link_3'", "unexpected 'link_3x'"],
    ),
    "missing link": (_remove_link("link_4"), ["missing 'link_4'"]),
    "duplicate link": (_append(".", '<link name="link_2" />'), ["two links named 'link_2'"]),
    "loop link_radius nan": (_loop("link_radius", "nan"), ["link_radius='nan'", "positive"]),
    "loop link_radius inf": (_loop("link_radius", "inf"), ["link_radius='inf'"]),
    "loop link_radius negative": (_loop("link_radius", "-2.5"), ["link_radius='-2.5'"]),
    "loop link_radius empty": (_loop("link_radius", ""), ["link_radius=''"]),
    "loop link_radius other": (_loop("link_radius", "3.0"), ["radius 2.5", "link_radius 3"]),
    "loop joint_radius garbage": (_loop("joint_radius", "big"), ["joint_radius='big'"]),
    "loop density zero": (_loop("density", "0"), ["density='0'"]),
    "loop length_unit negative": (_loop("length_unit", "-0.001"), ["length_unit='-0.001'"]),
    "loop joint_masses negative": (
        _loop("joint_masses", "0 0 0 -1 0 0 0 0 0 0 0 0"),
        ["joint_masses=", "masses >= 0"],
    ),
    "loop joint_masses short": (_loop("joint_masses", "0 0"), ["joint_masses='0 0'", "12"]),
    "loop payload garbage": (_loop("payload", "heavy"), ["payload='heavy'"]),
    "loop other joint masses": (
        _loop("joint_masses", "0 0 0 0.1 0 0 0 0 0 0 0 0"),
        ["<inertial>", "joint masses"],
    ),
    "loop fixed_link garbage": (_loop("fixed_link", "one"), ["fixed_link='one'", "0..11"]),
    "loop fixed_link out of range": (_loop("fixed_link", "12"), ["fixed_link=12", "0..11"]),
    "loop end_effector_link negative": (_loop("end_effector_link", "-1"), ["'-1'"]),
    "loop tiny link_radius": (
        _loop("link_radius", "1e-300"),
        ["link_radius", "finite and non-zero"],
    ),
}


@pytest.mark.parametrize("case", OTHER_CASES)
def test_other_edits_are_rejected_before_the_geometry_parse(
    committed, case, geometry_parse_forbidden, capfd
):
    """Shapes, inertials, joints and loop attributes other than build_urdf's are one URDFError."""
    edit, fragments = OTHER_CASES[case]
    message = _rejected(_edited(committed, edit), capfd)
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def test_bad_limits_are_one_line_errors(paper_knot, capfd):
    """Limits that are not finite numbers, or missing, are named with their joint."""
    robot = lkm_pin.KnotManipulator(paper_knot, joint_limits={"D": (-0.5, 1.0)})
    for attribute, value in (("lower", "nan"), ("upper", "inf"), ("lower", ""), ("effort", "-1")):
        text = _edited(robot.urdf, _joint("limit", attribute, value, joint="joint_D"))
        message = _rejected(text, capfd)
        assert "'joint_D'" in message and attribute in message and repr(value) in message


def test_the_unmodified_file_reaches_the_geometry_parse(committed, geometry_parse_forbidden):
    """The guard of the tests above fires when reached: the unmodified file passes every check."""
    with pytest.raises(AssertionError, match="geometry parser"):
        LoopModel.from_urdf(committed)


def test_pinocchio_reads_the_document_as_checked(committed, capfd):
    """Attribute values as the XML parser normalises them: a literal tab separates numbers.

    The check reads a literal tab in an attribute as a space (XML normalisation);
    the C++ parser is given the checked document, so it does too and prints nothing.
    """
    old = '<origin xyz="75.0 0.0 0.0" rpy="0.0 0.0 0.0" />'
    assert old in committed
    text = committed.replace(old, '<origin xyz="75.0\t0.0  0.0" rpy="0.0 0.0 0.0" />')
    robot = lkm_pin.KnotManipulator.from_urdf(text)
    assert robot.clearance().distance == pytest.approx(45.0)
    assert capfd.readouterr().err == ""
    # A tab written as a character reference stays a tab, which the C++ parser rejects.
    message = _rejected(committed.replace(old, '<origin xyz="75.0&#9;0.0 0.0" />'), capfd)
    assert "'link_3'" in message and "'75.0\\t0.0 0.0'" in message


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (b"\xff\xfe<robot/>", "not UTF-8"),
        ("\ud800", "not valid Unicode"),
        ("<robot>&bogus;</robot>", "not a valid XML document"),
    ],
)
def test_undecodable_text_is_a_urdf_error(text, match):
    """Bytes that are not UTF-8 and text that cannot be encoded are URDFErrors."""
    with pytest.raises(URDFError, match=match):
        LoopModel.from_urdf(text)


@pytest.mark.parametrize("fixed_link", [0, 5])
def test_round_trips_for_every_cut_load(paper_knot, fixed_link):
    """Files written for every cut (and another fixed link) load with all 54 collision pairs."""
    robot = lkm_pin.KnotManipulator(
        paper_knot, fixed_link=fixed_link, joint_limits={"C": (-0.5, 1.0)}
    )
    for cut in paper_knot.labels:
        loaded = lkm_pin.KnotManipulator.from_urdf(robot.to_urdf(cut=cut))
        assert loaded.cut == cut
        assert len(loaded.loop.pair_links) == 54
        assert loaded.clearance().distance == pytest.approx(50.0 - 2 * robot.link_radius)


def test_unmodified_file_loads_with_its_geometry(committed):
    """The committed file loads; clearance 50 - 2 r over 54 pairs, as the issue expects."""
    robot = lkm_pin.KnotManipulator.from_urdf(committed)
    assert len(robot.loop.pair_links) == 54
    assert robot.clearance().distance == pytest.approx(45.0)


def test_an_equivalent_cylinder_orientation_loads(committed):
    """A stick cylinder turned end for end (z along -x) is the same cylinder and loads."""
    text = _edited(committed, _set("origin", "rpy", "0.0 -1.5707963267948966 0.0"))
    assert lkm_pin.KnotManipulator.from_urdf(text).clearance().distance == pytest.approx(45.0)


@pytest.mark.parametrize("where", ["collision", "visual"])
def test_meshes_are_rejected_before_any_urdf_parser(tmp_path, committed, monkeypatch, where):
    """No Pinocchio URDF parser is called for a file with a mesh, so none opens its file."""

    def forbidden(*args, **kwargs):
        raise AssertionError("a URDF parser read a file with a mesh")

    monkeypatch.setattr(pin, "buildModelFromXML", forbidden)
    monkeypatch.setattr(pin, "buildGeomFromUrdfString", forbidden)
    fifo = tmp_path / "mesh.stl"
    os.mkfifo(fifo)
    for filename in ("/etc/hostname", "../../etc/passwd", "/dev/zero", str(fifo)):
        text = _edited(committed, _shape(f'<mesh filename="{filename}" />', tag=where))
        with pytest.raises(URDFError, match=f"link 'link_3'.* {where} .*{filename}"):
            LoopModel.from_urdf(text)


@pytest.mark.parametrize(
    "edit",
    [
        _set("geometry/cylinder", "radius", "nan"),
        _shape('<mesh filename="/etc/hostname" />'),
        _shape('<mesh filename="{fifo}" />'),
    ],
    ids=["nan radius", "mesh", "fifo mesh"],
)
def test_cli_prints_one_line_and_exits_2(tmp_path, committed, edit):
    """Lkm info --urdf-file BAD: exactly one line on stderr naming the link, exit status 2."""
    fifo = tmp_path / "mesh.stl"
    os.mkfifo(fifo)
    path = tmp_path / "bad.urdf"
    path.write_text(_edited(committed, edit).replace("{fifo}", str(fifo)))
    result = subprocess.run(
        [sys.executable, "-m", "lkm_pin.cli", "info", "--urdf-file", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert "link 'link_3'" in lines[0]
    assert result.stdout == ""


def test_a_consistent_oversized_radius_reports_the_radius_that_fits(paper_robot):
    """A file whose cylinders and link_radius are both 1000: the largest radius is 25, not < 0."""
    loop = paper_robot.loop
    text = build_urdf(
        loop.knot,
        cut=loop.cut,
        fixed_link=loop.fixed_link,
        end_effector_link=loop.end_effector_link,
        active=paper_robot.actuation.active,
        joint_limits=loop.limits,
        link_radius=1000.0,
        joint_radius=2000.0,
        mass=MassModel(),
    )
    with pytest.raises(InterferenceError) as info:
        LoopModel.from_urdf(text)
    assert info.value.largest_radius == pytest.approx(25.0)
    assert "the largest radius that fits is 25 " in str(info.value)


@pytest.mark.parametrize("largest", [-972.5, 0.0, float("nan")])
def test_interference_error_never_prints_a_radius_that_does_not_fit(largest):
    """When no positive radius fits, the message says so instead of printing a bound."""
    error = InterferenceError(("LA", "BC"), -1950.0, 2.5, largest)
    message = str(error)
    assert "largest radius that fits" not in message
    assert "-972.5" not in message and "nan" not in message
    assert "no" in message and "radius" in message
    assert error.largest_radius == 0.0


def test_interference_error_with_a_radius_that_fits_names_it():
    """The usual case keeps its bound."""
    message = str(InterferenceError(("LA", "BC"), -2.0, 26.0, 25.0))
    assert "the largest radius that fits is 25 (valid: 0 < link_radius < 25)" in message
    assert np.isclose(InterferenceError(("LA", "BC"), -2.0, 26.0, 25.0).largest_radius, 25.0)


BAD_NUMBERS = ("nan", "inf", "-inf", "", "abc", "1e400", "2.5 ", "1 2", "0x1", "1_0", "+")


def _numeric(value: str) -> bool:
    try:
        return bool(value.split()) and all(np.isfinite(float(word)) for word in value.split())
    except ValueError:
        return False


def test_every_number_of_the_file_is_checked(committed, capfd):
    """Each numeric attribute of the file, spoiled in turn, is one URDFError on one line."""
    root = ET.fromstring(committed)
    numeric = [
        (index, key)
        for index, element in enumerate(root.iter())
        for key, value in element.attrib.items()
        if key not in ("name", "label", "knot") and _numeric(value)
    ]
    assert len(numeric) > 300
    for count, (index, key) in enumerate(numeric):
        spoiled = ET.fromstring(committed)
        element = list(spoiled.iter())[index]
        value = BAD_NUMBERS[count % len(BAD_NUMBERS)]
        element.set(key, value)
        message = _rejected(ET.tostring(spoiled, encoding="unicode"), capfd)
        assert f"{key}={value!r}" in message, (element.tag, key, value, message)
