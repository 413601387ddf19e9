"""The control page's JSON interface: moves on the branch, stops in words, bad bodies refused.

Expected values are independent of the controller: closure from products of
exponentials of the screws built from the vertices (reference.poe_reference),
the branch from the readable reference tracker (oracle.Oracle) run along the
same line of active angles, clearances from segment distances.
"""

from __future__ import annotations

import asyncio
import json
import threading
import urllib.error
import urllib.request

import numpy as np
import pytest
from test_viewer import _listening_addresses

from lkm_pin.errors import InputError, ViewerError
from lkm_pin.view import Viewer
from oracle import Oracle
from reference import poe_reference, segment_distance

#: Closure of an answered configuration (|angular| + |linear| / longest stick).
CLOSED = 1e-9
#: Two configurations on the same branch agree to this after wrapping [rad].
SAME = 1e-7
#: A direction of active motion from home towards a singularity (test_branch_solve).
TOWARD_SINGULARITY = np.array([0.3, -0.2, 0.25, 0.1, -0.3, 0.2])


def _request(url: str, body: bytes | None = None, content_type: str = "application/json"):
    headers = {} if body is None else {"Content-Type": content_type}
    request = urllib.request.Request(url, data=body, headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=60) as answer:
            return answer.status, json.loads(answer.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


def _move(url: str, angles) -> dict:
    status, answer = _request(f"{url}/active", json.dumps({"angles": list(angles)}).encode())
    assert status == 200, answer
    return answer


def _state(url: str) -> dict:
    status, state = _request(f"{url}/state")
    assert status == 200, state
    return state


def _closure(robot, q) -> float:
    error, _ = poe_reference(robot.knot, np.asarray(q), robot.labels.index(robot.cut))
    return float(np.linalg.norm(error[:3]) + np.linalg.norm(error[3:]) / robot.knot.scale)


def _wrapped(a) -> np.ndarray:
    return np.angle(np.exp(1j * np.asarray(a)))


def _on_line_from(robot, oracle, q_from, q_to) -> float:
    """Largest gap between q_to and the reference tracker's end of the line to its actives."""
    cols = robot.active_columns
    path = np.linspace(q_from[cols], q_to[cols], 41)
    expected = oracle.track(path, q_from)[-1]
    return float(np.abs(_wrapped(expected - q_to)).max())


@pytest.fixture(scope="module")
def control(paper_robot):
    with Viewer(paper_robot) as viewer:
        viewer.control()
        yield viewer


@pytest.fixture
def url(control):
    """The control URL, the loop at home."""
    _move(control.control_url, np.zeros(6))
    return control.control_url


def test_the_state_at_home_has_its_readouts(url, paper_robot):
    """Home: the configuration, closed; sigma_min of the normalised J_p from the screws."""
    state = _state(url)
    assert state["configuration"] == [0.0] * 12
    assert state["labels"] == list(paper_robot.labels)
    assert state["active"] == ["A", "B", "C", "J", "K", "L"]
    assert state["ranges"] == [[-np.pi, np.pi]] * 6  # no limits: -pi..pi
    assert state["stopped"] is None
    assert state["closure_error"] < CLOSED
    _, J = poe_reference(paper_robot.knot, np.zeros(12), paper_robot.labels.index(paper_robot.cut))
    J[3:] /= paper_robot.knot.scale  # moments in units of the longest stick
    sigma = np.linalg.svd(J[:, paper_robot.passive_columns], compute_uv=False)
    assert state["sigma_min"] == pytest.approx(sigma[-1], rel=1e-9)
    assert state["sigma_ratio"] == pytest.approx(sigma[-1] / sigma[0], rel=1e-9)
    # At home the closest sticks are 50 apart, capsules of radius 2.5 (test_interference).
    assert state["clearance"]["distance"] == pytest.approx(45.0, abs=1e-6)
    position = np.array(state["end_effector"]["position"])
    assert np.allclose(position, paper_robot.end_effector_placement().translation, atol=1e-12)
    assert np.allclose(state["end_effector"]["rotation"], np.eye(3), atol=1e-12)


def test_random_moves_close_and_stay_on_the_branch(url, paper_robot, rng):
    """Every answer closes the loop and is where the reference tracker ends along its line."""
    oracle = Oracle(paper_robot)
    cols = paper_robot.active_columns
    q = np.zeros(12)
    stops = 0
    for _ in range(30):
        target = np.clip(q[cols] + rng.uniform(-0.12, 0.12, 6), -0.35, 0.35)
        answer = _move(url, target)
        reached = np.array(answer["configuration"])
        assert _closure(paper_robot, reached) < CLOSED
        if answer["stopped"] is None:
            assert np.abs(reached[cols] - target).max() <= 1e-12
        else:
            stops += 1
            assert answer["stopped"]["reason"] in ("singularity", "interference")
            assert answer["stopped"]["message"]
            # Stopped on the way: its actives lie on the line from the start to the target.
            along = reached[cols] - q[cols]
            share = along @ (target - q[cols]) / np.sum((target - q[cols]) ** 2)
            assert 0.0 <= share < 1.0
            assert np.abs(along - share * (target - q[cols])).max() < 1e-9
        assert _on_line_from(paper_robot, oracle, q, reached) < SAME
        assert _state(url)["configuration"] == answer["configuration"]
        q = reached
    assert stops < 30


def test_a_move_into_an_interference_stops_before_the_links_touch(url, paper_robot):
    """A towards 0.5 rad: links GH and KL would touch near 0.18; the loop can then leave."""
    answer = _move(url, [0.5, 0, 0, 0, 0, 0])
    assert answer["stopped"]["reason"] == "interference"
    assert answer["stopped"]["message"].startswith("links GH and KL would touch")
    q = np.array(answer["configuration"])
    assert 0.1 < q[0] < 0.181 and _closure(paper_robot, q) < CLOSED
    points = paper_robot.joint_positions(q)
    g, h, k, l_ = (paper_robot.labels.index(x) for x in "GHKL")
    gap = (
        segment_distance(points[g], points[h], points[k], points[l_]) - 2 * paper_robot.link_radius
    )
    assert 0.0 < gap < 0.05 * paper_robot.knot.scale  # close, not touching
    state = _state(url)
    assert (
        state["stopped"] == answer["stopped"] and state["configuration"] == answer["configuration"]
    )
    back = _move(url, np.zeros(6))  # and back out
    assert back["stopped"] is None and np.abs(back["configuration"]).max() < 1e-9


def test_limits_and_singularities_stop_the_move_where_they_are(paper_robot):
    """A joint limit stops the move at it; a singularity just before it; both can be left."""
    limits = np.tile([-1.0, 1.0], (12, 1))
    limits[0] = [-0.1, 0.1]
    robot = paper_robot.replace(joint_limits=limits)
    with Viewer(robot) as viewer:
        url = viewer.control(check_interference=False)
        assert _state(url)["ranges"][0] == [-0.1, 0.1]
        answer = _move(url, [0.5, 0, 0, 0, 0, 0])
        assert answer["stopped"]["reason"] == "joint limit"
        assert "joint A would leave [-0.1, 0.1]" in answer["stopped"]["message"]
        assert answer["configuration"][0] == pytest.approx(0.1, abs=1e-4)
        assert _move(url, np.zeros(6))["stopped"] is None
    with Viewer(paper_robot) as viewer:
        url = viewer.control(check_interference=False)
        answer = _move(url, 1.2 * TOWARD_SINGULARITY)
        assert answer["stopped"]["reason"] == "singularity"
        assert "sigma_min / sigma_max of J_p" in answer["stopped"]["message"]
        q = np.array(answer["configuration"])
        assert _closure(robot, q) < CLOSED and _state(url)["sigma_ratio"] < 1e-3
        assert _move(url, np.zeros(6))["stopped"] is None


BAD_BODIES = [
    (b"", "not JSON"),
    (b"{", "not JSON"),
    (b"\xff\xfe", "not JSON"),
    (b"[]", "a JSON object"),
    (b'"angles"', "a JSON object"),
    (b"{}", "a JSON object"),
    (b'{"angle": [0, 0, 0, 0, 0, 0]}', "only the keys angles"),
    (b'{"angles": [0, 0, 0, 0, 0, 0], "fast": true}', "only the keys angles"),
    (b'{"angles": 1}', "6 finite numbers"),
    (b'{"angles": [0, 0, 0, 0, 0]}', "6 finite numbers"),
    (b'{"angles": [0, 0, 0, 0, 0, 0, 0]}', "6 finite numbers"),
    (b'{"angles": [0, 0, 0, 0, 0, "1"]}', "angles[5]"),
    (b'{"angles": [0, 0, 0, 0, 0, true]}', "angles[5]"),
    (b'{"angles": [0, 0, 0, 0, 0, null]}', "angles[5]"),
    (b'{"angles": [0, 0, NaN, 0, 0, 0]}', "angles[2]"),
    (b'{"angles": [0, 0, 0, Infinity, 0, 0]}', "angles[3]"),
    (b'{"angles": [0, 0, 0, 0, 1e9, 0]}', "a target of K within +-6.283 rad"),
    (b"[" * 5000 + b"]" * 5000, "not JSON"),  # nested too deep for the parser
]


@pytest.mark.parametrize(("body", "reason"), BAD_BODIES)
def test_a_malformed_body_is_a_400_with_one_line_and_changes_nothing(url, body, reason):
    _move(url, [0.05, 0, 0, 0, 0, 0])
    before = _state(url)
    status, answer = _request(f"{url}/active", body)
    assert status == 400
    assert reason in answer["error"] and "\n" not in answer["error"]
    after = _state(url)
    assert after["configuration"] == before["configuration"] and after["moves"] == before["moves"]


def test_other_requests_are_refused_in_one_line(url):
    moves = _state(url)["moves"]
    status, answer = _request(f"{url}/active", b'{"angles": [0, 0, 0, 0, 0, 0]}', "text/plain")
    assert status == 415 and "application/json" in answer["error"]
    status, answer = _request(f"{url}/active", b"[" * (100 * 1024))
    assert status == 413 and "larger than" in answer["error"]
    status, answer = _request(f"{url}/active")  # GET
    assert status == 405 and "\n" not in answer["error"]
    status, answer = _request(f"{url}/overlays", b'{"screw": "yes"}')
    assert status == 400 and "screw" in answer["error"]
    status, answer = _request(f"{url}/nowhere")
    assert status == 404 and "/control/nowhere" in answer["error"]
    assert _state(url)["moves"] == moves


def test_the_page_is_served_and_nothing_listens_beyond_the_host(control):
    with urllib.request.urlopen(control.control_url, timeout=30) as page:
        html = page.read().decode()
    assert "/static/main.min.js" in html and "/control/files/control.js" in html
    for path in ("control.js", "control.css"):
        with urllib.request.urlopen(f"{control.control_url}/files/{path}", timeout=30) as f:
            assert f.status == 200
    zmq_port = int(control._server.control_zmq_url.rsplit(":", 1)[1])
    web_port = int(control.control_url.split(":")[2].split("/")[0])
    for port in (zmq_port, web_port):
        assert _listening_addresses(port) == {"0100007F"}  # 127.0.0.1


def test_overlays_report_what_they_draw(url, paper_robot):
    """Screw of the last move's direction, velocity ellipsoid of unit rates, other modes."""
    direction = np.array([0.1, -0.05, 0.08, 0.03, -0.1, 0.06])
    _move(url, direction)
    status, state = _request(
        f"{url}/overlays", b'{"screw": true, "ellipsoid": true, "modes": true}'
    )
    assert status == 200 and state["overlays"] == dict.fromkeys(
        ("screw", "ellipsoid", "modes"), True
    )
    q = np.array(state["configuration"])
    unit = direction / np.linalg.norm(direction)
    twist = paper_robot.end_effector_twist(unit, q)
    assert state["screw"]["pitch"] == pytest.approx(twist.pitch, rel=1e-9)
    assert state["screw"]["amplitude"] == pytest.approx(twist.amplitude, rel=1e-9)
    # The ellipsoid: end-effector point velocities of unit active rates, by finite differences.
    cols, h = paper_robot.active_columns, 1e-6
    p0 = paper_robot.end_effector_placement(q).translation
    columns = []
    for k in range(6):
        step = q[cols] + h * np.eye(6)[k]
        qk = paper_robot.solve_closure(step, q)
        columns.append((paper_robot.end_effector_placement(qk).translation - p0) / h)
    radii = np.linalg.svd(np.array(columns).T, compute_uv=False)
    assert np.allclose(state["ellipsoid"]["radii"], radii, rtol=1e-4)
    modes = paper_robot.assembly_modes(q[cols])
    assert state["modes"]["count"] == len(modes) and state["modes"]["current"] is not None
    status, state = _request(
        f"{url}/overlays", b'{"screw": false, "ellipsoid": false, "modes": false}'
    )
    assert status == 200 and "screw" not in state and not any(state["overlays"].values())


def test_moves_reach_every_page_and_python(control):
    """Two page sockets and Python see the same moves, in order, whoever made them."""
    import tornado.websocket

    url = control.control_url
    socket_url = url.replace("http://", "ws://") + "/ws"
    _move(url, np.zeros(6))

    async def pages() -> tuple[list[dict], list[dict]]:
        one = await tornado.websocket.websocket_connect(socket_url)
        two = await tornado.websocket.websocket_connect(socket_url)

        async def texts(connection, count):
            out = []
            while len(out) < count:
                message = await connection.read_message()
                if isinstance(message, str):
                    out.append(json.loads(message))
            return out

        first = await texts(one, 2) + await texts(two, 2)  # hello and the state, each
        one.write_message(json.dumps({"type": "move", "seq": 7, "angles": [0.1, 0, 0, 0, 0, 0]}))
        seen_one = await texts(one, 2)  # the state, then the answer
        seen_two = await texts(two, 1)
        threading.Thread(target=control.controller.move, args=([0.0] * 6,)).start()
        from_python = await texts(two, 1)
        one.close()
        two.close()
        return first, seen_one + seen_two + from_python

    first, seen = asyncio.run(pages())
    assert [m["type"] for m in first] == ["hello", "state", "hello", "state"]
    assert first[0]["tab"] != first[2]["tab"]
    state_one, answer, state_two, python = seen
    assert state_one["type"] == "state" and state_one["origin"] == f"{first[0]['tab']}:7"
    assert answer == {"type": "answer", "seq": 7, "status": 200, "body": answer["body"]}
    assert answer["body"]["configuration"] == state_one["state"]["configuration"]
    assert state_two["state"]["configuration"] == state_one["state"]["configuration"]
    assert state_one["state"]["configuration"][0] == 0.1
    assert python["origin"] == "python"
    assert np.abs(python["state"]["configuration"]).max() < 1e-12


def test_without_a_controller_the_interface_says_so(paper_robot):
    with Viewer(paper_robot) as viewer:
        assert viewer.control_url is None
        url = viewer.url.removesuffix("static/") + "control"
        status, answer = _request(f"{url}/state")
        assert status == 503 and "Viewer.control()" in answer["error"]
        viewer.control()
        assert _state(url)["moves"] == 0
        thread = viewer.controller._thread
        viewer.stop_control()
        assert viewer.control_url is None and _request(f"{url}/state")[0] == 503
        assert not thread.is_alive()
        viewer.control()
        thread = viewer.controller._thread
    assert not thread.is_alive()  # closing the viewer stops its controller


def test_control_checks_its_start_and_its_server(control, paper_robot):
    url = control.control_url
    _move(url, [0.02, 0, 0, 0, 0, 0])
    before = _state(url)
    with pytest.raises(InputError, match="q"):
        control.control(np.ones(3))
    with pytest.raises(InputError, match="closed"):
        control.control(np.full(12, 0.3))
    assert _state(url) == before  # a start refused leaves the page as it was
    q = paper_robot.solve_closure([0.05, 0, 0, 0, 0, 0])
    assert np.allclose(_state(control.control(q))["configuration"], q)
    with pytest.raises(InputError, match="angles"):
        control.controller.move([0.0] * 5)
    with Viewer(paper_robot, zmq_url=control._server.zmq_url) as other:
        with pytest.raises(ViewerError, match="own server"):
            other.control()


def test_moves_from_python_and_http_at_once_reach_the_pages_in_order(control):
    """Whoever moves, the pages see the states in the order they were made, ending at the last."""
    import tornado.websocket

    url = control.control_url
    _move(url, np.zeros(6))

    async def watch(moves: int) -> list[dict]:
        page = await tornado.websocket.websocket_connect(url.replace("http://", "ws://") + "/ws")

        async def next_state() -> dict:
            while True:
                message = await asyncio.wait_for(page.read_message(), 30)
                if isinstance(message, str) and json.loads(message)["type"] == "state":
                    return json.loads(message)["state"]

        def from_python() -> None:
            for k in range(moves):
                control.controller.move([0.001 * k, 0, 0, 0, 0, 0])

        def over_http() -> None:
            for k in range(moves):
                _move(url, [0, 0.001 * k, 0, 0, 0, 0])

        threads = [threading.Thread(target=from_python), threading.Thread(target=over_http)]
        for thread in threads:
            thread.start()
        for thread in threads:
            await asyncio.to_thread(thread.join)
        _move(url, np.zeros(6))  # one more, after all of them
        final = _state(url)["moves"]
        states = [await next_state()]
        while states[-1]["moves"] < final:
            states.append(await next_state())
        page.close()
        return states

    states = asyncio.run(watch(20))
    counts = [state["moves"] for state in states]
    assert counts == sorted(set(counts)), counts  # never an older state after a newer one
    assert states[-1]["configuration"] == _state(url)["configuration"]


def test_a_foreign_host_is_refused(control):
    """A page whose name was made to point here (DNS rebinding) still sends its own Host."""
    url = control.control_url
    port = url.split(":")[2].split("/")[0]
    for method, path, body in (("GET", "/control/state", None), ("POST", "/control/active", b"{}")):
        request = urllib.request.Request(
            f"http://127.0.0.1:{port}{path}",
            data=body,
            method=method,
            headers={"Host": f"evil.example:{port}", "Content-Type": "application/json"},
        )
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(request, timeout=30)
        assert refused.value.code == 403
        assert "evil.example" in json.loads(refused.value.read())["error"]
    for name in ("localhost", "127.0.0.1"):
        request = urllib.request.Request(f"http://127.0.0.1:{port}/control/state")
        request.add_header("Host", f"{name}:{port}")
        with urllib.request.urlopen(request, timeout=30) as answer:
            assert answer.status == 200

    import tornado.httpclient
    import tornado.websocket

    async def socket(host: str, path: str = "/control/ws") -> int:
        request = tornado.httpclient.HTTPRequest(
            f"ws://127.0.0.1:{port}{path}", headers={"Host": host}
        )
        try:
            connection = await tornado.websocket.websocket_connect(request)
        except tornado.httpclient.HTTPClientError as error:
            return error.code
        connection.close()
        return 101

    assert asyncio.run(socket(f"evil.example:{port}")) == 403
    assert asyncio.run(socket(f"127.0.0.1:{port}")) == 101
    assert asyncio.run(socket(f"evil.example:{port}", "/")) == 403  # Meshcat's own socket
    assert asyncio.run(socket(f"localhost:{port}", "/")) == 101


def test_a_page_socket_refuses_garbage_and_stays_open(control):
    import tornado.websocket

    url = control.control_url

    async def talk() -> list[dict]:
        page = await tornado.websocket.websocket_connect(url.replace("http://", "ws://") + "/ws")
        answers = []
        for garbage in ("nope", "[" * 5000 + "]" * 5000, "[1, 2]", '{"seq": 1}'):
            page.write_message(garbage)
            while True:
                message = await asyncio.wait_for(page.read_message(), 30)
                if isinstance(message, str) and json.loads(message)["type"] == "error":
                    answers.append(json.loads(message))
                    break
        page.write_message(json.dumps({"type": "move", "seq": 3, "angles": [1, 2]}))
        while True:
            message = json.loads(await asyncio.wait_for(page.read_message(), 30))
            if message["type"] == "answer":
                answers.append(message)
                break
        page.close()
        return answers

    answers = asyncio.run(talk())
    assert [a["error"] for a in answers[:4]] == ["not a control message"] * 4
    assert answers[4]["status"] == 400 and "6 finite numbers" in answers[4]["body"]["error"]


def test_a_page_opened_after_the_control_stopped_is_told(paper_robot):
    import tornado.websocket

    with Viewer(paper_robot) as viewer:
        url = viewer.control()
        viewer.stop_control()

        async def first_texts() -> list[str]:
            page = await tornado.websocket.websocket_connect(
                url.replace("http://", "ws://") + "/ws"
            )
            kinds = []
            while "detached" not in kinds:
                message = await asyncio.wait_for(page.read_message(), 30)
                if isinstance(message, str):
                    kinds.append(json.loads(message)["type"])
            page.close()
            return kinds

        assert asyncio.run(first_texts())[-1] == "detached"
