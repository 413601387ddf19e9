"""The ``lkm`` subcommands: parse arguments, call the library, print.

:mod:`lkm_pin.cli` runs them under the command line's contract (exit codes,
one-line errors, Ctrl-C); this module holds what each command does.

Subcommands:

* ``lkm report``: the paper's Cases 1-3, computed next to the printed figures.
* ``lkm rates R1 ... R6``: passive rates and end-effector twist for given active rates.
* ``lkm urdf``: write the URDF of a trefoil manipulator.
* ``lkm info``: mobility, loop Jacobian and admissible active sets at home.
* ``lkm solve A1 ... A6``: close the loop on the branch of home or ``--guess``
  (``--branch any``: Newton's nearest solution; ``--modes``: as ``lkm modes``).
* ``lkm modes A1 ... A6``: every assembly mode, certified complete.
* ``lkm track``: follow a path of active angles, configurations out as CSV or JSON.
* ``lkm singular``: singular values, determinant and condition of J_p.
* ``lkm view``: serve the manipulator in a Meshcat scene (``--animate``: a tracked loop;
  ``--control``: a page with a slider per active joint that moves it).
* ``lkm snapshot FILE.png``: render that scene with headless Chromium.
* ``lkm workspace``: sample the end-effector workspace, print its summary, plot it.
* ``lkm actuation``: rank every admissible set of active joints (``--workers`` or
  ``--scheduler``: on Dask), the ranking as CSV (``-o``) and a plot (``--plot``).
* ``lkm knots``: the catalogue; ``lkm identify FILE``: the knot type of a polygon.
* ``lkm torques``: the gravity torques that hold a closed configuration still [N m].
* ``lkm simulate --duration T``: forward dynamics of the closed loop (RK4), a summary and
  the trajectory as CSV or JSON (``-o``).
* ``lkm mjcf``: write the MJCF of the closed loop for MuJoCo (SI).

``urdf``, ``torques``, ``simulate`` and ``mjcf`` take the mass options
(``--length-unit``, ``--density``, ``--joint-mass``, ``--payload``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import logging
import math
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import ArrayLike

from .. import __version__
from ..analysis.closure import solve, solve_branch
from ..analysis.modes import METHOD, assembly_modes
from ..analysis.workspace import plot as plot_workspace
from ..errors import BranchError, InputError, Interrupted, SimulationError, TrackingError
from ..files import check_suffix, check_writable, write_text
from ..inputs import is_decimal
from ..knots import trefoil
from ..manipulator import KnotManipulator, load_urdf
from ..paper import PAPER_CASES, PAPER_DIMENSIONS, compare_with_paper, paper_manipulator
from ..progress import ProgressBar
from ..screws import Twist
from .contract import (
    EXIT_STOPPED,
    OneLineParser,
    UsageError,
    interrupt_pending,
    interrupt_status,
    interrupt_words,
)

if TYPE_CHECKING:
    from concurrent.futures import Executor

    from ..analysis.dynamics import Simulation
    from ..analysis.modes import PathModes
    from ..analysis.workspace import WorkspaceResult
    from ..view import Viewer

#: Printed as 0: values below this (relative to the largest printed with them).
PRINT_ZERO = 1e-9


def _cleaned(values: np.ndarray) -> np.ndarray:
    """Values with rounding noise (and -0) printed as 0: below PRINT_ZERO of the largest."""
    values = np.asarray(values, dtype=float)
    size = max(1.0, float(np.abs(values).max()))
    return np.where(np.abs(values) < PRINT_ZERO * size, 0.0, values)


def _fmt(values: np.ndarray, digits: int = 6) -> str:
    return "[" + ", ".join(f"{x:.{digits}g}" for x in _cleaned(values)) + "]"


def _twist_text(values: np.ndarray) -> str:
    text = _fmt(values)
    parts = text[1:-1].split(", ")
    return "[" + ", ".join(parts[:3]) + "; " + ", ".join(parts[3:]) + "]"


def _twist(robot: KnotManipulator, rates: Sequence[float], q: ArrayLike | None = None) -> Twist:
    """The end-effector twist of one vector of active rates (argparse gives one flat list)."""
    return cast(Twist, robot.end_effector_twist(rates, q))


def _robot_from_args(args: argparse.Namespace) -> KnotManipulator:
    """The manipulator the knot options describe; options that cannot apply are errors."""
    lengths = [f"--{name}" for name in "abc" if getattr(args, name, None) is not None]
    link_radius = getattr(args, "link_radius", None)
    mass = _mass_options(args)
    if getattr(args, "urdf_file", None):
        conflicting = [*lengths, *(["--knot"] if getattr(args, "knot", None) is not None else [])]
        if conflicting:
            raise InputError(
                "--urdf-file",
                args.urdf_file,
                f"no {', '.join(conflicting)} with it (the file defines the knot); "
                "--active, --cut and --link-radius apply to it",
            )
        robot = load_urdf(args.urdf_file)
        changes = {"cut": args.cut, "link_radius": link_radius, **mass}
        changes = {name: value for name, value in changes.items() if value is not None}
        if changes:
            robot = robot.replace(**changes)
        if args.active is not None:
            robot.set_active(args.active)
        return robot
    if getattr(args, "knot", None) is not None:
        if lengths:
            raise InputError(
                "--knot",
                args.knot,
                f"no {', '.join(lengths)} with it (the lengths size the paper's trefoil)",
            )
        from ..knots import catalog

        return KnotManipulator(
            catalog.get(args.knot),
            active=args.active,
            cut=args.cut,
            link_radius=link_radius,
            **mass,  # type: ignore[arg-type]
        )
    a, b, c = (
        PAPER_DIMENSIONS[name] if getattr(args, name) is None else getattr(args, name)
        for name in "abc"
    )
    return KnotManipulator(
        trefoil(a, b, c),
        active=args.active,
        cut=args.cut,
        link_radius=link_radius,
        **mass,  # type: ignore[arg-type]
    )


#: The mass options: (option, constructor keyword, whether 0 is allowed, what it is).
MASS_OPTIONS = (
    ("--length-unit", "length_unit", False, "metres per knot unit"),
    ("--density", "density", False, "a stick density [kg/m^3]"),
    ("--joint-mass", "joint_masses", True, "a mass [kg] at every joint"),
    ("--payload", "payload", True, "a payload mass [kg]"),
)


def _mass_options(args: argparse.Namespace) -> dict[str, float]:
    """The constructor's mass keywords from the mass options given, each checked."""
    mass: dict[str, float] = {}
    for option, keyword, zero, what in MASS_OPTIONS:
        value = getattr(args, option[2:].replace("-", "_"), None)
        if value is None:
            continue
        if not (math.isfinite(value) and (value >= 0 if zero else value > 0)):
            bound = ">= 0" if zero else "> 0"
            raise InputError(option, value, f"{what}, finite and {bound}")
        mass[keyword] = float(value)
    return mass


