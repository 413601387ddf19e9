"""The end-effector workspace, by sampling the active joints.

:func:`sample` draws n active inputs uniformly within +-active_range of home,
and for each one tracks the straight line of active angles from home to it
(:func:`lkm_pin.analysis.closure.track`, steps of at most :data:`STEP` rad). A sample is
kept when the whole line is tracked: the configuration it ends at is closed,
on the home branch (continuation never jumps branches), interference-free
all along (so the knot type is that of home) and within the joint limits. A
sample is rejected, and the reason counted, when tracking stops before a
singularity, an interference, a joint limit, or when the corrector fails.

The samples are drawn from the seed before any work is shared out, and the
results are put back in sample order, so the same seed gives the same result
whatever the executor. Work goes to any ``concurrent.futures.Executor`` as
chunks; each worker builds its own loop model from the URDF text (one per
thread), so that pools and clusters share nothing but text. Without an
executor the loop model itself is used, and nothing is emitted or parsed.

Needs scipy (convex hull); the plot needs matplotlib: ``pip install lkm-pin[workspace]``.
"""

from __future__ import annotations

import math
import threading
from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError, Interrupted, LKMError, StopReason, TrackingError
from ..files import atomic_path
from ..inputs import as_real_array, check_count, check_flag
from ..model import Actuation, LoopModel
from ..progress import ProgressBar
from .closure import track
from .kinematics import compute_end_effector_placement

#: Largest step of active angles between tracked rows on the way to a sample [rad].
STEP = 0.05
#: Samples per chunk of work sent to an executor.
CHUNK = 64
#: Runs with at least this many samples show a progress bar (unless progress=False).
PROGRESS_SAMPLES = 1000
#: Rejection reasons, in the order the summary lists them.
REASONS = tuple(StopReason)


@dataclass(frozen=True)
class WorkspaceSummary:
    """Figures of a sampled workspace.

    Attributes:
        samples: Active inputs drawn.
        kept: Samples reached from home on one branch, interference-free, within limits.
        rejected: Count of rejected samples per :class:`~lkm_pin.errors.StopReason`.
        position_min: Smallest end-effector position per axis [length].
        position_max: Largest end-effector position per axis [length].
        max_rotation: Largest rotation of the end-effector from its home orientation [rad].
        hull_volume: Volume of the convex hull of the kept positions [length^3]
            (0 if fewer than 4 points or all in a plane).
        active_range: Half-width of the sampled box of active angles [rad].
        link_radius: Stick radius of the interference model [length].
        interference_checked: Whether interference was checked.
    """

    samples: int
    kept: int
    rejected: dict[StopReason, int]
    position_min: NDArray[np.float64]
    position_max: NDArray[np.float64]
    max_rotation: float
    hull_volume: float
    active_range: NDArray[np.float64]
    link_radius: float
    interference_checked: bool

    @property
    def rejected_fraction(self) -> float:
        """Fraction of the samples rejected."""
        return 1.0 - self.kept / self.samples if self.samples else 0.0

    @property
    def position_range(self) -> NDArray[np.float64]:
        """Extent of the positions per axis [length]."""
        return self.position_max - self.position_min

    def __str__(self) -> str:
        lines = [
            f"{self.samples} samples of the active angles within +-"
            + ", ".join(f"{r:g}" for r in np.unique(self.active_range))
            + f" rad of home; kept {self.kept} ({100 * (1 - self.rejected_fraction):.1f} %)",
            "rejected: " + ", ".join(f"{k.value} {v}" for k, v in self.rejected.items() if v)
            if any(self.rejected.values())
            else "rejected: none",
            f"stick radius {self.link_radius:g}, interference "
            + ("checked" if self.interference_checked else "not checked"),
        ]
        if self.kept:
            for axis, lo, hi in zip("xyz", self.position_min, self.position_max, strict=True):
                lines.append(f"end-effector {axis}: {lo:.6g} .. {hi:.6g} (range {hi - lo:.6g})")
            lines.append(
                f"largest rotation from home: {self.max_rotation:.6g} rad "
                f"({math.degrees(self.max_rotation):.4g} deg)"
            )
            lines.append(f"convex hull volume of the positions: {self.hull_volume:.6g}")
        return "\n".join(lines)


