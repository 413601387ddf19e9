"""Latency of the control page in a real browser, its parts, and the unit, in one run.

Run: python benchmarks/bench_control.py [--moves N] [--screenshot docs/control_page.png]
(needs playwright and a Chromium: Debian's ``chromium``)

The page (``Viewer.control()`` on the paper's trefoil) is opened in headless
Chromium at 1280 x 800, driven by Playwright. The mouse presses slider C's
thumb and moves it in steps of 0.05 rad (back and forth within +-0.3 rad),
waiting for each move to be drawn before the next step: a real drag, one
``input`` event per step. For each move the page records, from the input
event's time stamp:

* *applied*: its answer is in, every scene command before it applied to
  Meshcat's scene graph (the twelve links, the joint arrows and labels);
* *frame*: the first animation frame after that, in which Meshcat renders the
  scene (its own frame callback runs first);
* *next*: the frame after, by which the rendered frame has been shown.

The drag is then repeated with Meshcat's render replaced by a no-op: the
latency of the package's part alone (page, websocket, server, controller and
back), which a browser rendering in a millisecond or two (a GPU) would add a
frame's wait at most to.

In the same run it times the controller's own part (``controller.move`` of
0.05 rad from Python: tracking, readouts, scene commands), the unit (the
Pinocchio calls of one Newton iteration made from Python, as in
bench_engine.py) and the page's frame time (a render forced every frame).
Medians and 95th percentiles are printed; nothing is asserted.
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
from pathlib import Path

import numpy as np
from bench_engine import unit_calls
from timing import median_time

import lkm_pin
from lkm_pin.view import Viewer, find_chromium
from lkm_pin.view.viewer import CHROMIUM_FLAGS

#: Step of a move [rad] and the slider's thumb width [px] (the value is at its centre).
STEP = 0.05
THUMB = 16.0

FRAME_TIMES = """() => new Promise(done => {
  const times = [];
  function frame(t) {
    lkm.viewer.set_dirty();
    times.push(performance.now());
    if (times.length < 40) requestAnimationFrame(frame);
    else done(times.slice(1).map((t, i) => t - times[i]));
  }
  requestAnimationFrame(frame);
})"""


def _x(page, label: str, value: float) -> tuple[float, float]:
    slider = page.locator(f"#slider-{label}")
    box = slider.bounding_box()
    low, high = (float(slider.get_attribute(a)) for a in ("min", "max"))
    share = (value - low) / (high - low)
    return box["x"] + THUMB / 2 + share * (box["width"] - THUMB), box["y"] + box["height"] / 2


def _drag_latencies(page, label: str, moves: int) -> list[dict]:
    value = 0.0
    x, y = _x(page, label, value)
    page.mouse.move(x, y)
    page.mouse.down()
    direction = 1.0
    for _ in range(moves):
        if abs(value + direction * STEP) > 0.3:
            direction = -direction
        value += direction * STEP
        count = page.evaluate("lkm.latencies.length")
        page.mouse.move(*_x(page, label, value))
        page.wait_for_function(f"lkm.latencies.length > {count} && lkm.idle()", timeout=60_000)
    page.mouse.up()
    return page.evaluate("lkm.latencies")


def _percentiles(values: list[float]) -> tuple[float, float]:
    return statistics.median(values), float(np.percentile(values, 95))


def _serve(urls, stop) -> None:
    """The viewer and its control page, in a process of their own (as a user's would be)."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(150, 100, 50), active="ABCJKL")
    with Viewer(robot) as viewer:
        urls.put(viewer.control())
        stop.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=100)
    parser.add_argument("--screenshot", type=Path, default=None, help="save the page as a PNG")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(150, 100, 50), active="ABCJKL")
    flags = [f for f in CHROMIUM_FLAGS if f != "--headless"]
    context = multiprocessing.get_context("spawn")
    urls, stop = context.Queue(), context.Event()
    server = context.Process(target=_serve, args=(urls, stop))
    server.start()
    try:
        url = urls.get(timeout=120)
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=find_chromium(), args=flags)
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(url)
            page.wait_for_function("window.lkm && window.lkm.ready", timeout=60_000)
            page.wait_for_timeout(1000)
            software = page.evaluate("lkm.software")
            frames = page.evaluate(FRAME_TIMES)
            latencies = _drag_latencies(page, "C", args.moves)[1:]  # the first warms up
            # The same drag with Meshcat's render taken out: the package's pipeline alone.
            page.evaluate(
                "() => { lkm.viewer.render = () => { lkm.viewer.needs_render = false; }; }"
            )
            count = page.evaluate("lkm.latencies.length")
            bare = _drag_latencies(page, "C", args.moves)[count + 1 :]
            page.reload()
            page.wait_for_function("window.lkm && window.lkm.ready", timeout=60_000)
            if args.screenshot is not None:
                for name in ("screw", "ellipsoid"):
                    page.locator(f"#overlay-{name}").check()
                page.mouse.move(*_x(page, "A", page.evaluate("lkm.state.active_angles[0]")))
                page.mouse.down()
                page.mouse.move(*_x(page, "A", 0.12), steps=6)
                page.mouse.up()
                page.wait_for_function("lkm.idle()")
                page.wait_for_timeout(1500)
                page.screenshot(path=str(args.screenshot))
            browser.close()
    finally:
        stop.set()
        server.join(timeout=30)

    # The controller's own part, from Python, on a viewer of this process.
    with Viewer(robot) as viewer:
        viewer.control()
        controller = viewer.controller
        assert controller is not None
        step = np.zeros(6)
        step[2] = STEP
        targets = [step, np.zeros(6)]
        moves = iter(range(10**9))
        python_ms = 1e3 * median_time(lambda: controller.move(targets[next(moves) % 2]), 200)
    unit_ms = 1e3 * median_time(unit_calls(robot), 2000)

    print(f"control page, headless Chromium {'(software WebGL)' if software else ''} 1280 x 800, ")
    print(f"{len(latencies)} drag moves of {STEP} rad on slider C")
    print(f"{'':54s} {'median':>9s} {'95th pct':>9s} {'median x unit':>14s}")
    for key, what in (
        ("applied", "input event -> scene graph updated [ms]"),
        ("frame", "input event -> first frame after it (rendered) [ms]"),
        ("next", "input event -> the frame after (shown) [ms]"),
    ):
        median, p95 = _percentiles([m[key] for m in latencies])
        print(f"{what:54s} {median:9.2f} {p95:9.2f} {median / unit_ms:14.0f}")
    for key, what in (
        ("applied", "the same, Meshcat's render taken out [ms]"),
        ("sent", "  of which input event -> move sent [ms]"),
        ("first", "  input event -> first message of the answer [ms]"),
    ):
        median, p95 = _percentiles([m[key] for m in bare])
        print(f"{what:54s} {median:9.2f} {p95:9.2f} {median / unit_ms:14.0f}")
    median, p95 = _percentiles(frames)
    print(f"{'page frame time, a render every frame [ms]':54s} {median:9.2f} {p95:9.2f}")
    print(f"{'controller.move of 0.05 rad from Python [ms]':54s} {python_ms:9.3f}")
    print(f"{'unit: one Newton iteration of Pinocchio calls [ms]':54s} {unit_ms:9.4f}")
    print(f"controller.move / unit: {python_ms / unit_ms:.0f}x")


if __name__ == "__main__":
    main()