def _add_mass_options(parser: argparse.ArgumentParser) -> None:
    from ..model.mass import DEFAULT_DENSITY, DEFAULT_LENGTH_UNIT

    parser.add_argument(
        "--length-unit",
        type=float,
        default=None,
        metavar="M",
        help=f"metres per knot unit (default {DEFAULT_LENGTH_UNIT:g}: 1 unit = 1 mm)",
    )
    parser.add_argument(
        "--density",
        type=float,
        default=None,
        metavar="KG/M3",
        help=f"stick density [kg/m^3] (default {DEFAULT_DENSITY:g}, aluminium)",
    )
    parser.add_argument(
        "--joint-mass",
        type=float,
        default=None,
        metavar="KG",
        help="a point mass at every joint [kg], e.g. actuators (default 0)",
    )
    parser.add_argument(
        "--payload",
        type=float,
        default=None,
        metavar="KG",
        help="a point mass at the middle of the end-effector link's stick [kg] (default 0)",
    )


def _add_knot_options(parser: argparse.ArgumentParser) -> None:
    dims = PAPER_DIMENSIONS
    parser.add_argument("--a", type=float, help=f"length of GH, CD, KL (default {dims['a']:g})")
    parser.add_argument(
        "--b", type=float, help=f"length of LA, BC, DE, FG, HI, JK (default {dims['b']:g})"
    )
    parser.add_argument("--c", type=float, help=f"length of AB, EF, IJ (default {dims['c']:g})")
    parser.add_argument("--active", default=None, help="active joints, e.g. ABCJKL (default)")
    parser.add_argument(
        "--cut", default=None, help="joint at which the URDF tree is cut (default F)"
    )
    parser.add_argument(
        "--urdf-file", default=None, help="load this URDF instead of building a trefoil"
    )
    parser.add_argument("--knot", default=None, help="a catalogue knot instead (see lkm knots)")


def cmd_report(args: argparse.Namespace) -> int:
    """Print the paper's Cases 1-3 next to the printed figures."""
    robot = paper_manipulator()
    rows = compare_with_paper(robot)
    dims = ", ".join(f"{k} = {v:g}" for k, v in PAPER_DIMENSIONS.items())
    print(f"Lattice knot manipulator: 12-stick trefoil, {dims} (closes: a + c = 2 b)")
    passive = "".join(robot.labels[i] for i in robot.passive_indices)
    print(
        f"active {robot.active}, passive {passive}, "
        f"link {robot.fixed_link} fixed, end-effector link {robot.end_effector_link}; "
        f"mobility {tuple(robot.mobility())} (Grubler, instantaneous)"
    )
    print("twists are (w; v_O) in the fixed frame at A [rad/s; units/s]; pitch [units/rad]")
    disagreements = []
    for case in PAPER_CASES:
        print(f"\nCase {case.number} ({case.equations}): {case.description}")
        print(f"  {'quantity':<22}{'computed':<36}{'paper (printed)':<40}")
        for row in (r for r in rows if r.case == case.number):
            label = {"passive rates": "passive rates DEFGHI"}.get(row.quantity, row.quantity)
            if row.quantity == "twist":
                computed = _twist_text(row.computed)
            elif row.computed.size == 1:
                value = float(row.computed[0])
                computed = f"{value:.6g}" if abs(value) > PRINT_ZERO else "0"
            else:
                computed = _fmt(row.computed)
            mark = "agrees" if row.agrees else "DISAGREES"
            print(f"  {label:<22}{computed:<36}{row.printed.text:<40}{mark}")
            if not row.agrees:
                disagreements.append(row)
    total = len(rows)
    print(f"\n{total - len(disagreements)} of {total} printed figures agree with the computation.")
    for row in disagreements:
        print(f"Case {row.case} {row.quantity}: {row.note}")
    return 0


def cmd_rates(args: argparse.Namespace) -> int:
    """Print passive rates and the end-effector twist for given active rates."""
    robot = _robot_from_args(args)
    passive = robot.passive_rates(args.rates)
    twist = _twist(robot, args.rates)
    print(f"{robot!r}")
    print(f"active {robot.active}: {_fmt(np.asarray(args.rates, dtype=float))} rad/s")
    print(
        f"passive {''.join(robot.labels[i] for i in robot.passive_indices)}: {_fmt(passive)} rad/s"
    )
    print(f"end-effector twist (w; v_O): {_twist_text(twist.vector)}")
    axis = "none" if twist.axis_point is None else _fmt(twist.axis_point)
    print(
        f"amplitude {twist.amplitude:.6g}, pitch {twist.pitch:.6g}, axis point {axis}, "
        f"kind {twist.kind}"
    )
    return 0


def cmd_urdf(args: argparse.Namespace) -> int:
    """Write the URDF to a file or stdout."""
    robot = _robot_from_args(args)
    text = robot.to_urdf()
    if args.output in (None, "-"):
        sys.stdout.write(text)
    else:
        robot.save_urdf(args.output)
        print(f"wrote {args.output} ({robot.n} joints, cut at {robot.cut}, active {robot.active})")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    """Print vertices, mobility, the loop Jacobian and admissible active sets."""
    robot = _robot_from_args(args)
    print(f"{robot!r}")
    print("vertices (loop order, units):")
    for label, v in zip(robot.labels, robot.knot.vertices, strict=True):
        print(f"  {label}: {_fmt(v)}")
    grubler, instantaneous = robot.mobility()
    print(f"mobility: Grubler-Kutzbach {grubler}, instantaneous {instantaneous}")
    print("loop Jacobian at home, columns A..L, rows (w; v_O):")
    with np.printoptions(suppress=True, linewidth=160, precision=6):
        print(_cleaned(robot.loop_jacobian()))
    print(f"admissible active sets at home: {robot.count_admissible_active_sets()}")
    return 0


def _labelled(robot: KnotManipulator, q: np.ndarray) -> str:
    return "  ".join(f"{label}={value:+.12f}" for label, value in zip(robot.labels, q, strict=True))


def cmd_solve(args: argparse.Namespace) -> int:
    """Close the loop for given active angles and print the configuration."""
    robot = _robot_from_args(args)
    if args.modes:
        return cmd_modes(args)
    start = "home" if args.guess is None else "the guess"
    if args.branch == "any":
        result = solve(robot.loop, robot.actuation, args.angles, args.guess)
        how = f"found by Newton from {start} (the nearest solution, on any branch)"
    else:
        try:
            result = solve_branch(robot.loop, robot.actuation, args.angles, args.guess)
        except BranchError as exc:
            if exc.stop is None:  # a line too long to track: a usage error
                raise
            print(f"lkm solve: {exc}", file=sys.stderr)
            return EXIT_STOPPED
        how = (
            f"on the branch of {start}: Newton's answer, checked to be the one tracking reaches"
            if result.method == "newton"
            else f"on the branch of {start}: continuation was needed (Newton alone did not give "
            "it), the straight line of active angles tracked, then polished by Newton"
        )
    print(f"closed configuration (loop order, rad):\n  {_labelled(robot, result.q)}")
    print(
        f"closure error {result.error_norm:.2e} after {result.iterations} iterations; "
        f"sigma_min/sigma_max of J_p {result.smallest_singular_value:.4g}"
    )
    print(how)
    return 0


