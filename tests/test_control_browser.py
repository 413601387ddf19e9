"""The control page in a real browser: Debian's Chromium, driven by Playwright over CDP.

A person drags sliders with the mouse; the test checks what they would see:
the scene changes where the moved links are (and not where the links held by
the other actives are), the readout's twelve angles close the loop (checked
from the vertices, not by the package), a second tab follows, and a drag into
an interference stops with the reason in words.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from test_viewer import MESHCAT_FOV, _chromium, _pixels

from lkm_pin.view import Viewer
from lkm_pin.view.viewer import CAMERA_DISTANCE, CHROMIUM_FLAGS, SCENE_SIZE, VIEW_FROM
from reference import poe_reference

#: Width of Chromium's range thumb [px] (the value maps to the thumb's centre).
THUMB = 16.0
#: A pixel changed if its RGB values moved by more than this in sum.
CHANGED = 60
#: How near a moved stick (in px, beyond its projected radius) a change may be.
NEAR = 10


def _browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        if os.environ.get("LKM_REQUIRE_BROWSER") == "1":
            pytest.fail(f"LKM_REQUIRE_BROWSER=1 but playwright is missing: {exc}")
        pytest.skip(f"no playwright: {exc}")
    return sync_playwright, _chromium()


@pytest.fixture
def browser():
    sync_playwright, chromium = _browser()
    flags = [f for f in CHROMIUM_FLAGS if f != "--headless"]  # Playwright adds its own
    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=chromium, args=flags)
        try:
            yield launched
        finally:
            launched.close()


def _open(browser, url: str):
    page = browser.new_page(viewport={"width": 1200, "height": 760})
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(url)
    page.wait_for_function("window.lkm && window.lkm.ready", timeout=60_000)
    page.errors = errors
    return page


def _settle(page) -> None:
    """Wait until the page has no move in flight and has drawn the last state."""
    page.wait_for_function("lkm.idle() && lkm.answers > 0 || lkm.state.moves === 0")
    page.wait_for_timeout(300)
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def _x(page, label: str, value: float) -> tuple[float, float]:
    slider = page.locator(f"#slider-{label}")
    box = slider.bounding_box()
    low, high = (float(slider.get_attribute(a)) for a in ("min", "max"))
    share = (value - low) / (high - low)
    return box["x"] + THUMB / 2 + share * (box["width"] - THUMB), box["y"] + box["height"] / 2


def _drag(page, label: str, start: float, end: float, steps: int = 12) -> None:
    """Press the thumb of label's slider at start and drag it to end."""
    x0, y = _x(page, label, start)
    x1, _ = _x(page, label, end)
    page.mouse.move(x0, y)
    page.mouse.down()
    page.mouse.move(x1, y, steps=steps)
    page.mouse.up()
    _settle(page)


def _canvas(page, path: Path) -> np.ndarray:
    page.locator("#scene canvas").screenshot(path=str(path))
    return _pixels(path)


def _read_angles(page) -> tuple[np.ndarray, np.ndarray]:
    """The readout's twelve angles as shown (6 decimals) and as held in data-value."""
    cells = page.locator("#angles tbody td.rad")
    shown = np.array([float(t) for t in cells.all_inner_texts()])
    held = np.array([float(cells.nth(i).get_attribute("data-value")) for i in range(12)])
    return shown, held


def _closure_and_bound(robot, q: np.ndarray, rounding: float) -> tuple[float, float]:
    """Closure of q from the vertices, and how far rounding the angles can move it."""
    error, J = poe_reference(robot.knot, q, robot.labels.index(robot.cut))
    scale = robot.knot.scale
    norm = float(np.linalg.norm(error[:3]) + np.linalg.norm(error[3:]) / scale)
    columns = np.linalg.norm(J[:3], axis=0) + np.linalg.norm(J[3:], axis=0) / scale
    return norm, float(rounding * columns.sum()) + 1e-9