@dataclass(frozen=True)
class WorkspaceResult:
    """Kept samples and their summary.

    Attributes:
        poses: (k, 4, 4) end-effector placements oMe (homogeneous) [length].
        positions: (k, 3) end-effector positions [length].
        configurations: (k, n) closed configurations, loop order [rad].
        active: (k, n - 6) active inputs of the kept samples [rad].
        reasons: Per drawn sample, None if kept or the rejection reason.
        summary: The figures.
    """

    poses: NDArray[np.float64]
    positions: NDArray[np.float64]
    configurations: NDArray[np.float64]
    active: NDArray[np.float64]
    reasons: tuple[StopReason | None, ...]
    summary: WorkspaceSummary = field(repr=False)


# One loop model per worker thread and URDF text.
_LOCAL = threading.local()


def worker_loop(urdf: str) -> tuple[LoopModel, Actuation]:
    """In a worker: the loop model and actuation of a URDF text, built once per thread.

    Pools and clusters share nothing with their owner but text; a worker
    keeps the last model it built, so the tasks of one analysis parse it once.
    """
    cached = getattr(_LOCAL, "loop", None)
    if cached is None or cached[0] != urdf:
        loop, active = LoopModel.from_urdf(urdf)
        actuation = Actuation(loop.labels, tuple(sorted(loop.labels.index(x) for x in active)))
        cached = (urdf, loop, actuation)
        _LOCAL.loop = cached
    return cached[1], cached[2]


def _work(
    urdf: str, samples: NDArray[np.float64], check_interference: bool
) -> list[tuple[StopReason | None, NDArray[np.float64] | None]]:
    """In a worker: track home -> each sample, on a loop model of the worker's own."""
    loop, actuation = worker_loop(urdf)
    return _track_samples(loop, actuation, samples, check_interference, [])


def _track_samples(
    loop: LoopModel,
    actuation: Actuation,
    samples: NDArray[np.float64],
    check_interference: bool,
    out: list[tuple[StopReason | None, NDArray[np.float64] | None]],
) -> list[tuple[StopReason | None, NDArray[np.float64] | None]]:
    """Track home -> each sample, appending (None, q) if reached, (reason, None) if not."""
    for target in samples:
        rows = max(2, math.ceil(float(np.abs(target).max()) / STEP) + 1)
        path = np.linspace(0.0, 1.0, rows)[:, None] * target[None, :]
        try:
            configurations = track(loop, actuation, path, check_interference=check_interference)
        except TrackingError as error:
            out.append((error.reason, None))
            continue
        out.append((None, configurations[-1]))
    return out