def cmd_modes(args: argparse.Namespace) -> int:
    """Print every assembly mode for given active angles, with its figures."""
    robot = _robot_from_args(args)
    modes = assembly_modes(robot.loop, robot.actuation, args.angles)
    count = "1 assembly mode" if len(modes) == 1 else f"{len(modes)} assembly modes"
    if modes.complete:
        print(f"{count} of {modes.complex_count} complex solutions of the passive chain")
        print(f"complete: {METHOD}, every check passed")
    else:
        print(f"{count} found; NOT certified complete, there may be others ({modes.problem})")
    if modes.merged:
        print(f"{modes.merged} real eigenvalues merged into modes already found (a double root)")
    for k, mode in enumerate(modes, start=1):
        print(f"mode {k}: {_labelled(robot, mode.q)}")
        c = mode.clearance
        limits = (
            "within limits"
            if mode.within_limits
            else "outside limits: " + ", ".join(mode.violations)
        )
        print(
            f"        closure error {mode.error_norm:.2e}, sigma_min/sigma_max of J_p "
            f"{mode.sigma:.4g}, clearance {c.distance:.4g} (links {c.names[0]} and "
            f"{c.names[1]}), {limits}"
        )
    return 0


def _read_path(
    robot: KnotManipulator, spec: str, rows: int, target: list[float] | None
) -> np.ndarray:
    if spec == "demo":
        return robot.demo_path(rows)
    if spec == "line":
        if target is None:
            raise InputError("--to", None, "the target active angles of the line path")
        return robot.line_path(target, rows)
    path = Path(spec)
    if not path.is_file():
        raise InputError("--path", spec, "'demo', 'line' or an existing CSV or JSON file")
    return _read_table(
        path, "active_path", "--path", f"rows of {len(robot.active_indices)} numbers"
    )


def _read_table(path: Path, key: str, option: str, expected: str) -> np.ndarray:
    """Rows of numbers from CSV (optional header, # comments) or JSON (a list or {key: list}).

    CSV cells are decimal numbers as written by people and programs (``1.5``,
    ``-2e-3``); Python-only spellings such as ``1_0`` are refused, as is a
    table that is not rows of equal length.
    """
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(option, str(path), f"a readable text file ({exc})") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except RecursionError:
            raise InputError(option, str(path), f"{expected} (the JSON nests too deeply)") from None
        except json.JSONDecodeError as exc:
            raise InputError(option, str(path), f"{expected} (not JSON: {exc})") from None
        if isinstance(data, dict):
            if key not in data:
                raise InputError(option, str(path), f'{expected}, or {{"{key}": rows}}')
            data = data[key]
        rows = data if isinstance(data, list) and all(isinstance(r, list) for r in data) else None
        if not rows or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for r in rows for x in r
        ):
            raise InputError(option, str(path), f"{expected}: a JSON list of lists of numbers")
    else:
        lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        if lines and not any(is_decimal(cell.strip()) for cell in lines[0].split(",")):
            lines = lines[1:]  # a header: names only
        rows = []
        for number, line in enumerate(lines, 1):
            cells = [cell.strip() for cell in line.split(",")]
            bad = next((cell for cell in cells if not is_decimal(cell)), None)
            if bad is not None:
                raise InputError(option, str(path), f"{expected} (data row {number}: {bad!r})")
            rows.append([float(cell) for cell in cells])
        if not rows:
            raise InputError(option, str(path), f"{expected} (the file has no data rows)")
    widths = sorted({len(r) for r in rows})
    if len(widths) != 1:
        raise InputError(option, str(path), f"{expected} (rows of {widths} numbers)")
    return np.array(rows, dtype=float)


#: Formats the workspace plot can be written in.
PLOT_SUFFIXES = (".png", ".pdf", ".svg")

#: Paths at least this long get a progress bar (unless --no-progress).
PROGRESS_ROWS = 500


def cmd_track(args: argparse.Namespace) -> int:
    """Track a path of active angles and write the configurations as CSV or JSON."""
    if args.output not in (None, "-"):
        check_writable(args.output, "-o")
    robot = _robot_from_args(args)
    if args.to is not None and args.path != "line":
        raise InputError("--to", " ".join(f"{x:g}" for x in args.to), "no --to unless --path line")
    path = _read_path(robot, args.path, args.rows, args.to)
    progress = None if args.no_progress or len(path) < PROGRESS_ROWS else ProgressBar("tracking")
    stopped = ""
    try:
        configurations = robot.track(path, progress=progress)
        status = 0
    except TrackingError as exc:
        print(f"lkm track: {exc}", file=sys.stderr)
        configurations, status = np.asarray(exc.configurations), EXIT_STOPPED
    except Interrupted as exc:  # keep the rows tracked so far
        if progress is not None:
            print(file=sys.stderr)
        configurations, status = np.asarray(exc.partial), interrupt_status()
        stopped = f"{interrupt_words()} after {exc.done} of {exc.total} path rows; "
    modes = robot.path_modes(configurations) if args.modes and len(configurations) else None
    if args.format == "json":
        document: dict[str, object] = {
            "labels": list(robot.labels),
            "active": robot.active,
            "configurations": np.asarray(configurations).tolist(),
        }
        if modes is not None:
            document["mode"] = list(modes.labels)
            document["real_modes"] = modes.counts.tolist()
            document["nearest_mode"] = [None if math.isinf(x) else x for x in modes.nearest]
        text = json.dumps(document) + "\n"
    else:
        out = io.StringIO()
        extra = ",mode,real_modes,nearest_mode" if modes is not None else ""
        out.write(",".join(robot.labels) + extra + "\n")
        for t, q in enumerate(configurations):
            row = ",".join(repr(float(x)) for x in q)
            if modes is not None:
                row += f",{modes.labels[t]},{modes.counts[t]},{float(modes.nearest[t])!r}"
            out.write(row + "\n")
        text = out.getvalue()
    if modes is not None:
        print(f"lkm track: {_describe_modes(modes)}", file=sys.stderr)
    if args.output in (None, "-"):
        sys.stdout.write(text)
        sys.stdout.flush()
        if stopped:
            print(f"lkm track: {stopped}wrote them to stdout", file=sys.stderr)
    else:
        write_text(args.output, text, "-o")
        print(
            f"lkm track: {stopped}wrote {len(configurations)} configurations to {args.output}",
            file=sys.stderr,
        )
    return status


def _describe_modes(modes: PathModes) -> str:
    """One line on the modes along a tracked path."""
    labels = sorted(set(modes.labels))
    on = f"on mode {labels[0]} throughout" if len(labels) == 1 else f"on modes {labels}"
    low, high = int(modes.counts.min()), int(modes.counts.max())
    counts = f"{low} real modes" if low == high else f"{low} to {high} real modes"
    text = f"{on}; {counts} along the path"
    if not modes.complete:
        text += " (not every row certified complete)"
    if modes.meetings:
        t = min(modes.meetings, key=lambda r: modes.nearest[r])
        text += (
            f"; passes within {modes.nearest[t]:.3g} rad of mode {modes.nearest_labels[t]} "
            f"at row {t}, near where the two meet (sigma_min/sigma_max of J_p {modes.sigma[t]:.3g})"
        )
    return text