def _project(robot, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel coordinates of knot points for Meshcat's camera as the viewer sets it."""
    vertices = robot.knot.vertices
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    scale = SCENE_SIZE / float(np.max(high - low))
    camera = CAMERA_DISTANCE * VIEW_FROM / np.linalg.norm(VIEW_FROM)
    forward = -camera / np.linalg.norm(camera)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    focal = (height / 2) / math.tan(math.radians(MESHCAT_FOV) / 2)
    d = scale * (points - 0.5 * (low + high)) - camera
    depth = d @ forward
    return np.stack(
        [width / 2 + focal * (d @ right) / depth, height / 2 - focal * (d @ up) / depth], axis=1
    )


def _near_sticks(robot, q_list, sticks, width, height, margin) -> np.ndarray:
    """Pixels within margin of the projected sticks (i, i + 1) at each configuration."""
    rows, cols = np.mgrid[0:height, 0:width]
    mask = np.zeros((height, width), dtype=bool)
    n = robot.n
    for q in q_list:
        uv = _project(robot, robot.joint_positions(q), width, height)
        for i in sticks:
            a, b = uv[i], uv[(i + 1) % n]
            ab = b - a
            t = np.clip(((cols - a[0]) * ab[0] + (rows - a[1]) * ab[1]) / (ab @ ab), 0.0, 1.0)
            mask |= np.hypot(cols - a[0] - t * ab[0], rows - a[1] - t * ab[1]) <= margin
    return mask


def test_a_slider_moves_the_links_it_should_and_the_readout_closes(tmp_path, browser, paper_robot):
    robot = paper_robot
    with Viewer(robot, labels=False, axes=False) as viewer:
        page = _open(browser, viewer.control())
        page.wait_for_timeout(500)
        before = _canvas(page, tmp_path / "before.png")
        _drag(page, "C", 0.0, 0.3)
        after = _canvas(page, tmp_path / "after.png")
        state = page.evaluate("lkm.state")
        q = np.array(state["configuration"])
        assert state["stopped"] is None and q[2] == pytest.approx(0.3, abs=0.01)
        assert np.allclose(q, viewer.controller.configuration, atol=1e-15)

        # The readout, as a person reads it, closes the loop (to what 6 decimals allow).
        shown, held = _read_angles(page)
        error, bound = _closure_and_bound(robot, shown, 5e-7)
        assert error <= bound, (error, bound)
        assert _closure_and_bound(robot, held, 0.0)[0] < 1e-9
        assert np.abs(shown - held).max() <= 5e-7 and np.array_equal(held, q)

        # C turned, A, B, J, K, L held: sticks CD .. HI move; IJ .. BC, on links held by
        # the held joints, do not.
        points0, points1 = robot.joint_positions(np.zeros(12)), robot.joint_positions(q)
        shift = np.linalg.norm(points1 - points0, axis=1)
        moved = [i for i in range(12) if max(shift[i], shift[(i + 1) % 12]) > 1e-6]
        held_sticks = [i for i in range(12) if max(shift[i], shift[(i + 1) % 12]) < 1e-9]
        assert moved == [2, 3, 4, 5, 6, 7] and held_sticks == [0, 1, 8, 9, 10, 11]
        height, width = before.shape[:2]
        changed = np.abs(after - before).sum(axis=2) > CHANGED
        pixels_per_unit = (
            (height / 2)
            / math.tan(math.radians(MESHCAT_FOV) / 2)
            * (SCENE_SIZE / float(np.ptp(robot.knot.vertices, axis=0).max()) / CAMERA_DISTANCE)
        )
        margin = NEAR + 2.0 * robot.joint_radius * pixels_per_unit
        near_moved = _near_sticks(robot, [np.zeros(12), q], moved, width, height, margin)
        near_held = _near_sticks(robot, [np.zeros(12)], held_sticks, width, height, margin / 2)
        assert changed.sum() > 2000, changed.sum()
        assert (changed & near_moved).sum() > 0.95 * changed.sum()
        only_held = near_held & ~near_moved
        assert (changed & only_held).sum() < 0.01 * only_held.sum()

        # A second tab shows the same loop, and a move there shows here.
        other = _open(browser, viewer.control_url)
        assert np.array_equal(other.evaluate("lkm.state.configuration"), q)
        assert float(other.locator("#slider-C").input_value()) == pytest.approx(q[2], abs=1e-3)
        _drag(other, "J", 0.0, -0.2)
        moved_j = other.evaluate("lkm.state.configuration[9]")
        page.wait_for_function(f"Math.abs(lkm.state.configuration[9] - ({moved_j!r})) < 1e-12")
        assert np.array_equal(
            page.evaluate("lkm.state.configuration"), other.evaluate("lkm.state.configuration")
        )
        assert float(page.locator("#slider-J").input_value()) == pytest.approx(
            other.evaluate("lkm.state.configuration[9]"), abs=1e-3
        )
        assert page.evaluate("lkm.latencies.length") > 0
        assert page.errors == [] and other.errors == []


def test_a_drag_into_an_interference_stops_and_says_why(tmp_path, browser, paper_robot):
    """A dragged to 0.5 rad: links GH and KL would touch near 0.18 (test_interference)."""
    with Viewer(paper_robot) as viewer:
        page = _open(browser, viewer.control())
        _drag(page, "A", 0.0, 0.5, steps=25)
        page.wait_for_function("lkm.state.stopped !== null")
        state = page.evaluate("lkm.state")
        assert state["stopped"]["reason"] == "interference"
        status = page.locator("#status")
        assert "Stopped: links GH and KL would touch" in status.inner_text()
        assert status.get_attribute("class") == "stopped"
        reached = state["configuration"][0]
        assert 0.1 < reached < 0.181
        # The slider went back to where the loop stopped, not where the pointer left it.
        assert float(page.locator("#slider-A").input_value()) == pytest.approx(reached, abs=1e-3)
        error, _ = _closure_and_bound(paper_robot, np.array(state["configuration"]), 0.0)
        assert error < 1e-9
        page.screenshot(path=str(tmp_path / "stopped.png"))
        # And it moves back out.
        _drag(page, "A", reached, 0.0)
        state = page.evaluate("lkm.state")
        assert state["stopped"] is None and abs(state["configuration"][0]) < 2e-3
        assert page.errors == []
