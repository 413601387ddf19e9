"""Meshcat viewer: a real server, a real browser, and no server left behind."""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import lkm_pin
from lkm_pin.errors import InputError, ViewerError
from lkm_pin.view import viewer as viewer_module
from lkm_pin.view.viewer import CAMERA_DISTANCE, SCENE_SIZE, VIEW_FROM, Viewer, snapshot

#: Field of view of Meshcat's default (three.js) perspective camera [deg].
MESHCAT_FOV = 75.0
WIDTH, HEIGHT = 800, 600


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:  # a zombie is not alive
        return stat.read().split()[2] != "Z"


def _wait_gone(pid: int, seconds: float = 10.0) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not _alive(pid):
            return True
        time.sleep(0.1)
    return False


def _listening_addresses(port: int) -> set[str]:
    """Local addresses of TCP sockets listening on port, from /proc/net/tcp{,6}."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.rsplit(":", 1)
            if state == "0A" and int(hex_port, 16) == port:
                found.add(address)
    return found


@pytest.fixture
def viewer(paper_robot):
    with Viewer(paper_robot) as v:
        yield v


def test_server_listens_on_loopback_only(viewer):
    """Both the web and the zmq sockets of the started server are bound to 127.0.0.1."""
    web_port = int(viewer.url.split(":")[2].split("/")[0])
    zmq_port = int(viewer._server.zmq_url.rsplit(":", 1)[1])
    for port in (web_port, zmq_port):
        assert _listening_addresses(port) == {"0100007F"}, port


def test_close_and_context_manager_stop_the_server(paper_robot):
    """close() (and leaving a with block) stops the server process."""
    v = Viewer(paper_robot)
    pid = v.server_pid
    assert _alive(pid)
    v.close()
    assert _wait_gone(pid)
    with Viewer(paper_robot) as w:
        pid = w.server_pid
    assert _wait_gone(pid)


def test_server_dies_with_its_owner(tmp_path):
    """A killed owner process (no atexit handlers run) does not leave its server behind."""
    script = (
        "import os, lkm_pin\n"
        "from lkm_pin.view import Viewer\n"
        "v = Viewer(lkm_pin.KnotManipulator(lkm_pin.trefoil()))\n"
        "print(v.server_pid, flush=True)\n"
        "os._exit(0)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    assert _wait_gone(int(out.strip()))


def test_port_in_use_is_a_clear_error(paper_robot):
    """Asking for a web port that is taken raises ViewerError naming the port."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ViewerError, match=f"port {port}"):
            Viewer(paper_robot, port=port)


def test_unreachable_zmq_url_is_a_clear_error(paper_robot):
    """Connecting to a zmq URL where nothing listens fails at once with ViewerError."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(ViewerError, match="no Meshcat server listens"):
        Viewer(paper_robot, zmq_url=f"tcp://127.0.0.1:{port}")


def test_connecting_to_a_running_server_leaves_it_running(paper_robot):
    """A viewer given zmq_url uses that server and does not stop it on close."""
    owner = Viewer(paper_robot)
    try:
        guest = Viewer(paper_robot, zmq_url=owner._server.zmq_url)
        assert not guest.owns_server and guest.url == owner.url
        guest.close()
        assert _alive(owner.server_pid)
    finally:
        owner.close()


def test_show_twist_names_pitch_and_amplitude(viewer, paper_robot):
    """The screw axis node carries the twist's pitch and amplitude in its name."""
    path = viewer.show_twist(paper_robot.end_effector_twist([1, 2, 3, 4, 5, 6]))
    assert "h=6.341" in path and "A=10.12" in path
    with pytest.raises(lkm_pin.InputError):
        viewer.show_twist(lkm_pin.Twist([0, 0, 0], [1, 0, 0]))


def test_play_accepts_paths_and_rejects_bad_ones(viewer, paper_robot):
    """An animation of a tracked path is sent; a path of the wrong width is refused."""
    Q = paper_robot.track(paper_robot.demo_path(20))
    viewer.play(Q, fps=20)
    viewer.play(Q[:3], fps=50, live=True)
    with pytest.raises(lkm_pin.InputError, match=r"\(T, 12\)"):
        viewer.play(np.zeros((3, 11)))
    with pytest.raises(lkm_pin.InputError, match="frame rate"):
        viewer.play(Q, fps=0)