def cmd_singular(args: argparse.Namespace) -> int:
    """Print the singularity report at a configuration."""
    robot = _robot_from_args(args)
    report = robot.singularity(args.q)
    with np.printoptions(precision=6, suppress=True, linewidth=160):
        print(
            f"active {report.active}; singular values normalised by the longest stick "
            f"L = {report.length_scale:g}"
        )
        print(f"  J_p singular values:  {report.jp_singular_values}")
        print(f"  loop singular values: {report.loop_singular_values}  (rank {report.loop_rank})")
    print(
        f"  det J_p = {report.jp_determinant:.6g} [length^3], condition {report.condition:.6g}"
        + ("  -> SINGULAR" if report.jp_singular else "")
    )
    print(f"admissible active sets here: {robot.count_admissible_active_sets(args.q)}")
    return 0


def _check_host(host: str) -> None:
    """An address to listen on: an IP address literal or localhost (no name lookups)."""
    import ipaddress

    try:
        ipaddress.ip_address(host)
    except ValueError:
        if host != "localhost":
            raise InputError(
                "--host",
                host,
                "an IP address of this machine, e.g. 127.0.0.1 (or 0.0.0.0 for every "
                "interface), or localhost",
            ) from None


def _viewer_for(args: argparse.Namespace) -> tuple[KnotManipulator, Viewer]:
    from ..view import Viewer

    _check_host(args.host)
    for option in ("rows", "fps"):
        value = getattr(args, option, None)
        if option == "rows" and value is not None and value < 2:
            raise InputError("--rows", value, "at least 2 configurations")
        if option == "fps" and value is not None and not (math.isfinite(value) and value > 0):
            raise InputError("--fps", value, "a positive finite frame rate")

    if args.port is not None and not 1 <= args.port <= 65535:
        raise InputError("--port", args.port, "a TCP port 1..65535")
    robot = _robot_from_args(args)
    q = getattr(args, "q", None)
    if q is not None:
        _check_closed(robot, q)
    viewer = Viewer(
        robot,
        zmq_url=args.zmq_url,
        host=args.host,
        port=args.port,
        axes=not args.no_axes,
        labels=not args.no_labels,
    )
    return robot, viewer


def _check_closed(robot: KnotManipulator, q: Sequence[float]) -> None:
    """Refuse to show a configuration that is not closed (nothing would say it is open)."""
    from ..model import CLOSURE_TOLERANCE

    error = robot.closure_error_norm(q)
    if not error <= CLOSURE_TOLERANCE:
        raise InputError(
            "--q",
            " ".join(f"{x:g}" for x in q),
            f"a closed configuration (its closure error is {error:.3g} > {CLOSURE_TOLERANCE:g}; "
            "lkm solve gives closed ones)",
        )


#: Largest snapshot width and height [pixels].
MAX_PIXELS = 8192


def _show_options(robot: KnotManipulator, viewer: Viewer, args: argparse.Namespace) -> None:
    """Show --q (checked closed by _viewer_for) and draw the --twist screw axis there."""
    if args.q is not None:
        viewer.show(args.q)
    if args.twist:
        viewer.show_twist(_twist(robot, args.twist, args.q))


def _check_control_options(args: argparse.Namespace) -> None:
    """Options that cannot go with --control, or without it (--animate: the parser refuses)."""
    if not args.control:
        if args.no_interference:
            raise UsageError("lkm view", "argument --no-interference: only with --control")
        return
    # --twist: its axis would stay where the loop started; --zmq-url: the page needs our server
    for option, given in (("--twist", args.twist), ("--zmq-url", args.zmq_url)):
        if given is not None:
            raise UsageError("lkm view", f"argument {option}: not allowed with argument --control")


def _serve_control(viewer: Viewer, args: argparse.Namespace) -> str:
    """Serve the control page from --q (default home); the lines that say where."""
    try:
        url = viewer.control(args.q, check_interference=not args.no_interference)
    except InputError as exc:
        if exc.name != "q":
            raise
        raise InputError("--q", " ".join(f"{x:g}" for x in args.q or ()), exc.expected) from None
    return f"Control page at {url}\nMeshcat scene at {viewer.url}\nCtrl-C to stop"


def cmd_view(args: argparse.Namespace) -> int:
    """Serve the manipulator in a Meshcat scene (or its control page) until Ctrl-C."""
    from ..view import wait_forever

    _check_control_options(args)
    robot, viewer = _viewer_for(args)
    with viewer:
        _show_options(robot, viewer, args)
        if args.control:
            wait_forever(viewer, _serve_control(viewer, args), stop=interrupt_pending)
            return 0
        note = ""
        if args.animate:
            path = robot.track(robot.demo_path(args.rows))
            viewer.play(path, fps=args.fps)
            note = (
                f"\nplaying a tracked demonstration loop of {len(path)} configurations "
                "(open Controls > Animations to replay)"
            )
        # a Ctrl-C that came while the scene was sent, and which pyzmq lost, ends it too
        wait_forever(
            viewer, f"Meshcat scene at {viewer.url}{note}\nCtrl-C to stop", stop=interrupt_pending
        )
    return 0


def cmd_snapshot(args: argparse.Namespace) -> int:
    """Render the scene to a PNG with headless Chromium."""
    from ..view import snapshot

    check_suffix(args.output, (".png",), "output")
    check_writable(args.output, "output")
    for option, pixels in (("--width", args.width), ("--height", args.height)):
        if not 16 <= pixels <= MAX_PIXELS:
            raise InputError(option, pixels, f"a size in pixels from 16 to {MAX_PIXELS}")
    robot, viewer = _viewer_for(args)
    with viewer:
        _show_options(robot, viewer, args)
        out = snapshot(viewer, args.output, width=args.width, height=args.height)
    print(f"wrote {out}")
    return 0


def _workspace_limits(
    robot: KnotManipulator, limit: float | None, joint_limits: Sequence[str] | None
) -> np.ndarray | None:
    """(n, 2) limits from --limit (every joint) and --joint-limit LABEL=LOW:HIGH (one joint)."""
    if limit is None and not joint_limits:
        return None
    if limit is not None and not (math.isfinite(limit) and limit > 0):
        raise InputError("--limit", limit, "a positive finite joint limit [rad]")
    bound = math.inf if limit is None else limit
    table = np.tile([-bound, bound], (robot.n, 1))
    for spec in joint_limits or ():
        label, _, bounds = spec.partition("=")
        low, _, high = bounds.partition(":")
        try:
            index = robot.labels.index(label.strip().upper())
            table[index] = (float(low), float(high))
        except ValueError:
            raise InputError(
                "--joint-limit",
                spec,
                f"LABEL=LOW:HIGH with a joint label of {''.join(robot.labels)} and numbers [rad], "
                "e.g. D=-0.5:0.5",
            ) from None
    return table


