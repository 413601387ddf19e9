"""The state behind the control page: one closed configuration, moved by tracking.

:meth:`Viewer.control <lkm_pin.view.viewer.Viewer.control>` makes a
:class:`Controller`. It owns the loop's current configuration and moves it to
new active angles with the package's tracker (continuation along the straight
line of active angles, rows at most :data:`MOVE_STEP` apart: never a jump to
another branch). A move that would reach a singularity, an interference or a
joint limit stops at the furthest configuration the tracker reached, and the
stop is reported in words.

The page and its HTTP interface are served by the viewer's Meshcat server
(:mod:`lkm_pin.view.control_server`, in the server's process); the server
forwards each request over zmq to the controller's thread in this process,
which answers with the reply, the new state and the Meshcat commands that
draw it. The interface, under ``control_url``:

``POST {control_url}/active``, ``Content-Type: application/json``, body
``{"angles": [a1, ..., a6]}`` (the active angles in ascending loop order
[rad]): tracks the loop there and answers
``{"configuration": [twelve angles, loop order], "stopped": null}``, or, when
the move stopped, ``"stopped": {"reason": "...", "message": "..."}`` with the
configuration reached. ``reason`` is a :class:`~lkm_pin.errors.StopReason`
value ("singularity", "interference", "joint limit", "no convergence").

``GET {control_url}/state``: the configuration and the readouts (see
:meth:`Controller.state`).

``POST {control_url}/overlays``, body ``{"screw": bool, "ellipsoid": bool,
"modes": bool}`` (any of them): shows or hides the overlays, answers the state.

A malformed body is answered with status 400 and ``{"error": "one line"}``,
and changes nothing.
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import umsgpack
import zmq
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError, StopReason, TrackingError, ViewerError
from ..inputs import as_real_array, check_flag

if TYPE_CHECKING:
    from ..manipulator import KnotManipulator
    from ..screws import Twist
    from .viewer import Viewer

#: Largest change of an active angle between two rows of a tracked move [rad].
MOVE_STEP = 0.02
#: Largest |target| of an active joint without limits [rad] (the slider spans -pi..pi).
ANGLE_RANGE = 2.0 * math.pi
#: The velocity ellipsoid is drawn as the end-effector's displacements over this time [s].
ELLIPSOID_TIME = 0.2
#: Colours (0xRRGGBB) and opacities of the overlays.
ELLIPSOID_COLOUR = 0x2080E0
GHOST_COLOUR = 0x9050D0
OVERLAY_OPACITY = 0.35
#: The overlays the page can toggle.
OVERLAYS = ("screw", "ellipsoid", "modes")
#: Longest JSON value echoed in an error message [characters].
ECHO = 80


def _short(value: object) -> str:
    text = json.dumps(value) if not isinstance(value, str) else repr(value)
    return text if len(text) <= ECHO else text[: ECHO - 3] + "..."


def _json(value: object) -> bytes:
    return json.dumps(value, allow_nan=False).encode()


def _finite(x: float) -> float | None:
    """A float for JSON: None for inf and nan (JSON has neither)."""
    return float(x) if math.isfinite(x) else None


class _Recorder:
    """A Meshcat window that keeps each command's three zmq frames instead of sending them."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []
        self._prefixes: dict[str, bytes] = {}

    def transform(self, path: str, T: NDArray[np.float64]) -> None:
        """A set_transform of a node path ("/meshcat/..."), its matrix packed as float32.

        Meshcat's own command packs the 16 numbers one by one (about 0.3 ms a
        node in pure Python); the page's msgpack reads extension 0x17 as a
        Float32Array, which three.js takes as it takes a list.
        """
        prefix = self._prefixes.get(path)
        if prefix is None:
            blank = umsgpack.Ext(0x17, bytes(64))
            message = umsgpack.packb({"type": "set_transform", "path": path, "matrix": blank})
            prefix = self._prefixes[path] = message[:-64]
        matrix = np.asarray(T, dtype=np.float32).tobytes(order="F")
        self.frames += [b"set_transform", path.encode(), prefix + matrix]

    def send(self, command: Any) -> None:
        data = command.lower()
        self.frames += [data["type"].encode(), data["path"].encode(), umsgpack.packb(data)]

    def take(self) -> list[bytes]:
        frames, self.frames = self.frames, []
        return frames


@dataclass(frozen=True)
class Stop:
    """Why a move stopped short of its target.

    Attributes:
        reason: The kind of obstacle.
        message: The cause in words ("links GH and KL would touch (capsule distance 0.147)").
    """

    reason: StopReason
    message: str

    def to_json(self) -> dict[str, str]:
        """As the JSON interface answers it."""
        return {"reason": self.reason.value, "message": self.message}


