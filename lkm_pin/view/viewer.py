"""Meshcat view of a knot manipulator, served to a browser from a local server.

:class:`Viewer` starts a Meshcat server bound to 127.0.0.1 (or connects to a
running ``meshcat-server`` given its zmq URL), loads the manipulator's URDF
visual geometry through Pinocchio's ``MeshcatVisualizer`` (stick cylinders,
joint spheres: red where active, as in the paper's Fig. 2), and adds the fixed
frame's axes at joint A, an arrow along each joint axis and stroke-drawn joint
labels A, B, C, ... The whole scene is scaled to about 2 Meshcat units and
centred, whatever the knot's unit of length.

:func:`snapshot` renders the scene to a PNG through headless Chromium.

This module is the only one that imports meshcat; the analyses never import it.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import math
import os
import queue
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import urlparse

import meshcat
import meshcat.animation
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import zmq
from numpy.typing import ArrayLike, NDArray
from pinocchio.visualize import MeshcatVisualizer

from ..errors import InputError, ViewerError
from ..files import atomic_path
from ..inputs import as_real_array

if TYPE_CHECKING:
    from ..analysis.dynamics import Simulation
    from ..analysis.modes import ModeSet
    from ..manipulator import KnotManipulator
    from ..screws import Twist
    from .control import Controller

#: Seconds to wait for a Meshcat server to start or answer.
SERVER_TIMEOUT = 30.0
#: Size of the knot in the scene [Meshcat units] after scaling.
SCENE_SIZE = 2.0
#: Colours (0xRRGGBB).
AXIS_COLOUR = 0x333333
LABEL_COLOUR = 0x111111
TWIST_COLOUR = 0x10A040
MODE_COLOUR = 0xE08020
#: Direction the camera looks from, in the fixed frame (x, y, z), and its distance
#: from the knot's centre [Meshcat units]; labels face this direction.
VIEW_FROM = np.array([1.0, -1.6, 0.9])
CAMERA_DISTANCE = 3.0
#: Chromium flags that render WebGL headless on these machines.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
)

ROOT = "lkm"


class _Server:
    """A ``lkm_pin.view.meshcat_server`` subprocess and its URLs."""

    def __init__(self, host: str, port: int | None, zmq_port: int | None, timeout: float) -> None:
        args = [
            sys.executable,
            "-u",
            "-m",
            "lkm_pin.view.meshcat_server",
            "--host",
            host,
            "--parent",
            str(os.getpid()),
        ]
        if port is not None:
            args += ["--port", str(port)]
        if zmq_port is not None:
            args += ["--zmq-port", str(zmq_port)]
        # The server logs every websocket to stderr: a file, so that no pipe fills up.
        self._log = tempfile.TemporaryFile(mode="w+")
        try:
            # A session of its own: a Ctrl-C in the terminal is the owner's to handle
            # (it stops the server); the server's watchdog covers an owner killed outright.
            self.process = subprocess.Popen(
                args, stdout=subprocess.PIPE, stderr=self._log, text=True, start_new_session=True
            )
        except OSError as exc:
            raise ViewerError(
                f"cannot start the Meshcat server ({' '.join(args)}): {exc}"
            ) from None
        # A thread reads stdout (so that the deadline holds even if the server prints
        # nothing, and so that nothing it prints later can block it).
        self._started = False
        self._lines: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._pump, daemon=True).start()
        try:
            self._wait_for_urls(timeout)
        except BaseException:  # a failure or a Ctrl-C during start-up: no server left behind
            self.stop()
            raise
        self._started = True

    def _wait_for_urls(self, timeout: float) -> None:
        lines: dict[str, str] = {}
        deadline = time.monotonic() + timeout
        while "web_url" not in lines:
            try:
                line = self._lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise ViewerError(
                    f"the Meshcat server did not start within {timeout:g} s"
                ) from None
            if line is None:  # stdout closed: the server ended
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.process.wait(timeout=5)
                self._log.seek(0)
                errors = self._log.read()
                raise ViewerError(
                    f"the Meshcat server exited with status {self.process.returncode}: "
                    f"{errors.strip()[-500:]}"
                )
            line = line.strip()
            if line.startswith("error="):
                raise ViewerError(line[len("error=") :])
            if "=" in line:
                key, value = line.split("=", 1)
                lines[key] = value
        self.zmq_url, self.web_url = lines["zmq_url"], lines["web_url"]
        #: Where the control page's owner connects (None for a server without one).
        self.control_zmq_url = lines.get("control_zmq_url")

    def _pump(self) -> None:
        with contextlib.suppress(ValueError, OSError):
            for line in self.process.stdout or ():
                if not self._started:
                    self._lines.put(line)
        self._lines.put(None)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process.stdout is not None:
            self.process.stdout.close()
        self._log.close()


def _check_server(zmq_url: str, timeout: float) -> str:
    """Ask a running Meshcat server for its web URL, failing clearly if none answers."""
    parsed = urlparse(zmq_url)
    if parsed.scheme != "tcp" or not parsed.hostname or not parsed.port:
        raise ViewerError(f"zmq_url must look like tcp://127.0.0.1:6000, got {zmq_url!r}")
    try:
        with socket.create_connection((parsed.hostname, parsed.port), timeout=timeout):
            pass
    except OSError as exc:
        raise ViewerError(
            f"no Meshcat server listens at {zmq_url} ({exc.strerror or exc}); "
            "start one with `meshcat-server` or pass zmq_url=None"
        ) from None
    context: zmq.Context = zmq.Context.instance()
    request = context.socket(zmq.REQ)
    request.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
    request.setsockopt(zmq.LINGER, 0)
    try:
        request.connect(zmq_url)
        request.send(b"url")
        return str(request.recv().decode())
    except zmq.Again:
        raise ViewerError(f"the server at {zmq_url} did not answer as Meshcat does") from None
    finally:
        request.close()


# A minimal stroke font: polylines in a 0.6 x 1 box, for labels and twist captions.
_O = [(0.1, 0), (0, 0.1), (0, 0.9), (0.1, 1), (0.5, 1), (0.6, 0.9), (0.6, 0.1), (0.5, 0), (0.1, 0)]
_P = [(0, 0), (0, 1), (0.5, 1), (0.6, 0.9), (0.6, 0.6), (0.5, 0.5), (0, 0.5)]
_C = [(0.6, 0.9), (0.5, 1), (0.1, 1), (0, 0.9), (0, 0.1), (0.1, 0), (0.5, 0), (0.6, 0.1)]
_S = [
    (0.6, 0.9),
    (0.5, 1),
    (0.1, 1),
    (0, 0.9),
    (0, 0.6),
    (0.1, 0.5),
    (0.5, 0.5),
    (0.6, 0.4),
    (0.6, 0.1),
    (0.5, 0),
    (0.1, 0),
    (0, 0.1),
]
STROKES: dict[str, list[list[tuple[float, float]]]] = {
    "A": [[(0, 0), (0.3, 1), (0.6, 0)], [(0.12, 0.4), (0.48, 0.4)]],
    "B": [
        [(0, 0), (0, 1), (0.45, 1), (0.55, 0.9), (0.55, 0.6), (0.45, 0.5), (0, 0.5)],
        [(0.45, 0.5), (0.6, 0.4), (0.6, 0.1), (0.5, 0), (0, 0)],
    ],
    "C": [_C],
    "D": [[(0, 0), (0, 1), (0.4, 1), (0.6, 0.8), (0.6, 0.2), (0.4, 0), (0, 0)]],
    "E": [[(0.6, 0), (0, 0), (0, 1), (0.6, 1)], [(0, 0.5), (0.45, 0.5)]],
    "F": [[(0, 0), (0, 1), (0.6, 1)], [(0, 0.5), (0.45, 0.5)]],
    "G": [[*_C[:-1], (0.6, 0.1), (0.6, 0.45), (0.35, 0.45)]],
    "H": [[(0, 0), (0, 1)], [(0.6, 0), (0.6, 1)], [(0, 0.5), (0.6, 0.5)]],
    "I": [[(0.3, 0), (0.3, 1)], [(0.1, 0), (0.5, 0)], [(0.1, 1), (0.5, 1)]],
    "J": [[(0.6, 1), (0.6, 0.15), (0.45, 0), (0.15, 0), (0, 0.15)]],
    "K": [[(0, 0), (0, 1)], [(0.6, 1), (0, 0.4)], [(0.2, 0.6), (0.6, 0)]],
    "L": [[(0, 1), (0, 0), (0.6, 0)]],
    "M": [[(0, 0), (0, 1), (0.3, 0.5), (0.6, 1), (0.6, 0)]],
    "N": [[(0, 0), (0, 1), (0.6, 0), (0.6, 1)]],
    "O": [_O],
    "P": [_P],
    "Q": [_O, [(0.4, 0.2), (0.65, -0.05)]],
    "R": [_P, [(0.3, 0.5), (0.6, 0)]],
    "S": [_S],
    "T": [[(0, 1), (0.6, 1)], [(0.3, 1), (0.3, 0)]],
    "U": [[(0, 1), (0, 0.1), (0.1, 0), (0.5, 0), (0.6, 0.1), (0.6, 1)]],
    "V": [[(0, 1), (0.3, 0), (0.6, 1)]],
    "W": [[(0, 1), (0.15, 0), (0.3, 0.5), (0.45, 0), (0.6, 1)]],
    "X": [[(0, 0), (0.6, 1)], [(0, 1), (0.6, 0)]],
    "Y": [[(0, 1), (0.3, 0.5), (0.6, 1)], [(0.3, 0.5), (0.3, 0)]],
    "Z": [[(0, 1), (0.6, 1), (0, 0), (0.6, 0)]],
    "0": [_O, [(0.05, 0.1), (0.55, 0.9)]],
    "1": [[(0.15, 0.8), (0.3, 1), (0.3, 0)], [(0.1, 0), (0.5, 0)]],
    "2": [[(0, 0.9), (0.1, 1), (0.5, 1), (0.6, 0.9), (0.6, 0.6), (0, 0), (0.6, 0)]],
    "3": [
        [
            (0, 1),
            (0.6, 1),
            (0.3, 0.55),
            (0.5, 0.55),
            (0.6, 0.45),
            (0.6, 0.1),
            (0.5, 0),
            (0.1, 0),
            (0, 0.1),
        ]
    ],
    "4": [[(0.45, 0), (0.45, 1), (0, 0.3), (0.6, 0.3)]],
    "5": [[(0.6, 1), (0, 1), (0, 0.55), (0.5, 0.55), (0.6, 0.45), (0.6, 0.1), (0.5, 0), (0, 0)]],
    "6": [
        [
            (0.55, 1),
            (0.15, 1),
            (0, 0.8),
            (0, 0.1),
            (0.1, 0),
            (0.5, 0),
            (0.6, 0.1),
            (0.6, 0.4),
            (0.5, 0.5),
            (0, 0.5),
        ]
    ],
    "7": [[(0, 1), (0.6, 1), (0.2, 0)]],
    "8": [
        [
            (0.1, 0.5),
            (0, 0.6),
            (0, 0.9),
            (0.1, 1),
            (0.5, 1),
            (0.6, 0.9),
            (0.6, 0.6),
            (0.5, 0.5),
            (0.1, 0.5),
            (0, 0.4),
            (0, 0.1),
            (0.1, 0),
            (0.5, 0),
            (0.6, 0.1),
            (0.6, 0.4),
            (0.5, 0.5),
        ]
    ],
    "9": [
        [
            (0.6, 0.5),
            (0.1, 0.5),
            (0, 0.6),
            (0, 0.9),
            (0.1, 1),
            (0.5, 1),
            (0.6, 0.9),
            (0.6, 0.1),
            (0.5, 0),
            (0.05, 0),
        ]
    ],
    "=": [[(0.05, 0.35), (0.55, 0.35)], [(0.05, 0.65), (0.55, 0.65)]],
    "-": [[(0.05, 0.5), (0.55, 0.5)]],
    "+": [[(0.05, 0.5), (0.55, 0.5)], [(0.3, 0.25), (0.3, 0.75)]],
    ".": [[(0.25, 0), (0.35, 0), (0.35, 0.1), (0.25, 0.1), (0.25, 0)]],
    " ": [],
}


def text_segments(text: str, height: float) -> NDArray[np.float64]:
    """(k, 2) endpoints (pairs of rows) of the strokes of text in the plane, left-aligned at 0."""
    points: list[tuple[float, float]] = []
    for index, char in enumerate(text.upper()):
        for line in STROKES.get(char, STROKES["-"]):
            for a, b in itertools.pairwise(line):
                points += [(0.85 * index + a[0], a[1]), (0.85 * index + b[0], b[1])]
    return np.array(points, dtype=float).reshape(-1, 2) * height


def _view_basis() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Right and up unit vectors of the plane facing the default view direction."""
    towards_camera = VIEW_FROM / np.linalg.norm(VIEW_FROM)
    up = np.array([0.0, 0.0, 1.0]) - towards_camera[2] * towards_camera
    up /= np.linalg.norm(up)
    return np.cross(up, towards_camera), up