def cmd_workspace(args: argparse.Namespace) -> int:
    """Sample the end-effector workspace, print the summary, write the plot."""
    from ..workers import check_workers, process_pool, stop_pool

    if args.plot:
        check_suffix(args.plot, PLOT_SUFFIXES, "--plot")
        check_writable(args.plot, "--plot")
    workers = check_workers(args.workers, "--workers")
    robot = _robot_from_args(args)
    limits = _workspace_limits(robot, args.limit, args.joint_limit)
    progress = False if args.no_progress else None
    interrupted: Interrupted | None = None
    pool = process_pool(workers) if workers > 1 else None
    try:
        result = robot.sample_workspace(
            args.samples,
            args.range,
            limits,
            args.seed,
            pool,
            not args.no_interference,
            progress,
        )
    except Interrupted as exc:  # summarise the samples finished
        interrupted = exc
        result = cast("WorkspaceResult", exc.partial)
    finally:
        if pool is not None:
            stop_pool(pool)  # at once: queued chunks cancelled, running ones ended
    if interrupted is not None and not args.no_progress:
        print(file=sys.stderr)
    limit_text = "none" if args.limit is None else f"+-{args.limit:g} rad on every joint"
    if args.joint_limit:
        limit_text += ("; " if args.limit is not None else ", except ") + ", ".join(
            args.joint_limit
        )
    print(f"{robot.knot.name or 'lattice knot'}, active {robot.active}; joint limits {limit_text}")
    print(result.summary)
    if args.plot:
        print(f"wrote {plot_workspace(result, robot.loop, robot.actuation, args.plot)}")
    if interrupted is not None:
        print(
            f"lkm workspace: {interrupt_words()} after {interrupted.done} of "
            f"{interrupted.total} samples (the figures above are of those)",
            file=sys.stderr,
        )
        return interrupt_status()
    return 0


def cmd_actuation(args: argparse.Namespace) -> int:
    """Rank every admissible active set; write the CSV incrementally and the plot."""
    from .. import actuation
    from ..errors import SweepError
    from ..workers import check_scheduler, check_workers, dask_executor

    if args.workers is not None:
        check_workers(args.workers, "--workers")
    if args.scheduler is not None:
        check_scheduler(args.scheduler, "--scheduler")
    for option, value, low in (("--samples", args.samples, 1), ("--seed", args.seed, 0)):
        if value < low:
            raise InputError(option, value, f"a whole number >= {low}")
    if args.draw is not None and not 1 <= args.draw <= actuation.MAX_CANDIDATES:
        raise InputError(
            "--draw",
            args.draw,
            f"at most {actuation.MAX_CANDIDATES} candidate sets (the bound of a sweep), at least 1",
        )
    if not 0 < args.range <= math.pi:
        raise InputError("--range", args.range, "a half-width in (0, pi] [rad]")
    if args.output:
        check_suffix(args.output, (".csv",), "--output")
        check_writable(args.output, "--output")
    if args.plot:
        check_suffix(args.plot, PLOT_SUFFIXES, "--plot")
        check_writable(args.plot, "--plot")
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise InputError(
                "--plot", args.plot, 'no plot without matplotlib: pip install -e ".[workspace]"'
            ) from None
    if args.top < 1:
        raise InputError("--top", args.top, "a positive number of rows to print")
    robot = _robot_from_args(args)
    sets = args.sets  # one set per argument; single-letter sets may also be comma-separated
    if sets is not None and all(len(x) == 1 for x in robot.labels):
        sets = [item for spec in sets for item in spec.replace(",", " ").split()]
    progress = not args.no_progress  # every set takes seconds: a bar from the first
    where = "in this process"
    executor: contextlib.AbstractContextManager[Executor | None] = contextlib.nullcontext(None)
    if args.workers is not None or args.scheduler is not None:
        executor = dask_executor(args.workers, args.scheduler)
        where = (
            f"on a Dask LocalCluster of {args.workers} worker process"
            + ("es" if args.workers != 1 else "")
            if args.workers is not None
            else f"on the Dask cluster at {args.scheduler}"
        )
    for logger in ("distributed", "tornado", "asyncio"):  # errors here are one line of its own
        logging.getLogger(logger).setLevel(logging.CRITICAL)
    interrupted: Interrupted | None = None
    stopped: SweepError | None = None
    with executor as pool, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            ranking = actuation.rank(
                robot,
                args.samples,
                args.range,
                args.seed,
                pool,
                sets,
                draw=args.draw,
                output=args.output,
                progress=progress,
            )
        except Interrupted as exc:
            interrupted = exc
            ranking = cast("actuation.Ranking", exc.partial)
        except SweepError as exc:  # a worker died, the cluster went away: the rows done are kept
            stopped = exc
            ranking = cast("actuation.Ranking", exc.partial)
    for warning in caught:
        print(f"lkm actuation: warning: {' '.join(str(warning.message).split())}", file=sys.stderr)
    name = robot.knot.name or "lattice knot"
    how = (
        "the sets given"
        if args.sets is not None
        else f"the admissible ones of {args.draw} drawn"
        if args.draw is not None
        else "every admissible one"
    )
    print(
        f"{name}: {ranking.selected} active sets ({how}; {ranking.candidates} candidates), "
        f"{args.samples} workspace samples each within +-{args.range:g} rad of home, "
        f"interference checked"
    )
    print(f"score = {actuation.SCORE}, L = {robot.loop.scale:g} (higher is better)")
    if ranking.rows:
        print(actuation.table(ranking.rows[: args.top]))
    marked = robot.active
    try:
        row = ranking.row(marked)
        print(
            f"{row.active} ranks {row.rank} of {len(ranking)}: score {row.score:.4g}, "
            f"condition {row.condition:.4g}, dexterity {row.dexterity:.4g}, kept {row.kept}, "
            f"hull volume {row.hull_volume:.5g}"
        )
    except InputError:
        print(f"{marked} is not among the sets evaluated")
    print(
        f"{len(ranking) - ranking.resumed} sets evaluated {where} in {ranking.elapsed:.1f} s"
        + (f"; {ranking.resumed} taken from {args.output}" if ranking.resumed else "")
    )
    if args.output:
        print(f"wrote {args.output}")
    if args.plot and ranking.rows:
        print(f"wrote {actuation.plot(ranking, args.plot, mark=marked)}")
    if interrupted is not None:
        kept = f"; they are in {args.output} (the same command continues)" if args.output else ""
        print(
            f"lkm actuation: {interrupt_words()} after {interrupted.done} of "
            f"{interrupted.total} sets{kept}",
            file=sys.stderr,
        )
        return interrupt_status()
    if stopped is not None:
        print(f"lkm actuation: {' '.join(str(stopped).split())}", file=sys.stderr)
        return EXIT_STOPPED
    return 0


def cmd_knots(args: argparse.Namespace) -> int:
    """List the catalogue: sticks, knot type, mobility."""
    from ..knots import catalog

    print(f"{'name':<16}{'sticks':>7}  {'type':<16}{'mobility':>10}  source")
    for name in catalog.names():
        knot = catalog.get(name)
        kind = knot.knot_type()
        robot = KnotManipulator(knot)
        grubler, instantaneous = robot.mobility()
        label = (kind.name or "?") + (f" ({kind.chirality})" if kind.chirality else "")
        print(
            f"{name:<16}{knot.n:>7}  {label:<16}{grubler:>4} / {instantaneous:<3}  "
            f"{catalog.description(name)}"
        )
    print("mobility: Grubler-Kutzbach n - 6 / instantaneous n - rank J at home")
    return 0


def _read_vertices(spec: str) -> np.ndarray:
    path = Path(spec)
    if not path.is_file():
        raise InputError("FILE", spec, "an existing CSV or JSON file of vertices")
    return _read_table(path, "vertices", "FILE", "rows of 3 numbers x, y, z")