def sample(
    loop: LoopModel,
    actuation: Actuation,
    n: int,
    active_range: float | ArrayLike,
    limits: NDArray[np.float64] | None = None,
    seed: int = 0,
    executor: Executor | None = None,
    check_interference: bool = True,
    progress: bool | Callable[[int, int], None] | None = None,
) -> WorkspaceResult:
    """Sample the workspace of the end-effector (see the module docstring).

    Args:
        loop: The loop model.
        actuation: The actuation.
        n: Number of active inputs to draw.
        active_range: Half-width [rad] of the box of active angles around home,
            one value or one per active joint.
        limits: (n, 2) joint limits to honour instead of the loop's; None keeps them.
        seed: Seed of the draw.
        executor: Where to run the chunks (default: in this process).
        check_interference: Reject samples whose path makes two links touch.
        progress: True or False to force a progress bar on stderr, a callback
            progress(done, total), or None for a bar from 1000 samples.

    Raises:
        InputError: For a bad argument (each is checked before any work).
        Interrupted: On Ctrl-C, with the result of the samples finished (the
            first ``done`` of the draw) as ``.partial``; queued chunks are
            cancelled (an executor's running chunks are the executor's to stop:
            :func:`lkm_pin.workers.stop_pool`).
    """
    n = check_count("n", n, 1, "a positive number of samples")
    seed = check_count("seed", seed, 0, "a whole number >= 0")
    check_interference = check_flag("check_interference", check_interference)
    if executor is not None and not isinstance(executor, Executor):
        raise InputError("executor", executor, "None or a concurrent.futures.Executor")
    if not (progress is None or isinstance(progress, (bool, np.bool_)) or callable(progress)):
        raise InputError("progress", progress, "None, True, False or a callable")
    count = len(actuation.active)
    spread = as_real_array(active_range)
    if spread.shape not in ((), (count,)):
        spread = np.full(0, np.nan)
    half = np.broadcast_to(spread, (count,)).copy() if spread.size else np.full(count, np.nan)
    if not (np.isfinite(half).all() and (half > 0).all() and (half <= math.pi).all()):
        raise InputError(
            "active_range",
            active_range,
            "half-widths in (0, pi] [rad] (a wider box only repeats joint angles)",
        )
    if limits is not None:
        table = as_real_array(limits)
        if table.shape != (loop.n, 2):
            raise InputError(
                "limits", limits, f"None or an ({loop.n}, 2) array of joint limits [rad]"
            )
        loop = loop.replace(limits=table)
    _hull_tools()
    compute_end_effector_placement(loop, actuation)  # this process's engine, for the summary
    rng = np.random.default_rng(seed)
    targets = rng.uniform(-1.0, 1.0, (n, count)) * half
    chunks = [targets[i : i + CHUNK] for i in range(0, n, CHUNK)]
    report = _progress_callback(progress, n)
    results: list[tuple[StopReason | None, NDArray[np.float64] | None]] = []
    futures: list[Future[list[tuple[StopReason | None, NDArray[np.float64] | None]]]] = []
    try:
        if executor is None:
            for chunk in chunks:
                _track_samples(loop, actuation, chunk, check_interference, results)
                if report:
                    report(len(results), n)
        else:
            urdf = loop.to_urdf(actuation.active)  # what the workers build their loop model from
            futures = [executor.submit(_work, urdf, chunk, check_interference) for chunk in chunks]
            for future in futures:  # in submission order: deterministic
                results += future.result()
                if report:
                    report(len(results), n)
    except KeyboardInterrupt:
        for future in futures:
            future.cancel()
        done = len(results)  # the first `done` samples, in draw order
        partial = _collect(loop, actuation, targets[:done], results, half, check_interference)
        raise Interrupted("samples", done, n, partial) from None
    return _collect(loop, actuation, targets, results, half, check_interference)


def _progress_callback(
    progress: bool | Callable[[int, int], None] | None, n: int
) -> Callable[[int, int], None] | None:
    if callable(progress):
        return progress
    if progress or (progress is None and n >= PROGRESS_SAMPLES):
        return ProgressBar("sampling")
    return None


def _collect(
    loop: LoopModel,
    actuation: Actuation,
    targets: NDArray[np.float64],
    results: Sequence[tuple[StopReason | None, NDArray[np.float64] | None]],
    half: NDArray[np.float64],
    check_interference: bool,
) -> WorkspaceResult:
    kept = [i for i, (reason, _) in enumerate(results) if reason is None]
    configurations = np.array([results[i][1] for i in kept]).reshape(len(kept), loop.n)
    poses = np.array(
        [compute_end_effector_placement(loop, actuation, q).homogeneous for q in configurations]
    ).reshape(len(kept), 4, 4)
    positions = poses[:, :3, 3]
    home = compute_end_effector_placement(loop, actuation).rotation
    rotations = _rotations(poses, home)
    counts = Counter(reason for reason, _ in results if reason is not None)
    summary = WorkspaceSummary(
        samples=len(results),
        kept=len(kept),
        rejected={reason: counts.get(reason, 0) for reason in REASONS},
        position_min=positions.min(axis=0) if len(kept) else np.full(3, np.nan),
        position_max=positions.max(axis=0) if len(kept) else np.full(3, np.nan),
        max_rotation=float(rotations.max()) if len(rotations) else 0.0,
        hull_volume=_hull_volume(positions),
        active_range=half,
        link_radius=loop.link_radius,
        interference_checked=check_interference,
    )
    return WorkspaceResult(
        poses,
        positions,
        configurations,
        targets[kept],
        tuple(reason for reason, _ in results),
        summary,
    )