def _prisms(points: NDArray[np.float64], radius: float) -> tuple[NDArray, NDArray]:
    """Vertices and triangles of a square prism of half-width radius along each stick of a loop."""
    vertices: list[NDArray[np.float64]] = []
    faces: list[tuple[int, int, int]] = []
    for i in range(len(points)):
        a, b = points[i], points[(i + 1) % len(points)]
        axis = (b - a) / np.linalg.norm(b - a)
        helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
        u = np.cross(axis, helper)
        u *= radius / np.linalg.norm(u)
        w = np.cross(axis, u)
        corners = [u + w, u - w, -u - w, -u + w]
        base = len(vertices)
        vertices += [a + c for c in corners] + [b + c for c in corners]
        for j in range(4):
            k = (j + 1) % 4
            faces += [(base + j, base + k, base + 4 + k), (base + j, base + 4 + k, base + 4 + j)]
        faces += [(base, base + 2, base + 1), (base, base + 3, base + 2)]
        faces += [(base + 4, base + 5, base + 6), (base + 4, base + 6, base + 7)]
    return np.array(vertices, dtype=np.float32), np.array(faces, dtype=np.uint32)


def _line_object(points: NDArray[np.float64], colour: int) -> mg.LineSegments:
    return mg.LineSegments(
        mg.PointsGeometry(np.asarray(points, dtype=np.float32).T),
        mg.LineBasicMaterial(color=colour, linewidth=2),
    )