def cmd_identify(args: argparse.Namespace) -> int:
    """Identify the knot type of a lattice polygon given by its vertices."""
    from ..knots import LatticeKnot

    knot = LatticeKnot.from_vertices(_read_vertices(args.file), name=Path(args.file).stem)
    kind = knot.knot_type()
    print(f"{knot.n} sticks; {kind}")
    print(
        f"Fary-Milnor: total turning {kind.total_turning_angle / math.pi:g} pi "
        + ("> 4 pi, as a non-trivial knot needs" if kind.fary_milnor else "<= 4 pi: an unknot")
    )
    if knot.n > 6:
        grubler, instantaneous = KnotManipulator(knot).mobility()
        print(f"as a manipulator: mobility {grubler} (Grubler-Kutzbach), {instantaneous} at home")
    return 0


def _vector_text(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{x:g}" for x in values) + ")"


def _gravity_text(gravity: Sequence[float] | None) -> str:
    from ..analysis.dynamics import DEFAULT_GRAVITY

    return _vector_text(DEFAULT_GRAVITY if gravity is None else gravity) + " m/s^2"


def _mass_text(robot: KnotManipulator) -> str:
    """One line on what the robot weighs and in which units it is measured."""
    props = robot.mass_properties()
    mass = robot.loop.mass
    text = (
        f"{props.total:.6g} kg ({props.moving:.6g} kg moving; density "
        f"{mass.density:g} kg/m^3, 1 unit = {mass.length_unit:g} m"
    )
    if props.joint_masses.any():
        text += f", joint masses {props.joint_masses.sum():.6g} kg in all"
    if props.payload:
        text += f", payload {props.payload:g} kg"
    return text + ")"


def _closed_start(
    robot: KnotManipulator, args: argparse.Namespace, prog: str
) -> tuple[np.ndarray | None, str] | int:
    """The configuration --q or --angles name (None: home) and how it was given.

    ``--angles`` closes the loop on the branch of home; if no closed
    configuration is reached there, the stop is printed and EXIT_STOPPED returned.
    """
    if args.q is not None:
        return np.asarray(args.q, dtype=float), "the configuration --q"
    if args.angles is None:
        return None, "home"
    count = len(robot.active_indices)
    if len(args.angles) != count:
        raise InputError(
            "--angles",
            " ".join(f"{x:g}" for x in args.angles),
            f"{count} active joint angles [rad], for {robot.active}",
        )
    try:
        q = robot.solve_closure(args.angles)
    except BranchError as exc:
        if exc.stop is None:  # a line too long to track: a usage error
            raise
        print(f"{prog}: --angles: {exc}", file=sys.stderr)
        return EXIT_STOPPED
    angles = ", ".join(f"{x:g}" for x in args.angles)
    return q, f"active angles ({angles}) rad closed on the branch of home"


def cmd_torques(args: argparse.Namespace) -> int:
    """Print the gravity torques that hold a closed configuration still."""
    robot = _robot_from_args(args)
    start = _closed_start(robot, args, "lkm torques")
    if isinstance(start, int):
        return start
    q, where = start
    torques = robot.gravity_torques(q, args.gravity)
    print(f"{robot.knot.name or 'lattice knot'}, active {robot.active}, {_mass_text(robot)}")
    print(f"gravity {_gravity_text(args.gravity)}; at {where}")
    print("torques that hold it still (about each joint's home axis):")
    shown = _cleaned(torques)
    labels = [robot.labels[i] for i in robot.active_indices]
    for label, value in zip(labels, shown, strict=True):
        print(f"  {label}  {value:+.6g} N m")
    k = int(np.argmax(np.abs(shown)))
    print(f"largest: {abs(shown[k]):.6g} N m at joint {labels[k]}")
    return 0


#: Formats of lkm simulate -o, by the file's suffix.
SIMULATION_SUFFIXES = (".csv", ".json")
#: Most steps (duration / dt) lkm simulate takes (each row holds ~300 bytes).
MAX_STEPS = 1_000_000


def _simulation_text(robot: KnotManipulator, sim: Simulation, suffix: str, stop: str) -> str:
    """The trajectory as CSV (time, angles by label, energies) or JSON."""
    energy = sim.energy
    if suffix == ".json":
        document = {
            "labels": list(robot.labels),
            "active": robot.active,
            "dt": sim.dt,
            "method": sim.method,
            "times": sim.times.tolist(),
            "configurations": sim.configurations.tolist(),
            "velocities": sim.velocities.tolist(),
            "torques": sim.torques.tolist(),
            "kinetic": sim.kinetic.tolist(),
            "potential": sim.potential.tolist(),
            "energy": energy.tolist(),
            "closure": sim.closure.tolist(),
            "chart_switches": sim.chart_switches,
            "stopped": stop or None,
        }
        return json.dumps(document) + "\n"
    out = io.StringIO()
    out.write(",".join(["time", *robot.labels, "kinetic", "potential", "energy"]) + "\n")
    for t, q, kinetic, potential, total in zip(
        sim.times, sim.configurations, sim.kinetic, sim.potential, energy, strict=True
    ):
        cells = [float(t), *(float(x) for x in q), float(kinetic), float(potential), float(total)]
        out.write(",".join(repr(x) for x in cells) + "\n")
    return out.getvalue()


def _simulation_summary(sim: Simulation, wall: float, torque: bool) -> list[str]:
    steps = len(sim) - 1
    energy = sim.energy
    start, end = float(energy[0]), float(energy[-1])
    drift = end - start
    scale = abs(start) if start else 1.0
    largest = float(np.abs(energy - start).max())
    switches = (
        "1 chart switch" if sim.chart_switches == 1 else f"{sim.chart_switches} chart switches"
    )
    lines = [
        f"simulated {float(sim.times[-1]):g} s in {steps} steps of {sim.dt:g} s "
        f"({sim.method.upper()}), {wall:.3g} s wall time "
        f"({1e3 * wall / max(steps, 1):.3g} ms a step)",
        f"energy {start:.9g} J at the start, {end:.9g} J at the end: drift {drift:.3g} J "
        f"(relative {drift / scale:.3g})",
        f"largest |E - E_start| {largest:.3g} J; largest closure error "
        f"{float(sim.closure.max()):.3g} (normalised); {switches} (integration coordinates)",
    ]
    if torque:
        lines[1] += "; torques applied, so the energy changes by their work"
    return lines


def _check_simulation_times(duration: float, dt: float) -> int:
    """The number of steps of a simulation, after checking --duration and --dt."""
    if not (math.isfinite(duration) and duration > 0):
        raise InputError("--duration", duration, "a positive finite time [s]")
    if not (math.isfinite(dt) and dt > 0):
        raise InputError("--dt", dt, "a positive finite time step [s]")
    if dt > duration:
        raise InputError("--dt", dt, f"a time step no longer than --duration {duration:g} s")
    ratio = duration / dt
    if not ratio <= MAX_STEPS:
        raise InputError(
            "--duration", duration, f"at most {MAX_STEPS} steps of --dt {dt:g} s (got {ratio:.3g})"
        )
    return round(ratio)