def test_text_strokes_cover_the_labels():
    """Every joint label and twist caption character has strokes in the font."""
    for char in "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789=-+. ":
        assert char in viewer_module.STROKES


# ---------------------------------------------------------------- real browser


def _chromium() -> str:
    try:
        return viewer_module.find_chromium()
    except ViewerError as exc:
        if os.environ.get("LKM_REQUIRE_BROWSER") == "1":
            pytest.fail(f"LKM_REQUIRE_BROWSER=1 but {exc}")
        pytest.skip(f"no Chromium: {exc}")


def _pixels(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"), dtype=int)


def _red(image: np.ndarray) -> np.ndarray:
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return (r > 150) & (g < 90) & (b < 90)


def _expected_red_area(robot) -> float:
    """Projected area [px] of the active joint spheres for Meshcat's camera (pinhole model)."""
    vertices = robot.knot.vertices
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    scale = SCENE_SIZE / float(np.max(high - low))
    camera = CAMERA_DISTANCE * VIEW_FROM / np.linalg.norm(VIEW_FROM)
    focal = (HEIGHT / 2) / math.tan(math.radians(MESHCAT_FOV) / 2)
    area = 0.0
    for i in robot.active_indices:
        point = scale * (vertices[i] - 0.5 * (low + high))
        depth = float((camera - point) @ camera) / np.linalg.norm(camera)
        area += math.pi * (focal * scale * robot.joint_radius / depth) ** 2
    return area


def test_browser_shows_the_trefoil(tmp_path, paper_robot):
    """Chromium shows red joints of about the right size, in frame, and moves them."""
    chromium = _chromium()
    with Viewer(paper_robot, labels=False, axes=False) as v:
        first = _pixels(snapshot(v, tmp_path / "home.png", WIDTH, HEIGHT, chromium=chromium))
        q = paper_robot.solve_closure([0.15, -0.075, 0.12, 0.045, -0.15, 0.09])
        v.show(q)
        second = _pixels(snapshot(v, tmp_path / "moved.png", WIDTH, HEIGHT, chromium=chromium))
    assert first.shape == (HEIGHT, WIDTH, 3)
    red = _red(first)
    expected = _expected_red_area(paper_robot)
    assert 0.3 * expected < red.sum() < 2.0 * expected, (red.sum(), expected)
    rows, cols = np.nonzero(red)
    assert rows.min() > 0 and cols.min() > 0 and rows.max() < HEIGHT - 1 and cols.max() < WIDTH - 1
    from scipy import ndimage

    _, count = ndimage.label(red)
    assert count >= 4  # six active joints, a few may overlap in this view
    moved = _red(second)
    assert (red ^ moved).sum() > 0.3 * red.sum()  # the red joints moved
    assert np.abs(first - second).sum() > 0


def test_show_points_draws_a_cloud_and_checks_its_shape(viewer):
    """A (k, 3) cloud is accepted (e.g. workspace positions); other shapes are refused."""
    viewer.show_points(np.random.default_rng(0).normal(size=(50, 3)) * 20, name="cloud")
    with pytest.raises(lkm_pin.InputError, match=r"\(k, 3\)"):
        viewer.show_points(np.zeros((4, 2)))


def test_server_survives_many_browser_connections(viewer):
    """Hundreds of page loads (each logs to the server's stderr) do not block the server."""
    import asyncio

    import tornado.websocket

    address = viewer.url.replace("http://", "ws://").replace("/static/", "/")

    async def connect_many(count: int) -> None:
        for _ in range(count):
            connection = await tornado.websocket.websocket_connect(address)
            connection.close()

    asyncio.run(connect_many(600))
    viewer.show(np.zeros(12))  # would hang if the server were blocked


@pytest.mark.parametrize(
    ("program", "message"),
    [
        ("import time; time.sleep(60)", "did not start within 1 s"),  # silent, never ready
        ("import sys; sys.exit(3)", "exited with status 3"),
    ],
)
def test_a_server_that_does_not_start_is_an_error_in_time(monkeypatch, program, message):
    """A server that stays silent or exits early is a ViewerError within the timeout."""
    real_popen = viewer_module.subprocess.Popen
    started = []

    def popen(args, **kwargs):
        process = real_popen([sys.executable, "-c", program], **kwargs)
        started.append(process)
        return process

    monkeypatch.setattr(viewer_module.subprocess, "Popen", popen)
    begin = time.monotonic()
    with pytest.raises(ViewerError, match=message):
        viewer_module._Server("127.0.0.1", None, None, 1.0)
    assert time.monotonic() - begin < 10
    assert started[0].poll() is not None  # not left running


def _orange(image: np.ndarray) -> np.ndarray:
    """Pixels of the copies' stick colour (0xE08020 lit: red over green over blue)."""
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return (r > 120) & (g > 50) & (g < r - 40) & (b < 70)


def test_show_modes_draws_each_mode_beside_the_first(tmp_path, paper_robot):
    """The second mode at home appears as a copy beside the robot, where nothing was before."""
    chromium = _chromium()
    modes = paper_robot.assembly_modes(np.zeros(6))
    with Viewer(paper_robot, labels=False, axes=False) as v:
        before = _pixels(snapshot(v, tmp_path / "one.png", WIDTH, HEIGHT, chromium=chromium))
        paths = v.show_modes(modes)
        after = _pixels(snapshot(v, tmp_path / "modes.png", WIDTH, HEIGHT, chromium=chromium))
        with pytest.raises(InputError, match="modes"):
            v.show_modes(np.zeros((0, 12)))
        with pytest.raises(InputError, match="spacing"):
            v.show_modes(modes, spacing=-1.0)
    assert paths == ["lkm/robot", "lkm/modes/2"]
    # Mode 2 is drawn right of centre (the view's horizontal): orange sticks appear
    # in the right third, which showed only the ground before.
    right = slice(2 * WIDTH // 3, WIDTH)
    assert _orange(after[:, right]).sum() > 200
    assert _orange(before[:, right]).sum() < 0.05 * _orange(after[:, right]).sum()
    # Both modes' active joints are red: about twice the red area of one robot,
    # which the camera, moved back, shows smaller.
    assert _red(after).sum() > 0.3 * _red(before).sum()


def _moving_simulation(robot):
    """0.05 s from home with some active rates (dt 1 ms: 51 rows that move visibly)."""
    return robot.simulate(None, [3.0, -1.5, 2.4, 0.9, -3.0, 1.8], duration=0.05, dt=1e-3)


def test_play_takes_a_simulation_at_its_own_times(viewer, paper_robot):
    """Rows dt apart are played in real time at fps: the row nearest each frame, and the last."""
    sim = _moving_simulation(paper_robot)
    frames = [0, 33, 50]  # 0 and 1/30 s of 0.05 s at 30 fps, then the end
    assert viewer.play(sim, fps=30).tolist() == frames
    assert viewer.play(sim.configurations, fps=30, dt=sim.dt).tolist() == frames
    assert viewer.play(sim.configurations, fps=30, times=sim.times).tolist() == frames
    assert viewer.play(sim.configurations, fps=100, dt=sim.dt, live=True).tolist() == [
        0,
        10,
        20,
        30,
        40,
        50,
    ]
    assert viewer.play(sim.configurations[:4], fps=30).tolist() == [0, 1, 2, 3]  # no times
    for bad, match in (
        ({"fps": -1.0}, "frame rate"),
        ({"fps": math.nan}, "frame rate"),
        ({"dt": 0.0}, "time step"),
        ({"times": sim.times[:-1]}, "increasing times"),
        ({"times": sim.times[::-1]}, "increasing times"),
        ({"dt": 1e-3, "times": sim.times}, "not both"),
    ):
        with pytest.raises(InputError, match=match):
            viewer.play(sim.configurations, **bad)
    with pytest.raises(InputError, match="its own times"):
        viewer.play(sim, dt=1e-3)
    opened = sim.configurations.copy()
    opened[33, 4] += 0.1
    with pytest.raises(InputError, match=r"configurations\[33\].*closed configuration"):
        viewer.play(opened, fps=30, dt=sim.dt)
