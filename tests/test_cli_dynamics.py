"""The dynamics commands (lkm torques, simulate, mjcf) run as real processes.

Every figure printed or written is checked against the library's own answer
for the same inputs (:meth:`KnotManipulator.gravity_torques`,
:meth:`~KnotManipulator.simulate`, :meth:`~KnotManipulator.to_mjcf`), not
against numbers written here. Simulations are kept short (at most 50 steps).
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest
from test_cli_contract import _lkm

import lkm_pin
from lkm_pin.cli.contract import EXIT_OK, EXIT_STOPPED, EXIT_USAGE
from lkm_pin.errors import SimulationError

ANGLES = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
TORQUE_LINE = re.compile(r"^  ([A-Z])  ([-+][0-9.e+-]+) N m$", flags=re.M)


def _words(values: list[float]) -> list[str]:
    return [repr(float(x)) for x in values]


def _printed_torques(out: str) -> dict[str, float]:
    return {label: float(value) for label, value in TORQUE_LINE.findall(out)}


def _check_torques(out: str, robot: lkm_pin.KnotManipulator, expected: np.ndarray) -> None:
    """The printed torques are the library's to the 6 significant digits printed."""
    printed = _printed_torques(out)
    labels = [robot.labels[i] for i in robot.active_indices]
    assert list(printed) == labels
    scale = float(np.abs(expected).max())
    np.testing.assert_allclose([printed[x] for x in labels], expected, rtol=1e-5, atol=1e-5 * scale)
    k = int(np.argmax(np.abs(expected)))
    largest = re.search(r"^largest: ([0-9.e+-]+) N m at joint ([A-Z])$", out, flags=re.M)
    assert largest is not None, out
    assert largest.group(2) == labels[k]
    assert float(largest.group(1)) == pytest.approx(abs(expected[k]), rel=1e-5)


def test_torques_at_home_are_the_librarys(paper_robot):
    """Lkm torques prints robot.gravity_torques() joint by joint, in N m, and the largest."""
    done = _lkm("torques")
    assert done.returncode == EXIT_OK, done.stderr
    assert "at home" in done.stdout and "gravity (0, 0, -9.81) m/s^2" in done.stdout
    _check_torques(done.stdout, paper_robot, paper_robot.gravity_torques())


def test_torques_at_active_angles_with_gravity_and_masses():
    """--angles closes on the home branch; --gravity and the mass options reach the model."""
    gravity = [0.0, 9.81, -3.0]
    done = _lkm(
        "torques",
        "--angles",
        *_words(ANGLES),
        "--gravity",
        *_words(gravity),
        "--joint-mass",
        "0.05",
        "--payload",
        "0.1",
        "--density",
        "1000",
    )
    assert done.returncode == EXIT_OK, done.stderr
    robot = lkm_pin.KnotManipulator(
        lkm_pin.trefoil(), density=1000.0, joint_masses=0.05, payload=0.1
    )
    expected = robot.gravity_torques(robot.solve_closure(ANGLES), gravity)
    _check_torques(done.stdout, robot, expected)
    assert "on the branch of home" in done.stdout
    assert f"{robot.mass_properties().total:.6g} kg" in done.stdout


def test_torques_at_a_closed_q(paper_robot):
    """--q takes a full closed configuration."""
    q = paper_robot.solve_closure([0.05, -0.02, 0.03, 0.0, 0.01, -0.04])
    done = _lkm("torques", "--q", *_words(list(q)))
    assert done.returncode == EXIT_OK, done.stderr
    _check_torques(done.stdout, paper_robot, paper_robot.gravity_torques(q))


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    return rows[0], np.array(rows[1:], dtype=float)