@dataclass(frozen=True)
class Move:
    """The answer to a move.

    Attributes:
        configuration: The configuration reached (n,), loop order [rad]: the
            target's, or the last safe one where the move stopped.
        stopped: Why it stopped short, or None if it reached the target.
    """

    configuration: NDArray[np.float64]
    stopped: Stop | None

    def to_json(self) -> dict[str, Any]:
        """As the JSON interface answers it."""
        return {
            "configuration": [float(x) for x in self.configuration],
            "stopped": None if self.stopped is None else self.stopped.to_json(),
        }


class Controller:
    """The control page's loop: its configuration, moves, readouts and overlays.

    Made by :meth:`Viewer.control <lkm_pin.view.viewer.Viewer.control>`; its
    methods may be called from Python while the page is open (the page follows).
    """

    def __init__(
        self,
        viewer: Viewer,
        q: ArrayLike | None,
        check_interference: bool,
        endpoint: str,
        timeout: float,
    ) -> None:
        self.viewer = viewer
        self.robot = robot = viewer.robot
        self.check_interference = check_flag("check_interference", check_interference)
        self._columns = robot.active_columns
        limits = robot.joint_limits[self._columns]
        #: Slider range of each active joint: its limits, else -pi..pi [rad].
        self.ranges = np.where(np.isfinite(limits), limits, [-math.pi, math.pi])
        #: Largest |target| of a move [rad]: a turn, or the widest limit.
        self.reach = max(ANGLE_RANGE, float(np.abs(self.ranges).max()))
        self._lock = threading.RLock()
        self._data = robot.model.createData()
        self._visual_data = pin.GeometryData(viewer.visual_model)
        self._recorder = _Recorder()
        self._scene = meshcat.Visualizer(window=self._recorder)
        self._overlays = dict.fromkeys(OVERLAYS, False)
        self._direction: NDArray[np.float64] | None = None
        self._moves = 0
        self._q = self.check_start(robot, q, self.check_interference)
        self._stopped: Stop | None = None
        self._readouts: dict[str, Any] = {}
        self._overlay_readouts: dict[str, Any] = {}
        self._scene["lkm/overlays"].delete()  # a previous controller's
        self._settle(self._q, None)
        # Changes made from Python reach the controller's thread (which alone talks to
        # the server) through an in-process socket, so that it waits on both at once.
        self._inbox = f"inproc://lkm-control-{id(self)}"
        self._wake: zmq.Socket = zmq.Context.instance().socket(zmq.PULL)
        self._wake.bind(self._inbox)
        self._closing = threading.Event()
        self._attached = threading.Event()
        self._failure: str | None = None
        self._sent = b""  # the last state sent to the server
        self._thread = threading.Thread(
            target=self._serve, args=(endpoint,), name="lkm-control", daemon=True
        )
        self._thread.start()
        if not self._attached.wait(timeout):
            self.close()
            raise ViewerError(
                f"the Meshcat server did not take the control page within {timeout:g} s"
                + (f": {self._failure}" if self._failure else "")
            )

    # ------------------------------------------------------------------ inputs

    @staticmethod
    def check_start(
        robot: KnotManipulator, q: ArrayLike | None, check_interference: bool
    ) -> NDArray[np.float64]:
        """The start configuration (default home), if moves can start there.

        Raises:
            InputError: Saying why not.
        """
        q0 = np.zeros(robot.n) if q is None else as_real_array(q)
        if q0.shape != (robot.n,):
            raise InputError("q", q, f"{robot.n} joint angles, loop order [rad]")
        try:  # a path of one row: all of the tracker's checks of its start
            robot.track(q0[robot.active_columns][None, :], q0, check_interference)
        except TrackingError:
            raise InputError(
                "q", np.round(q0, 6).tolist(), "a configuration where J_p is regular"
            ) from None
        return q0.copy()

    def _check_angles(self, angles: object) -> NDArray[np.float64]:
        labels = [self.robot.labels[i] for i in self.robot.active_indices]
        expected = f"{len(labels)} finite numbers, the target angles of {', '.join(labels)} [rad]"
        if isinstance(angles, np.ndarray):
            angles = angles.tolist()
        if not isinstance(angles, list | tuple) or len(angles) != len(labels):
            raise InputError("angles", _short(angles), expected)
        for k, a in enumerate(angles):
            if isinstance(a, bool) or not isinstance(a, int | float) or not math.isfinite(a):
                raise InputError(f"angles[{k}]", _short(a), expected)
            if not abs(a) <= self.reach:
                raise InputError(
                    f"angles[{k}]", a, f"a target of {labels[k]} within +-{self.reach:.4g} rad"
                )
        return np.array(angles, dtype=float)

    def _body(self, body: bytes, keys: tuple[str, ...], required: bool) -> dict[str, Any]:
        example = ", ".join(f'"{k}": ...' for k in keys)
        try:
            payload = json.loads(body)
        except (ValueError, UnicodeDecodeError, RecursionError) as exc:
            raise InputError(
                "body", _short(body.decode("utf-8", "replace")), f"JSON ({exc})"
            ) from None
        if not isinstance(payload, dict):
            raise InputError("body", _short(payload), f"a JSON object {{{example}}}")
        unknown = sorted(set(payload) - set(keys))
        if unknown:
            raise InputError("body", _short(payload), f"only the keys {', '.join(keys)}")
        if required and set(keys) - set(payload):
            raise InputError("body", _short(payload), f"a JSON object {{{example}}}")
        return payload

    # ------------------------------------------------------------------ moves

    @property
    def configuration(self) -> NDArray[np.float64]:
        """The current configuration (n,), loop order [rad]."""
        with self._lock:
            return self._q.copy()

    def move(self, angles: ArrayLike) -> Move:
        """Track the loop to these active angles (ascending loop order [rad]); the page follows.

        Raises:
            InputError: For angles that are not n - 6 finite numbers within range.
        """
        with self._lock:
            move = self._move(self._check_angles(angles))
            self._publish(move.to_json())
        return move

    def set_overlays(self, **shown: bool) -> None:
        """Show or hide overlays: ``screw``, ``ellipsoid``, ``modes`` (True or False)."""
        with self._lock:
            self._set_overlays(shown)
            self._publish(self.state())

    def _publish(self, reply: dict[str, Any]) -> None:
        """Have the controller's thread tell the server of a change made from Python.

        The thread alone sends to the server, and takes the scene commands and
        the state under the lock when it sends, so that the server gets every
        change in the order it was made, whoever made it.
        """
        self._tell(b"update")

    def _tell(self, word: bytes) -> None:
        """Wake the controller's thread with a word ("update" or "close")."""
        if not self._thread.is_alive():
            return  # stopped (the page says so): nothing to update
        push: zmq.Socket = zmq.Context.instance().socket(zmq.PUSH)
        push.setsockopt(zmq.LINGER, 1000)
        try:
            push.connect(self._inbox)
            push.send(word, flags=zmq.NOBLOCK)
        finally:
            push.close()

    def _move(self, target: NDArray[np.float64]) -> Move:
        robot = self.robot
        q0 = self._q
        start = q0[self._columns]
        delta = target - start
        span = float(np.abs(delta).max())
        q, stop = q0, None
        if span > 0.0:
            rows = max(2, math.ceil(span / MOVE_STEP) + 1)
            path = start + np.linspace(0.0, 1.0, rows)[:, None] * delta
            path[-1] = target
            try:
                q = robot.track(path, q0, self.check_interference)[-1]
            except TrackingError as exc:
                q = np.asarray(exc.last_configuration, dtype=float)
                stop = Stop(exc.reason, exc.detail)
            self._direction = delta / float(np.linalg.norm(delta))
        self._moves += 1
        self._settle(q, stop)
        return Move(q.copy(), stop)

    def _settle(self, q: NDArray[np.float64], stop: Stop | None) -> None:
        """Make q current: its readouts, and the commands that draw it and its overlays."""
        self._q, self._stopped = q, stop
        self._readouts = self._measure(q)
        for node, T in self.viewer._transforms(q, self._data, self._visual_data).items():
            self._recorder.transform(f"/meshcat/{node}", T)
        self._draw_overlays()

    # ------------------------------------------------------------------ readouts

    def _measure(self, q: NDArray[np.float64]) -> dict[str, Any]:
        robot = self.robot
        placement = robot.end_effector_placement(q)
        report = robot.singularity(q)
        clearance = robot.clearance(q)
        sigma = report.jp_singular_values
        rotation = np.asarray(placement.rotation)
        return {
            "end_effector": {
                "link": robot.end_effector_link,
                "position": placement.translation.tolist(),
                "rotation": rotation.tolist(),
                "rotation_vector": np.asarray(pin.log3(rotation)).tolist(),
                "rpy": np.asarray(pin.rpy.matrixToRpy(rotation)).tolist(),
            },
            "closure_error": robot.closure_error_norm(q),
            "sigma_min": float(sigma[-1]),
            "sigma_ratio": float(sigma[-1] / sigma[0]),
            "clearance": {"distance": _finite(clearance.distance), "links": list(clearance.names)},
        }

    def state(self) -> dict[str, Any]:
        """The configuration, readouts and overlays, as the page and ``GET .../state`` see them.

        Keys: ``labels`` (n joints, loop order), ``active`` (the active joints'
        labels), ``active_columns``, ``ranges`` (slider range of each active
        [rad]), ``configuration`` (n angles [rad]), ``active_angles``,
        ``end_effector`` (``link``, ``position`` [length], ``rotation``
        (3 x 3), ``rotation_vector`` (log3 [rad]), ``rpy`` (roll, pitch, yaw
        [rad])), ``closure_error`` (|angular| + |linear| / longest stick),
        ``sigma_min`` (of the length-normalised J_p) and ``sigma_ratio``
        (sigma_min / sigma_max), ``clearance`` (``distance`` between the
        closest non-adjacent capsules [length], ``links``), ``stopped`` (the
        last move's stop or None), ``moves`` (how many so far), ``overlays``
        (which are shown) and, for those shown, ``screw`` (``pitch``
        [length/rad], ``amplitude`` [rad/s], ``kind``: the end-effector twist
        of unit active speed along the last move), ``ellipsoid`` (``radii``
        [length/s] of the end-effector velocities of unit active rates, and
        ``axes``) and ``modes`` (``count`` of real assembly modes at these
        actives, ``complete``, ``current``: which is this configuration).
        """
        with self._lock:
            robot = self.robot
            return {
                "labels": list(robot.labels),
                "active": [robot.labels[i] for i in robot.active_indices],
                "active_columns": [int(i) for i in self._columns],
                "ranges": self.ranges.tolist(),
                "length_unit_m": robot.mass.length_unit,
                "configuration": self._q.tolist(),
                "active_angles": self._q[self._columns].tolist(),
                **self._readouts,
                "stopped": None if self._stopped is None else self._stopped.to_json(),
                "moves": self._moves,
                "overlays": dict(self._overlays),
                **self._overlay_readouts,
            }

    def _state_bytes(self) -> bytes:
        return _json(self.state())

    # ------------------------------------------------------------------ overlays

    def _set_overlays(self, shown: dict[str, Any]) -> None:
        for name, value in shown.items():
            if name not in OVERLAYS:
                raise InputError("overlay", name, f"one of {', '.join(OVERLAYS)}")
            if not isinstance(value, bool):
                raise InputError(name, _short(value), "true or false")
        for name, value in shown.items():
            self._overlays[name] = value
            if not value:
                self._scene[f"lkm/overlays/{name}"].delete()
        self._draw_overlays()

    def _draw_overlays(self) -> None:
        q = self._q
        self._overlay_readouts = {}
        if self._overlays["screw"]:
            self._draw_screw(q)
        if self._overlays["ellipsoid"]:
            self._draw_ellipsoid(q)
        if self._overlays["modes"]:
            self._draw_modes(q)

    def _draw_screw(self, q: NDArray[np.float64]) -> None:
        node = "lkm/overlays/screw"
        self._scene[node].delete()
        if self._direction is None:
            self._overlay_readouts["screw"] = None
            return
        twist: Twist = self.robot.end_effector_twist(self._direction, q)
        if twist.axis_point is not None:
            self.viewer._draw_twist(self._scene, twist, node)
        self._overlay_readouts["screw"] = {
            "pitch": _finite(twist.pitch),
            "amplitude": _finite(twist.amplitude),
            "kind": str(twist.kind),
            "rates": self._direction.tolist(),
        }

    def _draw_ellipsoid(self, q: NDArray[np.float64]) -> None:
        robot = self.robot
        count = len(self._columns)
        twists = robot.end_effector_twists(np.eye(count), np.tile(q, (count, 1)))
        point = np.asarray(robot.end_effector_placement(q).translation)
        # Velocity of the end-effector frame's origin for each unit active rate.
        velocities = (twists[:, 3:] + np.cross(twists[:, :3], point)).T
        axes, radii, _ = np.linalg.svd(velocities)
        if np.linalg.det(axes) < 0:
            axes[:, 2] *= -1.0
        T = np.eye(4)
        T[:3, :3] = axes @ np.diag(np.maximum(radii, 1e-9 * max(radii[0], 1e-300)) * ELLIPSOID_TIME)
        T[:3, 3] = point
        node = self._scene["lkm/overlays/ellipsoid"]
        node.set_object(
            mg.Sphere(1.0), mg.MeshLambertMaterial(color=ELLIPSOID_COLOUR, opacity=OVERLAY_OPACITY)
        )
        node.set_transform(T)
        self._overlay_readouts["ellipsoid"] = {
            "radii": radii.tolist(),
            "axes": axes.T.tolist(),
            "drawn_over_s": ELLIPSOID_TIME,
        }

    def _draw_modes(self, q: NDArray[np.float64]) -> None:
        robot = self.robot
        modes = robot.assembly_modes(q[self._columns])
        Q = np.asarray(modes.configurations, dtype=float).reshape(-1, robot.n)
        node = "lkm/overlays/modes"
        self._scene[node].delete()
        current = None
        if len(Q):
            gap = np.abs(np.angle(np.exp(1j * (Q - q)))).max(axis=1)
            current = int(np.argmin(gap)) if gap.min() < 1e-6 else None
        for k, mode in enumerate(Q):
            if k != current:
                self.viewer._draw_copy(
                    self._scene, f"{node}/{k + 1}", mode, 0.0, GHOST_COLOUR, OVERLAY_OPACITY
                )
        self._overlay_readouts["modes"] = {
            "count": len(Q),
            "complete": bool(modes.complete),
            "current": None if current is None else current + 1,
        }

    # ------------------------------------------------------------------ service

    def _serve(self, endpoint: str) -> None:
        context: zmq.Context = zmq.Context.instance()
        socket = context.socket(zmq.DEALER)
        socket.setsockopt(zmq.LINGER, 200)
        # A server that has gone takes nothing: a send gives up (zmq.Again) after a
        # second instead of queueing for ever.
        socket.setsockopt(zmq.IMMEDIATE, 1)
        socket.setsockopt(zmq.SNDTIMEO, 1000)
        try:
            socket.connect(endpoint)
            with self._lock:
                self._sent = self._state_bytes()
                self._send(socket, [b"attach", self._sent, *self._recorder.take()])
            poller = zmq.Poller()
            poller.register(socket, zmq.POLLIN)
            poller.register(self._wake, zmq.POLLIN)
            while not self._closing.is_set():
                ready = dict(poller.poll())
                if socket in ready:
                    self._answer(socket, socket.recv_multipart())
                if self._wake in ready and self._wake.recv() == b"update":
                    with self._lock:  # several changes may have been told at once
                        state, commands = self._state_bytes(), self._recorder.take()
                        if commands or state != self._sent:
                            self._send(socket, [b"update", state, *commands])
                            self._sent = state
        except zmq.ZMQError as exc:  # the server went away, or does not take messages
            self._failure = str(exc)
        except Exception as exc:  # a bug: say so, and let the server know below
            self._failure = " ".join(f"{type(exc).__name__}: {exc}".split())
        finally:
            with contextlib.suppress(zmq.ZMQError):
                self._send(socket, [b"detach"])
            socket.close()
            self._wake.close()

    @staticmethod
    def _send(socket: zmq.Socket, frames: list[bytes]) -> None:
        """Send, or a zmq.Again within a second if the server takes nothing (it has gone)."""
        socket.send_multipart(frames)

    def _answer(self, socket: zmq.Socket, frames: list[bytes]) -> None:
        if frames[0] == b"attached":
            self._attached.set()
            return
        if len(frames) != 3:
            return
        request, kind, body = frames
        with self._lock:  # the state and the commands leave in the order they changed
            state = b""
            try:
                if kind == b"active":
                    payload = self._body(body, ("angles",), required=True)
                    reply: dict[str, Any] = self._move(
                        self._check_angles(payload["angles"])
                    ).to_json()
                elif kind == b"overlays":
                    self._set_overlays(self._body(body, OVERLAYS, required=False))
                    reply = self.state()
                elif kind == b"state":
                    reply = self.state()
                else:
                    raise InputError("request", kind.decode(errors="replace"), "active or state")
                answer = _json(reply)
                if kind != b"state":
                    state = self._state_bytes()
                status = b"200"
            except InputError as exc:
                status, answer = b"400", _json({"error": str(exc)})
            except Exception as exc:  # an answer, never a dead page
                message = " ".join(f"{type(exc).__name__}: {exc}".split())
                status, answer = b"500", _json({"error": message})
            self._send(socket, [b"answer", request, status, answer, state, *self._recorder.take()])
            self._sent = state or self._sent

    def close(self) -> None:
        """Stop answering the page (it says so); the scene stays as it is."""
        self._closing.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            with contextlib.suppress(zmq.ZMQError):
                self._tell(b"close")
            self._thread.join(timeout=5)

    def __repr__(self) -> str:
        return f"Controller(moves={self._moves}, url={self.viewer.control_url!r})"