class Viewer:
    """A knot manipulator in a Meshcat scene.

    Args:
        robot: The manipulator.
        zmq_url: Connect to this running Meshcat server (``tcp://host:port``)
            instead of starting one.
        host: Address the started server listens on (default loopback only).
        port: Web port of the started server (default: the first free from 7000).
        axes: Draw an arrow along each joint axis.
        labels: Draw the joint labels.

    Raises:
        ViewerError: If the server cannot be started or reached, or the port is in use.

    The server the viewer starts is stopped by :meth:`close`, by leaving a
    ``with`` block, when the viewer is garbage collected (not while it serves
    the control page, whose controller holds it), at interpreter exit, and
    (through its watchdog) when this process dies.
    """

    def __init__(
        self,
        robot: KnotManipulator,
        zmq_url: str | None = None,
        *,
        host: str = "127.0.0.1",
        port: int | None = None,
        axes: bool = True,
        labels: bool = True,
    ) -> None:
        self.robot = robot
        #: The control page's state while :meth:`control` serves it, else None.
        self.controller: Controller | None = None
        self._server: _Server | None = None
        if zmq_url is None:
            self._server = _Server(host, port, None, SERVER_TIMEOUT)
            zmq_url = self._server.zmq_url
            self._finalizer = weakref.finalize(self, self._server.stop)
        else:
            _check_server(zmq_url, SERVER_TIMEOUT)
            self._finalizer = weakref.finalize(self, lambda: None)
        try:
            self._build(zmq_url, axes, labels)
        except BaseException:  # a failure or a Ctrl-C while the scene is built: stop the server
            self._finalizer()
            raise

    def _build(self, zmq_url: str, axes: bool, labels: bool) -> None:
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
            self.meshcat = meshcat.Visualizer(zmq_url=zmq_url)
        robot = self.robot
        model = robot.model
        # The URDF's visual geometry (sticks, red and grey joint spheres); the collision
        # model is the loop model's own capsules.
        self.visual_model = pin.buildGeomFromUrdfString(model, robot.urdf, pin.GeometryType.VISUAL)
        self.visualizer = MeshcatVisualizer(model, robot.loop.geometry, self.visual_model)
        self.visualizer.initViewer(viewer=self.meshcat)
        self.visualizer.loadViewerModel(rootNodeName=f"{ROOT}/robot")
        # The capsules of the collision model would hide in the sticks, but cost as
        # much to draw again: shown on request only (Meshcat shows every node).
        self.visualizer.displayCollisions(False)
        self._nodes = [
            self.visualizer.getViewerNodeName(g, pin.GeometryType.VISUAL)
            for g in self.visual_model.geometryObjects
        ]
        self._axes, self._labels = axes, labels
        self._local_axes = _local_axes(robot)
        self._twist_count = 0
        self._place_scene()
        self._draw_static()
        self.show(None)

    # ------------------------------------------------------------------ scene

    def _place_scene(self) -> None:
        vertices = self.robot.knot.vertices
        low, high = vertices.min(axis=0), vertices.max(axis=0)
        self.extent = float(np.max(high - low))
        self.scale = SCENE_SIZE / self.extent
        centre = 0.5 * (low + high)
        T = np.eye(4)
        T[:3, :3] *= self.scale
        T[:3, 3] = -self.scale * centre
        self.meshcat[ROOT].set_transform(T)
        floor = np.eye(4)
        floor[2, 3] = -0.5 * self.scale * float(high[2] - low[2])
        self.meshcat["/Grid"].set_transform(floor)  # the ground grid just under the knot
        self.set_camera(VIEW_FROM)

    def set_camera(self, direction: ArrayLike, distance: float = CAMERA_DISTANCE) -> None:
        """Look at the knot's centre from this direction of the fixed frame (x, y, z)."""
        d = np.asarray(direction, dtype=float)
        d = distance * d / np.linalg.norm(d)
        # The camera node is in three.js's y-up frame: (x, y, z) -> (x, z, -y).
        self.meshcat["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(d[0]), float(d[2]), float(-d[1])]
        )

    def _draw_static(self) -> None:
        knot = self.robot.knot
        size = float(knot.lengths.min())
        # The fixed frame at A: its x and y arms run along the two sticks at A, so they
        # are drawn longer than those sticks to show; meshcat's own origin triad would
        # sit at the scene centre and read as the fixed frame, so it is hidden.
        arms = 1.25 * float(max(knot.lengths[0], knot.lengths[-1]))
        self.meshcat[f"{ROOT}/fixed_frame_A"].set_object(mg.triad(arms))
        self.meshcat["/Axes"].set_property("visible", False)
        self.arrow_length = 0.45 * size
        self.label_height = 0.22 * size
        if self._axes:
            shaft = _line_object(np.array([[0, 0, 0], [0, 0, self.arrow_length]]), AXIS_COLOUR)
            head = mg.Cylinder(
                0.25 * self.arrow_length, radiusTop=0.0, radiusBottom=0.08 * self.arrow_length
            )
            # meshcat cylinders run along y; turn the cone onto z and put it at the tip.
            tip = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)
            tip[2, 3] = self.arrow_length
            for label in knot.labels:
                node = self.meshcat[f"{ROOT}/joint_axes/{label}"]
                node["shaft"].set_object(shaft)
                node["head"].set_object(head, mg.MeshLambertMaterial(color=AXIS_COLOUR))
                node["head"].set_transform(tip)
        if self._labels:
            right, up = _view_basis()
            for label in knot.labels:
                flat = text_segments(label, self.label_height)
                points = flat[:, :1] * right + flat[:, 1:] * up
                self.meshcat[f"{ROOT}/labels/{label}"].set_object(
                    _line_object(points, LABEL_COLOUR)
                )

    def _extras(self, q: ArrayLike | None, data: pin.Data | None = None) -> dict[str, NDArray]:
        """Transforms (in the scaled root frame) of the joint arrows and labels at q.

        Runs forward kinematics on ``data`` (default the visualiser's).
        """
        robot = self.robot
        data = self.visualizer.data if data is None else data
        pin.forwardKinematics(robot.model, data, robot.to_pinocchio(q))
        placements = [data.oMi[j] for j in robot.joint_ids]
        positions = np.array([M.translation for M in placements])
        transforms: dict[str, NDArray[np.float64]] = {}
        if self._axes:
            for label, M, local, p in zip(
                robot.labels, placements, self._local_axes, positions, strict=True
            ):
                T = np.eye(4)
                T[:3, :3] = _rotation_from_z(M.rotation @ local)
                T[:3, 3] = p
                transforms[f"{ROOT}/joint_axes/{label}"] = T
        if self._labels:
            away = positions - positions.mean(axis=0)
            away /= np.maximum(np.linalg.norm(away, axis=1), 1e-12)[:, None]
            for label, p, a in zip(robot.labels, positions, away, strict=True):
                T = np.eye(4)
                T[:3, 3] = p + 0.8 * self.label_height * a
                transforms[f"{ROOT}/labels/{label}"] = T
        return transforms

    def _transforms(
        self, q: ArrayLike | None, data: pin.Data, visual_data: pin.GeometryData
    ) -> dict[str, NDArray[np.float64]]:
        """Every moving node's transform at q: the robot's visual geometry, arrows and labels."""
        transforms = self._extras(q, data)  # runs forward kinematics on data
        pin.updateGeometryPlacements(self.robot.model, data, self.visual_model, visual_data)
        for node, placement in zip(self._nodes, visual_data.oMg, strict=True):
            transforms[node] = placement.homogeneous
        return transforms

    def show(self, q: ArrayLike | None = None) -> None:
        """Show the configuration q (loop order, default home)."""
        q_pin = self.robot.to_pinocchio(q)
        self.visualizer.display(q_pin)
        for node, T in self._extras(q).items():
            self.meshcat[node].set_transform(T)

    def show_twist(self, twist: Twist, name: str = "end_effector") -> str:
        """Draw a twist's screw axis: a line through ``axis_point`` along omega.

        The node is named after the twist's pitch and amplitude, and a caption
        with both is drawn beside the axis. Returns the node path.
        """
        if twist.axis_point is None or twist.direction is None:
            raise InputError("twist", twist, "a twist with rotation (a screw axis to draw)")
        return self._draw_twist(self.meshcat, twist, f"{ROOT}/twists/{name}")

    def _draw_twist(self, scene: meshcat.Visualizer, twist: Twist, node: str) -> str:
        """Draw a twist with rotation under node of scene (see :meth:`show_twist`)."""
        point, direction = twist.axis_point, twist.direction
        assert point is not None and direction is not None
        half = self.extent
        pitch, amplitude = twist.pitch, twist.amplitude
        scene[node].delete()
        path = f"{node}/screw axis h={pitch:.4g} A={amplitude:.4g}"
        line = np.array([point - half * direction, point + half * direction])
        scene[path].set_object(_line_object(line, TWIST_COLOUR))
        right, up = _view_basis()
        height = 0.7 * self.label_height
        flat = text_segments(f"H={pitch:.3g} A={amplitude:.3g}", height)
        # Caption left of the axis, a little above the point nearest the knot's centre.
        centre = self.robot.knot.vertices.mean(axis=0)
        nearest = point + float((centre - point) @ direction) * direction
        anchor = nearest - (0.35 * half if direction @ up < 0 else -0.35 * half) * direction
        width = float(flat[:, 0].max()) + 0.5 * height  # right-aligned, left of the axis
        caption = anchor + (flat[:, :1] - width) * right + flat[:, 1:] * up
        scene[f"{node}/caption"].set_object(_line_object(caption, TWIST_COLOUR))
        return path

    def show_points(self, points: ArrayLike, name: str = "points", colour: int = 0x2060C0) -> None:
        """Draw a cloud of points given in the fixed frame [length] (for example a workspace)."""
        cloud = np.asarray(points, dtype=float)
        if cloud.ndim != 2 or cloud.shape[1] != 3:
            raise InputError("points", getattr(cloud, "shape", points), "a (k, 3) array of points")
        colours = np.tile(
            np.array([((colour >> s) & 255) / 255 for s in (16, 8, 0)]), (len(cloud), 1)
        )
        geometry = mg.PointsGeometry(cloud.T.astype(np.float32), color=colours.T.astype(np.float32))
        size = 0.01 * self.extent
        self.meshcat[f"{ROOT}/{name}"].set_object(mg.Points(geometry, mg.PointsMaterial(size=size)))

    def show_modes(self, modes: ModeSet | ArrayLike, spacing: float = 1.25) -> list[str]:
        """Show assembly modes side by side, each captioned with its number and sigma.

        The first mode is shown on the robot itself (with its joint axes and
        labels); each other is drawn beside it, along the view's horizontal,
        alternately right and left, ``spacing`` times the knot's extent apart:
        its sticks as one orange mesh of square prisms of the stick radius, its
        joints as points (active red, passive grey). The camera moves back to
        take in the row. ``modes`` is a :class:`~lkm_pin.analysis.modes.ModeSet`
        or a (k, n) array of configurations. Returns the node path of each mode.
        """
        if hasattr(modes, "configurations"):
            Q = np.asarray(modes.configurations, dtype=float)
            sigmas = [m.sigma for m in modes]  # type: ignore[union-attr]
        else:
            Q = as_real_array(modes)
            sigmas = None
        if Q.ndim != 2 or Q.shape[1] != self.robot.n or len(Q) < 1 or not np.isfinite(Q).all():
            raise InputError(
                "modes",
                getattr(Q, "shape", modes),
                f"a ModeSet with a mode or a (k, {self.robot.n}) array of configurations",
            )
        if not (isinstance(spacing, int | float) and math.isfinite(spacing) and spacing > 0):
            raise InputError("spacing", spacing, "a positive multiple of the knot's extent")
        robot = self.robot
        self.meshcat[f"{ROOT}/modes"].delete()
        right, up = _view_basis()
        low, high = robot.knot.vertices.min(axis=0), robot.knot.vertices.max(axis=0)
        centre = 0.5 * (low + high)
        self.show(Q[0])
        paths = [f"{ROOT}/robot"]
        height = 0.9 * self.label_height
        sides = [0] + [(1 if k % 2 else -1) * ((k + 1) // 2) for k in range(1, len(Q))]
        for k, (q, side) in enumerate(zip(Q, sides, strict=True)):
            offset = side * spacing * self.extent * right
            node = f"{ROOT}/modes/{k + 1}"
            if k > 0:
                self._draw_copy(self.meshcat, node, q, offset, MODE_COLOUR)
                paths.append(node)
            text = f"mode {k + 1}" + ("" if sigmas is None else f" s={sigmas[k]:.2g}")
            flat = text_segments(text, height)
            width = float(flat[:, 0].max())
            anchor = centre + offset + 0.62 * self.extent * up - 0.5 * width * right
            caption = anchor + flat[:, :1] * right + flat[:, 1:] * up
            self.meshcat[f"{ROOT}/modes/captions/{k + 1}"].set_object(
                _line_object(caption, LABEL_COLOUR)
            )
        reach = max(abs(side) for side in sides)
        self.set_camera(VIEW_FROM, CAMERA_DISTANCE * (1.0 + 0.8 * spacing * reach))
        return paths

    def _draw_copy(
        self,
        scene: meshcat.Visualizer,
        node: str,
        q: NDArray[np.float64],
        offset: NDArray[np.float64] | float,
        colour: int,
        opacity: float = 1.0,
    ) -> None:
        """A copy of the loop at q under node, moved by offset.

        Its sticks are one mesh of square prisms of the stick radius, its joints
        points (active red, passive grey).
        """
        robot = self.robot
        points = robot.joint_positions(q) + offset
        vertices, faces = _prisms(points, robot.link_radius)
        scene[f"{node}/sticks"].set_object(
            mg.TriangularMeshGeometry(vertices, faces),
            mg.MeshLambertMaterial(color=colour, opacity=opacity),
        )
        active = np.zeros(robot.n, dtype=bool)
        active[robot.active_columns] = True
        colours = np.where(active[:, None], [[0.85, 0.1, 0.1]], [[0.8, 0.8, 0.8]])
        joints = mg.PointsGeometry(points.T.astype(np.float32), color=colours.T.astype(np.float32))
        scene[f"{node}/joints"].set_object(
            mg.Points(joints, mg.PointsMaterial(size=4.0 * robot.link_radius * self.scale))
        )

    def play(
        self,
        configurations: ArrayLike | Simulation,
        fps: float = 30.0,
        live: bool = False,
        *,
        dt: float | None = None,
        times: ArrayLike | None = None,
    ) -> NDArray[np.intp]:
        """Animate a (T, n) sequence of closed configurations (loop order) at ``fps``.

        Without ``dt`` or ``times`` every row is a frame, shown ``1 / fps`` s
        after the one before (a tracked path). With the rows' times, given as
        ``times`` ((T,) increasing [s]) or as a step ``dt`` (row k at k dt), the
        motion plays in real time: the frames are taken at 0, 1/fps, 2/fps, ...
        up to the last time, each the row nearest that time, and the last row
        if no frame fell on it (a simulation at dt = 1 ms played at 30 fps
        shows every 33rd row; a row is repeated if the rows are further apart
        than a frame). A
        :class:`~lkm_pin.analysis.dynamics.Simulation` may be passed as it is:
        its configurations are played at its own times.

        By default the frames are sent as one Meshcat animation, which the
        browser plays with its own controls (Animations > play, time scale,
        loop). With ``live=True`` they are shown one by one from Python, one
        every ``1 / fps`` s. Either way the scene ends on the last row.

        Returns:
            The row index shown at each frame.

        Raises:
            InputError: For a sequence that is not (T, n) finite numbers, a
                frame that does not close the loop, an fps that is not a
                positive finite number, a ``dt`` that is not a positive finite
                step, ``times`` that are not T finite increasing numbers, or
                both ``dt`` and ``times``.
        """
        if hasattr(configurations, "configurations") and hasattr(configurations, "times"):
            if dt is not None or times is not None:
                raise InputError(
                    "dt, times", (dt, times), "none with a Simulation (it has its own times)"
                )
            times = np.asarray(configurations.times, dtype=float)
            configurations = configurations.configurations
        Q = as_real_array(configurations)
        if Q.ndim != 2 or Q.shape[1] != self.robot.n or not np.isfinite(Q).all() or len(Q) < 1:
            raise InputError(
                "configurations",
                getattr(Q, "shape", configurations),
                f"a (T, {self.robot.n}) array of finite configurations",
            )
        if isinstance(fps, bool) or not (
            isinstance(fps, (int, float, np.integer, np.floating)) and 0 < fps < math.inf
        ):
            raise InputError("fps", fps, "a positive finite frame rate [frames/s]")
        rows = _frame_rows(len(Q), float(fps), dt, times)
        from ..model import CLOSURE_TOLERANCE

        for row in np.unique(rows):
            error = self.robot.closure_error_norm(Q[row])
            if not error <= CLOSURE_TOLERANCE:
                raise InputError(
                    f"configurations[{row}]",
                    np.round(Q[row], 6).tolist(),
                    f"a closed configuration (its closure error is {error:.3g} > "
                    f"{CLOSURE_TOLERANCE:g})",
                )
        if live:
            start = time.monotonic()
            for frame, row in enumerate(rows):
                delay = start + frame / fps - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                self.show(Q[row])
            return rows
        animation = meshcat.animation.Animation(default_framerate=fps)
        data, visual_data = self.visualizer.data, self.visualizer.visual_data
        for frame, row in enumerate(rows):
            with animation.at_frame(self.meshcat, frame) as node_frame:
                for node, T in self._transforms(Q[row], data, visual_data).items():
                    node_frame[node].set_transform(T)
        self.meshcat.set_animation(animation, play=True, repetitions=1)
        self.show(Q[rows[-1]])
        return rows

    # ------------------------------------------------------------------ control

    def control(self, q: ArrayLike | None = None, *, check_interference: bool = True) -> str:
        """Serve the control page, from which a browser moves the active joints.

        The page (at :attr:`control_url`) shows this scene beside one slider
        and one numeric entry per active joint, ranging over the joint's limits
        (else -pi..pi), and readouts of the configuration. Each move tracks the
        loop from its current configuration to the new active angles on its
        branch (:meth:`~lkm_pin.KnotManipulator.track`); a move that would
        reach a singularity, an interference (unless ``check_interference`` is
        False) or a joint limit stops at the last safe configuration, and the
        page says why. The same server answers scripts: ``POST
        {control_url}/active`` and ``GET {control_url}/state`` (see
        :mod:`lkm_pin.view.control`); the state is also :attr:`controller`'s.
        Calling it again starts over from q (a q refused leaves the page as it
        was). While it serves the page the viewer is kept alive (its controller
        holds it) until :meth:`stop_control` or :meth:`close`.

        Args:
            q: The closed configuration to start from (default home).
            check_interference: Stop moves before two links would touch.

        Returns:
            The control page's URL.

        Raises:
            ViewerError: If this viewer connected to a server it did not start.
            InputError: If q is not a closed configuration within the limits,
                free of interference, where J_p is regular.
        """
        from .control import Controller

        if self._server is None or self._server.control_zmq_url is None:
            raise ViewerError(
                "the control page is served by the viewer's own server: create the Viewer "
                "without zmq_url"
            )
        start = Controller.check_start(self.robot, q, check_interference)  # before stopping
        self.stop_control()
        self.controller = Controller(
            self, start, check_interference, self._server.control_zmq_url, SERVER_TIMEOUT
        )
        url = self.control_url
        assert url is not None
        return url

    @property
    def control_url(self) -> str | None:
        """Address of the control page while :meth:`control` serves it, else None."""
        if self.controller is None:
            return None
        return self.url.removesuffix("/").removesuffix("static") + "control"

    def stop_control(self) -> None:
        """Stop serving the control page (the scene stays)."""
        if self.controller is not None:
            self.controller.close()
            self.controller = None

    # ------------------------------------------------------------------ server

    @property
    def url(self) -> str:
        """Address of the page showing the scene."""
        return str(self.meshcat.url())

    @property
    def owns_server(self) -> bool:
        """Whether this viewer started (and will stop) its server."""
        return self._server is not None

    @property
    def server_pid(self) -> int | None:
        """Process id of the server this viewer started (None if it connected to one)."""
        return None if self._server is None else self._server.process.pid

    def close(self) -> None:
        """Stop the server this viewer started (a no-op for a server it connected to)."""
        self.stop_control()
        with contextlib.suppress(Exception):
            self.meshcat.window.zmq_socket.close(linger=0)
        self._finalizer()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Viewer(url={self.url!r}, owns_server={self.owns_server})"


def _frame_rows(
    count: int, fps: float, dt: float | None, times: ArrayLike | None
) -> NDArray[np.intp]:
    """The row shown at each frame of a playback at fps (see :meth:`Viewer.play`)."""
    if dt is not None and times is not None:
        raise InputError("dt, times", (dt, times), "one of dt and times, not both")
    if dt is None and times is None:
        return np.arange(count)
    if dt is not None:
        if isinstance(dt, bool) or not (
            isinstance(dt, (int, float, np.integer, np.floating)) and 0 < dt < math.inf
        ):
            raise InputError("dt", dt, "a positive finite time step [s] between the rows")
        t = np.arange(count) * float(dt)
    else:
        t = as_real_array(times)
        if (
            t.shape != (count,)
            or not np.isfinite(t).all()
            or (count > 1 and not (np.diff(t) > 0).all())
        ):
            raise InputError(
                "times",
                getattr(t, "shape", times),
                f"{count} finite increasing times [s], one per configuration",
            )
    span = float(t[-1] - t[0]) * fps
    frames = math.floor(span + 1e-9 * max(1.0, span)) + 1
    if count == 1:
        return np.zeros(frames, dtype=np.intp)
    wanted = t[0] + np.arange(frames) / fps
    right = np.clip(np.searchsorted(t, wanted), 1, count - 1)
    left = right - 1
    rows = np.where(wanted - t[left] <= t[right] - wanted, left, right)
    if rows[-1] != count - 1:  # the motion's end, a frame early
        rows = np.append(rows, count - 1)
    return np.asarray(rows, dtype=np.intp)


def _local_axes(robot: KnotManipulator) -> NDArray[np.float64]:
    """Each joint's axis in its own frame, in the paper's sense (n, 3).

    A revolute joint's motion subspace is constant in its own frame.
    """
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.to_pinocchio(None))
    axes = []
    for j, reversed_ in zip(robot.joint_ids, robot.reversed_joints, strict=True):
        axis = np.asarray(data.joints[j].S).reshape(6, -1)[3:6, 0]
        axes.append(-axis if reversed_ else axis)
    return np.array(axes)


def _rotation_from_z(axis: NDArray[np.float64]) -> NDArray[np.float64]:
    """The smallest rotation taking the z axis onto the unit vector axis."""
    return np.asarray(pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), axis).matrix())