def test_simulate_writes_the_librarys_trajectory_as_csv(tmp_path, paper_robot):
    """The CSV's times, angles and energies are a library simulation of the same inputs."""
    out = tmp_path / "fall.csv"
    done = _lkm("simulate", "--duration", "0.05", "--angles", *_words(ANGLES), "-o", str(out))
    assert done.returncode == EXIT_OK, done.stderr
    sim = paper_robot.simulate(paper_robot.solve_closure(ANGLES), duration=0.05, dt=1e-3)
    header, table = _read_csv(out)
    assert header == ["time", *paper_robot.labels, "kinetic", "potential", "energy"]
    assert table.shape == (len(sim), 16)
    np.testing.assert_allclose(table[:, 0], sim.times, rtol=0, atol=1e-12)
    np.testing.assert_allclose(table[:, 1:13], sim.configurations, rtol=0, atol=1e-9)
    np.testing.assert_allclose(table[:, 13], sim.kinetic, rtol=0, atol=1e-9)
    np.testing.assert_allclose(table[:, 14], sim.potential, rtol=0, atol=1e-9)
    np.testing.assert_allclose(table[:, 15], sim.energy, rtol=0, atol=1e-9)
    # The summary: steps, time, the energies at the ends, the closure, the file.
    text = done.stdout
    assert "simulated 0.05 s in 50 steps of 0.001 s (RK4)" in text
    assert f"energy {sim.energy[0]:.9g} J at the start, {sim.energy[-1]:.9g} J at the end" in text
    assert f"largest closure error {sim.closure.max():.3g}" in text
    assert f"wrote {len(sim)} rows (the trajectory) to {out}" in text
    assert "s wall time" in text
    assert done.stderr == ""  # 50 steps: no progress bar


def test_simulate_json_with_rates_torques_and_gravity(tmp_path, paper_robot):
    """--rates, --torque and --gravity are the library's v0, torque and gravity."""
    out = tmp_path / "push.json"
    rates, torque, gravity = [1.0, 0, -0.5, 0, 0, 0.5], [0.01, 0, 0, 0, -0.005, 0], [0, 0, -1.62]
    done = _lkm(
        "simulate",
        "--duration",
        "0.03",
        "--dt",
        "0.002",
        "--rates",
        *_words(rates),
        "--torque",
        *_words(torque),
        "--gravity",
        *_words(gravity),
        "-o",
        str(out),
    )
    assert done.returncode == EXIT_OK, done.stderr
    sim = paper_robot.simulate(None, rates, torque, 0.03, 0.002, gravity=gravity)
    document = json.loads(out.read_text())
    assert document["labels"] == list(paper_robot.labels)
    assert document["active"] == paper_robot.active and document["stopped"] is None
    assert document["dt"] == 0.002 and document["chart_switches"] == sim.chart_switches
    for key in ("times", "configurations", "velocities", "torques", "energy", "closure"):
        np.testing.assert_allclose(document[key], getattr(sim, key), rtol=0, atol=1e-9, err_msg=key)
    assert "torques applied" in done.stdout


def test_simulate_stopped_writes_the_states_before_the_stop(tmp_path, paper_robot):
    """An interference stops it: one line, exit 3, the rows simulated written and said so."""
    out = tmp_path / "stop.csv"
    argv = ["--duration", "0.2", "--dt", "0.004", "--angles", *_words(ANGLES)]
    done = _lkm("simulate", *argv, "-o", str(out))
    assert done.returncode == EXIT_STOPPED, done.stderr
    with pytest.raises(SimulationError) as caught:
        paper_robot.simulate(paper_robot.solve_closure(ANGLES), duration=0.2, dt=0.004)
    stop = caught.value
    assert done.stderr.splitlines() == [
        f"lkm simulate: stopped at t = {stop.time:.6g} s: {stop.reason.value}: {stop.detail}"
    ]
    _, table = _read_csv(out)
    np.testing.assert_allclose(table[:, 1:13], stop.simulation.configurations, atol=1e-9)
    assert f"wrote {len(stop.simulation)} rows (the states up to the stop)" in done.stdout
    # Without the interference check it runs to the end.
    free = _lkm("simulate", *argv, "--no-interference")
    assert free.returncode == EXIT_OK, free.stderr
    assert "simulated 0.2 s in 50 steps" in free.stdout


def test_simulate_shows_progress_for_long_runs():
    """500 steps or more get a progress bar on stderr (unless --no-progress)."""
    done = _lkm("simulate", "--duration", "0.05", "--dt", "1e-4")
    assert done.returncode == EXIT_OK, done.stderr
    assert "simulating [" in done.stderr and done.stderr.endswith("] 500/500\n")
    quiet = _lkm("simulate", "--duration", "0.05", "--dt", "1e-4", "--no-progress")
    assert quiet.returncode == EXIT_OK and quiet.stderr == ""