def cmd_simulate(args: argparse.Namespace) -> int:
    """Simulate the closed loop, print a summary, write the trajectory."""
    if args.output is not None:
        check_suffix(args.output, SIMULATION_SUFFIXES, "-o")
        check_writable(args.output, "-o")
    steps = _check_simulation_times(args.duration, args.dt)
    robot = _robot_from_args(args)
    start = _closed_start(robot, args, "lkm simulate")
    if isinstance(start, int):
        return start
    q0, where = start
    bar = None if args.no_progress or steps < PROGRESS_ROWS else ProgressBar("simulating")
    done = [0]

    def progress(step: int, total: int) -> None:
        done[0] = step
        if bar is not None:
            bar(step, total)

    stop = ""
    began = time.perf_counter()
    try:
        sim = robot.simulate(
            q0,
            args.rates,
            args.torque,
            args.duration,
            args.dt,
            gravity=args.gravity,
            check_interference=not args.no_interference,
            progress=progress,
        )
        status = 0
    except SimulationError as exc:
        sim, status = cast("Simulation", exc.simulation), EXIT_STOPPED
        stop = f"stopped at t = {exc.time:.6g} s: {exc.reason.value}: {exc.detail}"
    except KeyboardInterrupt:
        if bar is not None and 0 < done[0] < steps:
            print(file=sys.stderr)
        print(
            f"lkm simulate: {interrupt_words()} after {done[0]} of {steps} steps "
            "(a simulation interrupted keeps nothing: nothing written)",
            file=sys.stderr,
        )
        return interrupt_status()
    wall = time.perf_counter() - began
    if stop:
        if bar is not None and 0 < done[0] < steps:
            print(file=sys.stderr)
        print(f"lkm simulate: {stop}", file=sys.stderr)
    print(f"{robot.knot.name or 'lattice knot'}, active {robot.active}, {_mass_text(robot)}")
    torque = args.torque is not None and any(args.torque)
    load = f"constant torques {_vector_text(args.torque)} N m" if torque else "unactuated"
    rates = "at rest" if args.rates is None else f"active rates {_vector_text(args.rates)} rad/s"
    print(f"from {where}, {rates}; {load}; gravity {_gravity_text(args.gravity)}")
    for line in _simulation_summary(sim, wall, torque):
        print(line)
    if args.output is not None:
        suffix = Path(args.output).suffix.lower()
        write_text(args.output, _simulation_text(robot, sim, suffix, stop), "-o")
        what = "the states up to the stop" if stop else "the trajectory"
        print(f"wrote {len(sim)} rows ({what}) to {args.output}")
    return status


def cmd_mjcf(args: argparse.Namespace) -> int:
    """Write the MJCF of the closed loop to a file or stdout."""
    if args.output not in (None, "-"):
        check_suffix(args.output, (".xml",), "-o")
        check_writable(args.output, "-o")
    if not (math.isfinite(args.timestep) and args.timestep > 0):
        raise InputError("--timestep", args.timestep, "a positive finite time step [s]")
    robot = _robot_from_args(args)
    text = robot.to_mjcf(timestep=args.timestep, gravity=args.gravity, integrator=args.integrator)
    if args.output in (None, "-"):
        sys.stdout.write(text)
    else:
        write_text(args.output, text, "-o")
        print(
            f"wrote {args.output} (MuJoCo, SI: {robot.n} joints, the loop closed by a weld at "
            f"{robot.cut}, active {robot.active}; {args.integrator}, timestep {args.timestep:g} s)"
        )
    return 0


def _add_viewer_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--zmq-url", default=None, help="use a running meshcat-server")
    parser.add_argument("--host", default="127.0.0.1", help="address the server listens on")
    parser.add_argument("--port", type=int, default=None, help="web port (default: from 7000)")
    parser.add_argument("--no-axes", action="store_true", help="no joint-axis arrows")
    parser.add_argument("--no-labels", action="store_true", help="no joint labels")
    parser.add_argument(
        "--twist",
        type=float,
        nargs="+",
        default=None,
        help="draw the end-effector screw axis for these active rates",
    )


def _add_start_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--q",
        type=float,
        nargs="+",
        default=None,
        help="a closed configuration, loop order [rad] (default home)",
    )
    group.add_argument(
        "--angles",
        type=float,
        nargs="+",
        default=None,
        metavar="A",
        help="active joint angles [rad]: the loop closed on the branch of home",
    )