def find_chromium() -> str:
    """Path of a Chromium executable, or a ViewerError saying how to install one."""
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        found = shutil.which(name)
        if found:
            return found
    raise ViewerError(
        "no Chromium found on PATH (tried chromium, chromium-browser, google-chrome); "
        "on Debian: apt-get install chromium"
    )


def snapshot(
    viewer: Viewer,
    output: str | Path,
    width: int = 1024,
    height: int = 768,
    budget_ms: int = 5000,
    chromium: str | None = None,
) -> Path:
    """Render the viewer's page to a PNG with headless Chromium and return its path.

    Raises:
        ViewerError: If Chromium is missing, fails, or writes no image.
    """
    target = Path(output).resolve()
    for name, pixels in (("width", width), ("height", height)):
        if isinstance(pixels, bool) or not isinstance(pixels, int) or not 16 <= pixels <= 8192:
            raise InputError(name, pixels, "a whole number of pixels from 16 to 8192")
    browser = chromium or find_chromium()
    with (
        tempfile.TemporaryDirectory(prefix="lkm-chromium-") as profile,
        atomic_path(target, "output") as partial,
    ):
        args = [
            browser,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={width},{height}",
            f"--virtual-time-budget={budget_ms}",
            f"--screenshot={partial}",
            viewer.url,
        ]
        try:
            done = subprocess.run(args, capture_output=True, text=True, timeout=120, check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise ViewerError(f"Chromium could not take the screenshot: {exc}") from None
        if done.returncode != 0 or partial.stat().st_size == 0:
            raise ViewerError(
                f"Chromium exited with status {done.returncode} and wrote no image: "
                + " ".join(done.stderr.split())[-400:]
            )
    return target


def wait_forever(
    viewer: Viewer,
    message: str = "",
    seconds: float | None = None,
    stop: Callable[[], bool] | None = None,
) -> None:
    """Keep serving until Ctrl-C (the CLI's ``lkm view``), or for ``seconds`` at most.

    ``stop``, if given, is checked every 0.2 s, and serving ends once it is true.
    """
    if message:
        print(message, flush=True)
    deadline = None if seconds is None else time.monotonic() + seconds
    with contextlib.suppress(KeyboardInterrupt):
        while (deadline is None or time.monotonic() < deadline) and not (stop and stop()):
            time.sleep(0.2)