def test_mjcf_loads_in_mujoco_with_the_weld(tmp_path):
    """Lkm mjcf -o FILE.xml writes what to_mjcf gives; MuJoCo reads one weld (neq 1)."""
    mujoco = pytest.importorskip("mujoco")
    out = tmp_path / "trefoil.xml"
    options = ["--timestep", "0.002", "--integrator", "Euler", "--payload", "0.2"]
    done = _lkm("mjcf", "-o", str(out), *options)
    assert done.returncode == EXIT_OK, done.stderr
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), payload=0.2)
    text = out.read_text()
    assert text == robot.to_mjcf(timestep=0.002, integrator="Euler")
    model = mujoco.MjModel.from_xml_string(text)
    assert model.neq == 1 and model.njnt == 12
    assert model.opt.timestep == pytest.approx(0.002)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert float(model.body_mass.sum()) == pytest.approx(robot.mass_properties().total)
    assert f"wrote {out}" in done.stdout


def test_urdf_takes_the_mass_options(tmp_path):
    """Lkm urdf --density writes the inertias of that density (read back by load_urdf)."""
    out = tmp_path / "light.urdf"
    done = _lkm("urdf", "--density", "1000", "--length-unit", "0.002", "-o", str(out))
    assert done.returncode == EXIT_OK, done.stderr
    expected = lkm_pin.KnotManipulator(lkm_pin.trefoil(), density=1000.0, length_unit=0.002)
    loaded = lkm_pin.load_urdf(out)
    assert loaded.mass_properties().total == pytest.approx(expected.mass_properties().total)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--duration", "-1", "-o", "{tmp}/x.csv"], "invalid --duration: got -1.0"),
        (["simulate", "--duration", "0.01", "--dt", "0.1", "-o", "{tmp}/x.csv"], "--dt"),
        (["simulate", "--duration", "0.01", "--dt", "0", "-o", "{tmp}/x.csv"], "--dt"),
        (["simulate", "--duration", "1e300", "--dt", "1e-10", "-o", "{tmp}/x.csv"], "at most"),
        (["simulate", "--duration", "0.01", "-o", "{tmp}/x.txt"], "ending in .csv or .json"),
        (["simulate", "--duration", "0.01", "-o", "{tmp}/no/such/x.csv"], "existing directory"),
        (["simulate", "--duration", "0.01", "--q", *["0.1"] * 12, "-o", "{tmp}/x.csv"], "close"),
        (["simulate", "--duration", "0.01", "--rates", "1", "-o", "{tmp}/x.csv"], "v0"),
        (["simulate", "--duration", "0.01", "--density", "-1", "-o", "{tmp}/x.json"], "density"),
        (["torques", "--q", *["0.1"] * 12], "does not close the loop"),
        (["torques", "--angles", "0.1", "0.2"], "6 active joint angles"),
        (["torques", "--density", "-1"], "invalid --density: got -1.0"),
        (["torques", "--joint-mass", "nan"], "invalid --joint-mass"),
        (["torques", "--length-unit", "0"], "invalid --length-unit"),
        (["torques", "--payload", "-0.1"], "invalid --payload"),
        (["torques", "--gravity", "0", "0", "nan"], "gravity"),
        (["torques", "--q", "0", "--angles", "0"], "not allowed with argument"),
        (["mjcf", "-o", "{tmp}/x.urdf"], "ending in .xml"),
        (["mjcf", "-o", "{tmp}/x.xml", "--timestep", "0"], "invalid --timestep"),
        (["mjcf", "-o", "{tmp}/x.xml", "--integrator", "leapfrog"], "invalid choice"),
    ],
)
def test_bad_inputs_are_one_line_and_write_nothing(tmp_path, argv, message):
    """Each refusal is one line on stderr with status 2, and no file is left behind."""
    done = _lkm(*(word.replace("{tmp}", str(tmp_path)) for word in argv))
    assert done.returncode == EXIT_USAGE, (done.stdout, done.stderr)
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert done.stderr.startswith(f"lkm {argv[0]}: error: ") and message in done.stderr
    assert done.stdout == ""
    assert not list(tmp_path.iterdir())