def _add_gravity_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--gravity",
        type=float,
        nargs=3,
        default=None,
        metavar=("GX", "GY", "GZ"),
        help="gravity in the fixed frame [m/s^2] (default 0 0 -9.81)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lkm``."""
    parser = OneLineParser(prog="lkm", description="Lattice knot manipulators with Pinocchio.")
    parser.add_argument("--version", action="version", version=f"lkm-pin {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="print the traceback of an error (anywhere)"
    )
    sub = parser.add_subparsers(dest="command", required=True)

    report = sub.add_parser("report", help="the paper's Cases 1-3, computed vs printed")
    report.set_defaults(func=cmd_report)

    rates = sub.add_parser("rates", help="passive rates and end-effector twist for active rates")
    rates.add_argument("rates", type=float, nargs="+", help="active joint rates [rad/s]")
    _add_knot_options(rates)
    rates.set_defaults(func=cmd_rates)

    urdf = sub.add_parser("urdf", help="write the URDF (open tree + closure element)")
    _add_knot_options(urdf)
    urdf.add_argument("--link-radius", type=float, default=None, help="stick radius [units]")
    urdf.add_argument("-o", "--output", default=None, help="output file (default: stdout)")
    _add_mass_options(urdf)
    urdf.set_defaults(func=cmd_urdf)

    solve_p = sub.add_parser("solve", help="close the loop for given active angles")
    solve_p.add_argument("angles", type=float, nargs="+", help="active joint angles [rad]")
    solve_p.add_argument(
        "--guess",
        type=float,
        nargs="+",
        default=None,
        help="a full configuration (loop order) to start from",
    )
    solve_p.add_argument(
        "--branch",
        choices=("guess", "any"),
        default="guess",
        help="'guess': the configuration on the branch of --guess (default home), the one "
        "tracking the line of active angles from it reaches; 'any': Newton's nearest solution",
    )
    solve_p.add_argument("--modes", action="store_true", help="every assembly mode (as lkm modes)")
    _add_knot_options(solve_p)
    solve_p.set_defaults(func=cmd_solve)

    modes_p = sub.add_parser("modes", help="every assembly mode for given active angles")
    modes_p.add_argument("angles", type=float, nargs="+", help="active joint angles [rad]")
    _add_knot_options(modes_p)
    modes_p.set_defaults(func=cmd_modes)

    track_p = sub.add_parser("track", help="track a path of active angles")
    track_p.add_argument(
        "--path",
        default="demo",
        help="'demo' (a loop from home and back), 'line' (to --to), or a CSV/JSON "
        "file of active-angle rows",
    )
    track_p.add_argument("--to", type=float, nargs="+", default=None, help="end of the line path")
    track_p.add_argument("--rows", type=int, default=200, help="rows of a named path")
    track_p.add_argument("--format", choices=("csv", "json"), default="csv")
    track_p.add_argument("-o", "--output", default=None, help="output file (default stdout)")
    track_p.add_argument("--no-progress", action="store_true", help="no progress bar")
    track_p.add_argument(
        "--modes",
        action="store_true",
        help="label each row's assembly mode and report where the path nears two modes meeting",
    )
    _add_knot_options(track_p)
    track_p.set_defaults(func=cmd_track)

    singular = sub.add_parser("singular", help="singularity report of J_p and the loop Jacobian")
    singular.add_argument(
        "--q", type=float, nargs="+", default=None, help="a closed configuration (default home)"
    )
    _add_knot_options(singular)
    singular.set_defaults(func=cmd_singular)

    view = sub.add_parser("view", help="show the manipulator in a browser (Meshcat)")
    _add_knot_options(view)
    _add_viewer_options(view)
    view.add_argument(
        "--q", type=float, nargs="+", default=None, help="a closed configuration to show"
    )
    shown = view.add_mutually_exclusive_group()
    shown.add_argument(
        "--animate", action="store_true", help="play a tracked demonstration loop of active motion"
    )
    shown.add_argument(
        "--control", action="store_true", help="serve a page with a slider per active joint"
    )
    view.add_argument(
        "--no-interference",
        action="store_true",
        help="with --control: do not stop moves before links touch",
    )
    view.add_argument("--rows", type=int, default=120, help="configurations of the animation")
    view.add_argument("--fps", type=float, default=30.0, help="animation frame rate")
    view.set_defaults(func=cmd_view)

    snap = sub.add_parser("snapshot", help="render the Meshcat scene to a PNG (headless Chromium)")
    snap.add_argument("output", help="PNG file to write")
    snap.add_argument("--q", type=float, nargs="+", default=None, help="configuration to show")
    snap.add_argument("--width", type=int, default=1024)
    snap.add_argument("--height", type=int, default=768)
    _add_knot_options(snap)
    _add_viewer_options(snap)
    snap.set_defaults(func=cmd_snapshot)

    ws = sub.add_parser("workspace", help="sample the end-effector workspace")
    ws.add_argument("--samples", type=int, default=1000, help="active inputs to draw")
    ws.add_argument("--range", type=float, default=0.3, help="half-width of the active box [rad]")
    ws.add_argument(
        "--limit", type=float, default=None, help="joint limits +-LIMIT [rad], all joints"
    )
    ws.add_argument(
        "--joint-limit",
        action="append",
        metavar="LABEL=LOW:HIGH",
        help="limits of one joint [rad], e.g. D=-0.5:0.5 (repeatable; overrides --limit)",
    )
    ws.add_argument("--link-radius", type=float, default=None, help="stick radius [units]")
    ws.add_argument("--seed", type=int, default=0)
    ws.add_argument(
        "--workers",
        type=int,
        default=1,
        help="processes (a process pool if > 1; at most the cores available)",
    )
    ws.add_argument("--plot", default=None, help="write the plot here (.png, .pdf or .svg)")
    ws.add_argument("--no-interference", action="store_true", help="do not check link interference")
    ws.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_knot_options(ws)
    ws.set_defaults(func=cmd_workspace)

    act = sub.add_parser(
        "actuation",
        help="rank every admissible set of active joints",
        description="Evaluate every admissible set of active joints at home (condition of J_p, "
        "dexterity of the end-effector map, a workspace sample with interference checked) and "
        "rank them by score = (hull_volume / L^3) / (condition * dexterity). With -o the rows "
        "are kept as they finish, and the same command continues an interrupted sweep.",
    )
    act.add_argument(
        "--samples", type=int, default=2000, help="workspace samples per set (default 2000)"
    )
    act.add_argument(
        "--range", type=float, default=0.3, help="half-width of the active box [rad] (0.3)"
    )
    act.add_argument("--seed", type=int, default=0, help="seed of the workspace draw (and --draw)")
    place = act.add_mutually_exclusive_group()
    place.add_argument(
        "--workers", type=int, default=None, help="worker processes of a Dask LocalCluster"
    )
    place.add_argument(
        "--scheduler", default=None, help="a running Dask scheduler, tcp://HOST:PORT"
    )
    narrow = act.add_mutually_exclusive_group()
    narrow.add_argument("--sets", nargs="+", default=None, help="these active sets, e.g. ABCJKL")
    narrow.add_argument("--draw", type=int, default=None, help="draw this many candidate sets")
    act.add_argument(
        "-o",
        "--output",
        default=None,
        help="CSV of the rows, kept as they finish (rerun: continue)",
    )
    act.add_argument("--plot", default=None, help="write the plot here (.png, .pdf or .svg)")
    act.add_argument("--top", type=int, default=10, help="rows to print (default 10)")
    act.add_argument("--link-radius", type=float, default=None, help="stick radius [units]")
    act.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_knot_options(act)
    for action in act._actions:
        if "--active" in action.option_strings:
            action.help = "the set to mark in the table and the plot (default: the knot's, ABCJKL)"
    act.set_defaults(func=cmd_actuation)

    knots = sub.add_parser("knots", help="the catalogue of lattice knots")
    knots.set_defaults(func=cmd_knots)

    identify = sub.add_parser("identify", help="knot type of a lattice polygon (CSV/JSON vertices)")
    identify.add_argument("file", help="vertices in loop order, x,y,z per row (CSV) or JSON")
    identify.set_defaults(func=cmd_identify)

    info = sub.add_parser("info", help="mobility, loop Jacobian and admissible active sets")
    _add_knot_options(info)
    info.set_defaults(func=cmd_info)

    torques = sub.add_parser(
        "torques", help="gravity torques that hold a closed configuration still [N m]"
    )
    _add_start_options(torques)
    _add_gravity_option(torques)
    _add_mass_options(torques)
    _add_knot_options(torques)
    torques.set_defaults(func=cmd_torques)

    sim = sub.add_parser("simulate", help="forward dynamics of the closed loop (RK4)")
    sim.add_argument(
        "--duration", type=float, required=True, metavar="T", help="simulated time [s]"
    )
    sim.add_argument(
        "--dt", type=float, default=1e-3, metavar="DT", help="integration step [s] (default 0.001)"
    )
    _add_start_options(sim)
    sim.add_argument(
        "--rates",
        type=float,
        nargs="+",
        default=None,
        metavar="R",
        help="active joint rates at the start [rad/s] (default rest)",
    )
    sim.add_argument(
        "--torque",
        type=float,
        nargs="+",
        default=None,
        metavar="T",
        help="constant active joint torques [N m] (default none: the loop falls)",
    )
    _add_gravity_option(sim)
    sim.add_argument(
        "--no-interference", action="store_true", help="do not stop before links touch"
    )
    sim.add_argument(
        "-o",
        "--output",
        default=None,
        help="write the trajectory here: .csv (time, angles, energies) or .json (everything)",
    )
    sim.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_mass_options(sim)
    _add_knot_options(sim)
    sim.set_defaults(func=cmd_simulate)

    from ..model.mjcf import INTEGRATORS

    mjcf = sub.add_parser("mjcf", help="write the MJCF of the closed loop for MuJoCo (SI)")
    mjcf.add_argument("-o", "--output", default=None, help="output .xml file (default: stdout)")
    mjcf.add_argument(
        "--timestep", type=float, default=1e-3, metavar="DT", help="MuJoCo's time step [s]"
    )
    mjcf.add_argument(
        "--integrator", choices=INTEGRATORS, default="RK4", help="MuJoCo's integrator"
    )
    _add_gravity_option(mjcf)
    mjcf.add_argument("--link-radius", type=float, default=None, help="stick radius [units]")
    _add_mass_options(mjcf)
    _add_knot_options(mjcf)
    mjcf.set_defaults(func=cmd_mjcf)
    return parser