def _hull_tools() -> tuple[Any, type[Exception]]:
    """The convex hull class of scipy and its error, imported before the work starts.

    So an interrupted run is summarised at once, and a missing scipy is
    reported before any sample is drawn.
    """
    try:
        from scipy.spatial import ConvexHull, QhullError
    except ImportError as exc:  # pragma: no cover - scipy is in the workspace extra
        raise LKMError("workspace summaries need scipy: pip install lkm-pin[workspace]") from exc
    return ConvexHull, QhullError


def _hull_volume(points: NDArray[np.float64]) -> float:
    if len(points) < 4:
        return 0.0
    ConvexHull, QhullError = _hull_tools()
    try:
        return float(ConvexHull(points).volume)
    except QhullError:  # all points in a plane or a line
        return 0.0


def _rotations(poses: NDArray[np.float64], home: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angle of each pose's rotation relative to home, |log3(R_home^T R)| [rad]."""
    return np.array([float(np.linalg.norm(pin.log3(home.T @ T[:3, :3]))) for T in poses])


def rotation_angles(
    result: WorkspaceResult, loop: LoopModel, actuation: Actuation
) -> NDArray[np.float64]:
    """Rotation of each kept end-effector pose from its home orientation [rad]."""
    return _rotations(result.poses, compute_end_effector_placement(loop, actuation).rotation)


def plot(
    result: WorkspaceResult, loop: LoopModel, actuation: Actuation, output: str | Path
) -> Path:
    """Write the plot (PNG, PDF or SVG by the file's suffix; whole or not at all).

    Its panels: the position cloud's three projections and the rotation-angle histogram.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise LKMError(
            "the workspace plot needs matplotlib: pip install lkm-pin[workspace]"
        ) from exc
    positions = result.positions
    figure, axes = plt.subplots(2, 2, figsize=(10, 9))
    home = compute_end_effector_placement(loop, actuation).translation
    for ax, (i, j) in zip(axes.flat[:3], [(0, 1), (0, 2), (1, 2)], strict=True):
        ax.scatter(positions[:, i], positions[:, j], s=3, alpha=0.5, color="tab:blue")
        ax.scatter([home[i]], [home[j]], marker="x", color="tab:red", label="home")
        ax.set_xlabel("xyz"[i] + " [units]")
        ax.set_ylabel("xyz"[j] + " [units]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"end-effector positions, {'xyz'[i]}{'xyz'[j]} projection")
        ax.legend(loc="best")
    angles = np.degrees(rotation_angles(result, loop, actuation))
    axes.flat[3].hist(angles, bins=40, color="tab:blue")
    axes.flat[3].set_xlabel("rotation from home [deg]")
    axes.flat[3].set_ylabel("samples")
    axes.flat[3].set_title("end-effector rotation")
    s = result.summary
    figure.suptitle(
        f"{loop.knot.name or 'lattice knot'}: {s.kept} of {s.samples} samples kept "
        f"(active range +-{float(s.active_range.max()):g} rad, stick radius "
        f"{s.link_radius:g}); hull volume {s.hull_volume:.4g}"
    )
    figure.tight_layout()
    target = Path(output)
    try:
        with atomic_path(target, "output") as partial:
            figure.savefig(partial, dpi=110, format=target.suffix.lstrip(".").lower() or "png")
    finally:
        plt.close(figure)
    return target
