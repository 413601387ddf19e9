"""Which joints to drive: every admissible active set of a knot, evaluated and ranked.

A candidate is a set of n - 6 active joints; it is admissible when its J_p
(the six passive columns of the loop Jacobian) is invertible at home. For
each admissible set, :func:`evaluate` gives one :class:`ActuationRow`:

* ``condition``: sigma_max / sigma_min of the length-normalised J_p at home,
  as :func:`~lkm_pin.analysis.singularity.compute_singularity` defines it:
  how strongly active rates are amplified into passive rates, and how near
  the actuation is to losing control of the loop.
* ``dexterity``: sigma_max / sigma_min of the map from active rates to the
  end-effector twist at home, with the twist's linear part taken at the
  end-effector's origin (w; v_E) and divided by the longest stick L, over the
  twists the map can produce: its ``twist_rank`` nonzero singular values.
  At home the end-effector of the trefoil can move in only 4 of the 6
  directions, whatever joints drive it (the image of the map is the
  end-effector's instantaneous motion space, which is the same for every
  admissible set), so the condition over all six is infinite for every set
  and tells them apart by nothing; the condition on that space does.
  v_E is used instead of v_O (the linear part at the fixed frame's origin)
  because v_O, and so its condition, changes with where that origin is; v_E
  does not. 1 is isotropic.
* ``kept``, ``hull_volume``, ``max_rotation`` and the rejections by reason:
  the figures of :func:`lkm_pin.analysis.workspace.sample` for this set, with
  interference checked, the same seed for every set (so every set is driven
  by the same draw of active angles: common random numbers).

The score, higher is better::

    score = (hull_volume / L**3) / (condition * dexterity)

the workspace reached, in units of L**3, per unit of the two amplifications;
0 when fewer than four samples are kept (no hull). Rows are sorted by score,
ties by the active set's labels. ``pareto`` marks the sets no other set beats
on all three of hull volume (larger), dexterity and condition (smaller), for
whoever weighs them differently from the score.

Every row is a function of (loop, set, samples, active_range, seed) alone,
computed the same way wherever it runs, so a ranking is the same whatever
the executor and in whatever order the sets finish.

With an ``output`` file, each finished set's row is appended to it as it
finishes (one write of the whole line, then fsync), after a header written
whole; when the sweep ends, finished, interrupted or stopped by a failed
task, the file is rewritten whole, ranked (a temporary file renamed over
it). So the file is a valid ranking at every moment, and a rerun with the
same arguments and output takes its rows and evaluates only the rest. The
arguments a row depends on, the releases of lkm-pin and Pinocchio among
them, are in the file's second line; a file of other arguments is refused
and left as it is.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import itertools
import json
import math
import os
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, Future, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .. import __version__
from ..errors import InputError, Interrupted, LKMError, StopReason, SweepError
from ..files import atomic_path, check_suffix, check_writable, write_text
from ..inputs import LOOP_CONSTRAINTS, as_real_array, check_count, format_joint_set, parse_active
from ..model import Actuation, LoopModel
from .kinematics import compute_end_effector_placement
from .singularity import compute_singularity
from .velocity import (
    MAX_ACTIVE_SET_CANDIDATES,
    _rank,
    _regular,
    admissible_sets_of_jacobian,
    compute_end_effector_twists,
    compute_loop_jacobian,
    count_nonzero_singular_values,
    normalise_lengths,
)
from .workspace import REASONS, worker_loop
from .workspace import sample as sample_workspace

#: Largest number of candidate sets, C(n, n - 6), a sweep takes without ``sets`` or
#: ``draw``: the figure-eight's C(14, 6) = 3003. Larger knots need one of them.
MAX_CANDIDATES = 3003
#: The releases a row's figures depend on: a worker must run the same, and a file made
#: with others is not resumed.
VERSIONS = {"lkm-pin": __version__, "pinocchio": str(pin.__version__)}
#: Version of the CSV layout; a file of another layout is not resumed.
FORMAT = 1
#: First line of a ranking file.
MAGIC = "# lkm actuation ranking"
#: The score, in words (the docstring's formula).
SCORE = "(hull_volume / L^3) / (condition * dexterity)"
#: The CSV's columns, in order.
COLUMNS = (
    "rank",
    "active",
    "score",
    "pareto",
    "condition",
    "dexterity",
    "twist_rank",
    "samples",
    "kept",
    "hull_volume",
    "max_rotation",
    *(f"rejected_{reason.name.lower()}" for reason in REASONS),
)


@dataclass(frozen=True)
class ActuationRow:
    """The figures of one active set (see the module docstring).

    Attributes:
        active: The active set's labels, e.g. "ABCJKL".
        condition: sigma_max / sigma_min of the normalised J_p at home.
        dexterity: sigma_max / sigma_r of the normalised active-rates-to-twist map at home.
        twist_rank: r, the rank of that map (the end-effector's instantaneous
            degrees of freedom at home; 4 for the trefoil).
        samples: Active inputs drawn.
        kept: Samples reached (one branch, interference-free, within limits).
        hull_volume: Convex hull volume of the kept end-effector positions [length^3].
        max_rotation: Largest end-effector rotation from home among the kept [rad].
        rejected: Rejected samples per :class:`~lkm_pin.errors.StopReason`.
        score: The score (module docstring); higher is better.
        rank: 1-based position in the ranking (0 before ranking).
        pareto: Whether no other row is at least as good on all three of hull
            volume, dexterity and condition and better on one (False before ranking).
    """

    active: str
    condition: float
    dexterity: float
    twist_rank: int
    samples: int
    kept: int
    hull_volume: float
    max_rotation: float
    rejected: dict[StopReason, int] = field(repr=False)
    score: float
    rank: int = 0
    pareto: bool = False

    def as_dict(self) -> dict[str, object]:
        """The row as the CSV's columns (a flat dict, rejections one column per reason)."""
        values: dict[str, object] = {
            "rank": self.rank,
            "active": self.active,
            "score": self.score,
            "pareto": self.pareto,
            "condition": self.condition,
            "dexterity": self.dexterity,
            "twist_rank": self.twist_rank,
            "samples": self.samples,
            "kept": self.kept,
            "hull_volume": self.hull_volume,
            "max_rotation": self.max_rotation,
        }
        for reason in REASONS:
            values[f"rejected_{reason.name.lower()}"] = self.rejected[reason]
        return values


@dataclass(frozen=True)
class Ranking:
    """Evaluated active sets, best first.

    Attributes:
        rows: One row per evaluated set, sorted by score (ties by label).
        knot: The knot's name.
        candidates: C(n, n - 6), every set of n - 6 joints.
        selected: The sets asked for (admissible ones; the drawn or given ones
            when ``sets`` or ``draw`` narrowed the sweep).
        resumed: Rows taken from the output file instead of evaluated.
        elapsed: Wall time of this call [s].
    """

    rows: tuple[ActuationRow, ...]
    knot: str
    candidates: int
    selected: int
    resumed: int = 0
    elapsed: float = 0.0

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def complete(self) -> bool:
        """Whether every selected set has its row."""
        return len(self.rows) == self.selected

    def row(self, active: str) -> ActuationRow:
        """The row of an active set, by its labels (in any order)."""
        if not isinstance(active, str):
            raise InputError("active", active, "an active set as labels, e.g. ABCJKL")
        wanted = _label_key(active)
        for row in self.rows:
            if _label_key(row.active) == wanted:
                return row
        raise InputError(
            "active",
            active,
            "an active set of this ranking, e.g. " + self.rows[0].active
            if self.rows
            else "a set of a non-empty ranking",
        )

    def to_csv(self) -> str:
        """The rows as CSV, without the file's comment lines."""
        return ",".join(COLUMNS) + "\n" + "".join(_line(row, True) for row in self.rows)

    def __str__(self) -> str:
        return table(self.rows[:10])


def table(rows: Sequence[ActuationRow]) -> str:
    """A fixed-width text table of rows."""
    lines = [
        f"{'rank':>5}  {'active':<14}{'score':>10}{'condition':>11}{'dexterity':>11}"
        f"{'kept':>7}{'hull volume':>13}{'max rot':>9}  pareto"
    ]
    for r in rows:
        lines.append(
            f"{r.rank:>5}  {r.active:<14}{r.score:>10.4g}{r.condition:>11.4g}{r.dexterity:>11.4g}"
            f"{r.kept:>7}{r.hull_volume:>13.5g}{r.max_rotation:>9.3f}  {'yes' if r.pareto else ''}"
        )
    return "\n".join(lines)


def _label_key(active: str) -> tuple[str, ...]:
    items = active.split() if " " in active.strip() else list(active.strip())
    return tuple(sorted(items))


def _cell(value: object) -> object:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return repr(value)  # round-trips exactly: a resumed row equals the computed one
    return value


# ---------------------------------------------------------------------- one set


def score_of(hull_volume: float, condition: float, dexterity: float, length: float) -> float:
    """The score of the module docstring (0 for no hull or an infinite amplification)."""
    if not (hull_volume > 0 and math.isfinite(condition) and math.isfinite(dexterity)):
        return 0.0
    return hull_volume / length**3 / (condition * dexterity)


def twist_map(loop: LoopModel, actuation: Actuation) -> NDArray[np.float64]:
    """6 x (n - 6) map from active rates to the end-effector twist (w; v_E) at home.

    v_E is the velocity of the end-effector's origin (the module docstring says
    why); the linear rows are not normalised here.
    """
    count = len(actuation.active)
    home = np.zeros((count, loop.n))
    twists = compute_end_effector_twists(loop, actuation, np.eye(count), home)  # (count, 6)
    w, v_origin = twists[:, :3], twists[:, 3:]
    point = compute_end_effector_placement(loop, actuation).translation
    v_point = v_origin + np.cross(w, point)  # v_E = v_O + w x (E - O)
    return np.vstack([w.T, v_point.T])


def condition_on_image(matrix: NDArray[np.float64]) -> tuple[float, int]:
    """(sigma_max / sigma_r, r): the condition over the r nonzero singular values, and r.

    Nonzero: above SINGULAR_TOLERANCE x sigma_max, the package's rank rule.
    """
    sigma = np.linalg.svd(matrix, compute_uv=False)
    if sigma[0] == 0.0:
        return math.inf, 0
    rank = int(count_nonzero_singular_values(sigma))
    return float(sigma[0] / sigma[rank - 1]), rank


def evaluate(
    loop: LoopModel, active: Sequence[int], samples: int, half: float, seed: int
) -> ActuationRow:
    """The row of one active set (unranked): condition, dexterity, workspace figures."""
    actuation = Actuation(loop.labels, tuple(active))
    condition = compute_singularity(loop, actuation).condition
    dexterity, twist_rank = condition_on_image(
        normalise_lengths(twist_map(loop, actuation), loop.scale)
    )
    summary = sample_workspace(
        loop, actuation, samples, half, seed=seed, check_interference=True, progress=False
    ).summary
    return ActuationRow(
        active=actuation.name,
        condition=condition,
        dexterity=dexterity,
        twist_rank=twist_rank,
        samples=summary.samples,
        kept=summary.kept,
        hull_volume=summary.hull_volume,
        max_rotation=summary.max_rotation,
        rejected=dict(summary.rejected),
        score=score_of(summary.hull_volume, condition, dexterity, loop.scale),
    )


def _evaluate_remote(
    urdf: str, active: tuple[int, ...], samples: int, half: float, seed: int
) -> tuple[ActuationRow, dict[str, str]]:
    """In a worker: :func:`evaluate` on a loop model of its own, built from text; its versions."""
    return evaluate(worker_loop(urdf)[0], active, samples, half, seed), dict(VERSIONS)


# ---------------------------------------------------------------------- the sets


def candidate_count(loop: LoopModel) -> int:
    """C(n, 6): every set of n - 6 active joints."""
    return math.comb(loop.n, LOOP_CONSTRAINTS)


def _admissible(loop: LoopModel, sets: Sequence[tuple[int, ...]]) -> NDArray[np.bool_]:
    """Which active sets have an invertible J_p at home."""
    if not sets:
        return np.zeros(0, dtype=bool)
    scaled = normalise_lengths(_home_jacobian(loop), loop.scale)
    passive = np.array([[i for i in range(loop.n) if i not in s] for s in sets])
    return _regular(scaled[:, passive].transpose(1, 0, 2))


def select_sets(
    loop: LoopModel,
    sets: Iterable[str | Sequence[int | str]] | None = None,
    draw: int | None = None,
    seed: int = 0,
    max_candidates: int = MAX_CANDIDATES,
) -> list[tuple[int, ...]]:
    """The active sets to evaluate, as sorted loop indices, in lexicographic order.

    * ``sets``: these, each of which must be admissible;
    * ``draw``: that many distinct candidates drawn uniformly (seeded), of
      which the admissible ones;
    * neither: every admissible candidate, if there are at most
      ``max_candidates`` candidates.

    Raises:
        InputError: For both at once, a bad count, more than ``max_candidates``
            candidates (or drawn) without ``sets``, an inadmissible given set, or
            a knot with no admissible set at home.
        ActiveSetError: For a set that is not n - 6 distinct joints.
    """
    n, count = loop.n, candidate_count(loop)
    knot = f"the knot {loop.knot.name or '(unnamed)'} ({n} joints)"
    if sets is not None and draw is not None:
        raise InputError("draw", draw, "None when sets are given (one way to narrow the sweep)")
    if sets is not None:
        if isinstance(sets, str):
            sets = [sets]
        chosen = sorted({parse_active(loop.labels, s) for s in sets})  # type: ignore[arg-type]
        if not chosen:
            raise InputError("sets", sets, "at least one active set, e.g. ABCJKL")
        regular = _admissible(loop, chosen)
        for s, ok in zip(chosen, regular, strict=True):
            if not ok:
                name = format_joint_set(loop.labels, s)
                raise InputError(
                    "sets",
                    name,
                    "active sets whose J_p is invertible at home (this one's is singular there)",
                )
        return chosen
    if draw is not None:
        draw = check_count("draw", draw, 1, "a positive number of candidate sets to draw")
        if draw > max_candidates:
            raise InputError(
                "draw", draw, f"at most {max_candidates} candidate sets (the bound of a sweep)"
            )
    rank = _rank(normalise_lengths(_home_jacobian(loop), loop.scale))
    if rank < LOOP_CONSTRAINTS:
        raise InputError(
            "robot",
            knot,
            f"a knot with an admissible active set at home (its loop Jacobian has rank {rank} "
            "< 6 there, so no J_p is invertible)",
        )
    if draw is not None:
        picked, regular = _drawn(loop, min(draw, count), seed)
        found = [s for s, ok in zip(picked, regular, strict=True) if ok]
        if not found:
            raise InputError(
                "draw", draw, f"more candidates: none of the {draw} drawn is admissible"
            )
        return found
    if count > max_candidates:
        raise InputError(
            "robot",
            knot,
            f"a knot with at most {max_candidates} candidate active sets (it has C({n}, 6) = "
            f"{count}); narrow the sweep with sets= or draw= (--sets, --draw)",
        )
    names = admissible_sets_of_jacobian(loop, _home_jacobian(loop))  # lexicographic order
    return [parse_active(loop.labels, name) for name in names]


def _home_jacobian(loop: LoopModel) -> NDArray[np.float64]:
    """The loop Jacobian at home (it does not depend on the actuation)."""
    default = Actuation(loop.labels, tuple(range(loop.n - LOOP_CONSTRAINTS)))
    return compute_loop_jacobian(loop, default, None)


def _drawn(
    loop: LoopModel, draw: int, seed: int
) -> tuple[list[tuple[int, ...]], NDArray[np.bool_]]:
    """``draw`` distinct candidates drawn uniformly with the seed (sorted); which are admissible."""
    n, count = loop.n, candidate_count(loop)
    rng = np.random.default_rng(seed)
    if count <= MAX_ACTIVE_SET_CANDIDATES:  # pick by index among all
        every = list(itertools.combinations(range(n), n - LOOP_CONSTRAINTS))
        picked = sorted(every[i] for i in rng.choice(count, size=draw, replace=False))
    else:
        found: set[tuple[int, ...]] = set()
        while len(found) < draw:
            rows = np.sort(
                rng.random((2 * draw, n)).argsort(axis=1)[:, : n - LOOP_CONSTRAINTS], axis=1
            )
            for row in rows:
                found.add(tuple(int(i) for i in row))
                if len(found) == draw:
                    break
        picked = sorted(found)
    return picked, _admissible(loop, picked)


# ---------------------------------------------------------------------- the sweep


def _ranked(rows: Iterable[ActuationRow]) -> tuple[ActuationRow, ...]:
    """Rows sorted by score (ties by label), with their ranks and Pareto marks."""
    ordered = sorted(rows, key=lambda r: (-r.score, r.active))
    # larger is better in every column: hull volume, -dexterity, -condition
    figures = np.array([[r.hull_volume, -r.dexterity, -r.condition] for r in ordered]).reshape(
        len(ordered), 3
    )
    at_least = (figures[:, None, :] >= figures[None, :, :]).all(axis=2)  # [j, i]: j >= i
    better = (figures[:, None, :] > figures[None, :, :]).any(axis=2)
    beaten: NDArray[np.bool_] = np.asarray((at_least & better).any(axis=0))
    return tuple(replace(r, rank=i + 1, pareto=not bool(beaten[i])) for i, r in enumerate(ordered))


def arguments_key(loop: LoopModel, samples: int, half: float, seed: int) -> dict[str, object]:
    """What a row depends on: a ranking file is resumed only with the same key."""
    canonical = loop.to_urdf(tuple(range(loop.n - LOOP_CONSTRAINTS)))
    return {
        "format": FORMAT,
        "knot": loop.knot.name or "lattice knot",
        "model": "sha256:" + hashlib.sha256(canonical.encode()).hexdigest()[:16],
        "samples": samples,
        "active_range": float(half),
        "seed": seed,
        "interference": True,
        "score": SCORE,
        "versions": dict(VERSIONS),
    }


def _header(key: dict[str, object], status: str) -> str:
    return (
        f"{MAGIC} (lkm-pin {__version__})\n"
        f"# arguments: {json.dumps(key, sort_keys=True)}\n"
        f"# sets: {status}\n" + ",".join(COLUMNS) + "\n"
    )


def _line(row: ActuationRow, ranked: bool) -> str:
    values = row.as_dict()
    if not ranked:
        values["rank"], values["pareto"] = "", ""
    out = io.StringIO()
    csv.DictWriter(out, fieldnames=COLUMNS, lineterminator="\n").writerow(
        {k: _cell(v) for k, v in values.items()}
    )
    return out.getvalue()


class _Journal:
    """The output file while a sweep runs: rows appended as they finish, ranked at the end.

    Opening rewrites the file whole (a temporary file renamed over it) with
    the rows it already holds; each finished row is then appended with one
    ``write`` of its whole line and an fsync, so the file is a valid ranking
    file at every moment, its rows in the order they finished. A line cut by
    a crash has no line end, and :func:`read_rows` drops it. :meth:`finish`
    rewrites the file whole, ranked.
    """

    def __init__(self, target: Path, key: dict[str, object], rows: Sequence[ActuationRow]) -> None:
        self.target, self.key = target, key
        status = "in progress, rows in the order they finished (a rerun continues)"
        write_text(target, _header(key, status) + "".join(_line(r, False) for r in rows), "output")
        try:
            self.fd: int | None = os.open(target, os.O_WRONLY | os.O_APPEND)
        except OSError as exc:
            raise InputError("output", str(target), f"a writable file ({exc.strerror})") from None

    def append(self, row: ActuationRow) -> None:
        data = _line(row, False).encode()
        assert self.fd is not None
        try:
            written = os.write(self.fd, data)
            os.fsync(self.fd)
        except OSError as exc:
            raise InputError(
                "output", str(self.target), f"a writable file ({exc.strerror})"
            ) from None
        if written != len(data):
            raise InputError("output", str(self.target), "a file with room for the ranking")

    def close(self) -> None:
        """Close the file (the rows appended stay: a valid ranking file, in finishing order)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def finish(self, ranking: Ranking) -> None:
        """Rewrite the file whole and ranked; if that fails, keep it as it is, with a warning.

        The rows appended are already in the file, which is a valid ranking file
        as it stands: failing to rank it (a directory that became read-only, a
        full disk) must not turn a finished sweep into an error.
        """
        self.close()
        status = f"{len(ranking.rows)} of {ranking.selected} evaluated, ranked" + (
            "" if ranking.complete else " (a rerun with the same arguments continues)"
        )
        body = "".join(_line(r, True) for r in ranking.rows)
        try:
            write_text(self.target, _header(self.key, status) + body, "output")
        except InputError as exc:
            warnings.warn(
                f"{self.target} keeps its rows in the order they finished, not ranked: {exc}",
                stacklevel=3,
            )


def read_rows(path: Path, key: dict[str, object], option: str = "output") -> list[ActuationRow]:
    """The rows of a ranking file made with the same key ([] if there is no file).

    Raises:
        InputError: If the file is not a ranking, or one of other arguments.
    """
    if not path.exists():
        return []
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(
            option, str(path), f"a readable ranking file or a new file ({exc})"
        ) from None
    lines = text.splitlines()
    if not lines or not lines[0].startswith(MAGIC):
        raise InputError(
            option,
            str(path),
            "a new file or an lkm actuation ranking (this file is neither; it is left as it is)",
        )
    try:
        stored = json.loads(lines[1].removeprefix("# arguments: "))
    except (IndexError, json.JSONDecodeError):
        raise InputError(option, str(path), "a ranking file with its arguments line") from None
    if stored != key:
        differ = sorted(k for k in set(stored) | set(key) if stored.get(k) != key.get(k))
        held = ", ".join(f"{k}={stored.get(k)!r}" for k in differ)
        raise InputError(
            option,
            str(path),
            f"a ranking made with the same arguments, or a new file (it holds {held})",
        )
    if not text.endswith("\n"):
        lines = lines[:-1]  # a row cut short by a crash: not a row
    body = [line for line in lines if not line.startswith("#")]
    rows = []
    try:
        for record in csv.DictReader(body):
            rows.append(
                ActuationRow(
                    active=record["active"],
                    condition=float(record["condition"]),
                    dexterity=float(record["dexterity"]),
                    twist_rank=int(record["twist_rank"]),
                    samples=int(record["samples"]),
                    kept=int(record["kept"]),
                    hull_volume=float(record["hull_volume"]),
                    max_rotation=float(record["max_rotation"]),
                    rejected={
                        reason: int(record[f"rejected_{reason.name.lower()}"]) for reason in REASONS
                    },
                    score=float(record["score"]),
                )
            )
    except (KeyError, TypeError, ValueError):
        raise InputError(
            option, str(path), "a ranking file whose rows are whole (this one was edited)"
        ) from None
    return rows


def sweep(
    loop: LoopModel,
    sets: list[tuple[int, ...]],
    samples: int,
    half: float,
    seed: int,
    executor: Executor | None = None,
    output: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Ranking:
    """Evaluate ``sets`` (see :func:`rank`); the arguments are already checked."""
    start = time.perf_counter()
    key = arguments_key(loop, samples, half, seed)
    target = None if output is None else check_writable(output, "output")
    wanted = {format_joint_set(loop.labels, s): s for s in sets}
    done: dict[str, ActuationRow] = {}
    if target is not None:
        stored = read_rows(target, key)
        outside = sorted(row.active for row in stored if row.active not in wanted)
        if outside:
            listed = ", ".join(outside[:3]) + (
                f" and {len(outside) - 3} more" if len(outside) > 3 else ""
            )
            raise InputError(
                "output",
                str(target),
                f"a ranking of this selection of sets, or a new file (it also holds {listed})",
            )
        done = {row.active: row for row in stored}
    resumed = len(done)
    total = len(wanted)

    def result() -> Ranking:
        return Ranking(
            _ranked(done.values()),
            loop.knot.name or "lattice knot",
            candidate_count(loop),
            total,
            resumed,
            time.perf_counter() - start,
        )

    journal = None if target is None else _Journal(target, key, list(done.values()))
    try:
        return _run(
            loop, wanted, done, samples, half, seed, executor, journal, progress, result, target
        )
    finally:
        if journal is not None:
            journal.close()


def _run(
    loop: LoopModel,
    wanted: dict[str, tuple[int, ...]],
    done: dict[str, ActuationRow],
    samples: int,
    half: float,
    seed: int,
    executor: Executor | None,
    journal: _Journal | None,
    progress: Callable[[int, int], None] | None,
    result: Callable[[], Ranking],
    target: Path | None,
) -> Ranking:
    """The sweep's loop: evaluate the sets not done, record each row as it comes."""
    total = len(wanted)

    def record(row: ActuationRow) -> None:
        if journal is not None:
            journal.append(row)  # first: a row counted done is in the file
        done[row.active] = row
        if progress:
            progress(len(done), total)

    def keep_finished() -> None:
        """Record the rows of tasks that finished but were not taken yet."""
        for future, label in futures.items():
            if label not in done and future.done() and not future.cancelled():
                with contextlib.suppress(Exception):
                    record(_checked(*future.result(timeout=0)))

    if progress:
        progress(len(done), total)
    pending = [(label, s) for label, s in wanted.items() if label not in done]
    futures: dict[Future[tuple[ActuationRow, dict[str, str]]], str] = {}
    failure: tuple[str, BaseException] | None = None
    try:
        if executor is None:
            for label, s in pending:
                try:
                    row = evaluate(loop, s, samples, half, seed)
                except Exception as exc:  # kept as a failure of this set, the rows done kept
                    failure = (label, exc)
                    break
                record(row)
        else:
            urdf = loop.to_urdf(pending[0][1]) if pending else ""
            for label, s in pending:  # one at a time: an interrupt cancels what was submitted
                futures[executor.submit(_evaluate_remote, urdf, s, samples, half, seed)] = label
            for future in as_completed(futures):
                try:
                    row = _checked(*future.result())
                except Exception as exc:  # a worker died, a cluster went away, a task failed
                    failure = (futures[future], exc)
                    break
                record(row)
            if failure is not None:
                for future in futures:
                    future.cancel()
                keep_finished()
    except KeyboardInterrupt:
        for future in futures:
            future.cancel()
        keep_finished()
        _end_line(progress)
        partial = result()
        if journal is not None:
            journal.finish(partial)
        raise Interrupted("sets", len(done), total, partial) from None
    except BaseException:
        for future in futures:
            future.cancel()
        _end_line(progress)
        raise
    if failure is not None:
        _end_line(progress)
    ranking = result()
    if journal is not None:
        journal.finish(ranking)
    if failure is not None:
        label, cause = failure
        words = " ".join(str(cause).split()) or "no message"
        kind = "" if isinstance(cause, LKMError) else f"{type(cause).__name__}: "
        where = f"; they are in {target} (run again to continue)" if target else ""
        raise SweepError(
            f"the sweep stopped after {len(done)} of {total} sets: set {label} failed: "
            f"{kind}{words}{where}",
            ranking,
        ) from cause
    return ranking


def _checked(row: ActuationRow, versions: dict[str, str]) -> ActuationRow:
    """A worker's row, if the worker runs the releases this process does."""
    if versions != VERSIONS:
        raise LKMError(
            f"a worker runs {versions}, this process {VERSIONS}: install the same releases"
        )
    return row


def _end_line(progress: object) -> None:
    """End a progress bar's line, so that what follows starts on a line of its own."""
    close = getattr(progress, "close", None)
    if callable(close):
        close()


def check_range(active_range: object) -> float:
    """One half-width of the active box for every set, in (0, pi] [rad].

    One value, not one per joint: the sets drive different joints, and each is
    sampled within the same box so that they are compared on the same draw.
    """
    value = as_real_array(active_range)
    if value.shape != () or not (0 < float(value) <= math.pi):
        raise InputError(
            "active_range",
            active_range,
            "one half-width in (0, pi] [rad] for every active joint of every set",
        )
    return float(value)


def plot(ranking: Ranking, output: str | Path, mark: str | None = None, best: int = 5) -> Path:
    """Hull volume against dexterity for every row (PNG, PDF or SVG; whole or not at all).

    The row ``mark`` (e.g. the paper's "ABCJKL") is marked, the ``best`` first
    labelled, the Pareto rows outlined; colour is the condition of J_p.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.colors import LogNorm
        from matplotlib.ticker import FormatStrFormatter, FuncFormatter
    except ImportError as exc:
        raise LKMError("the ranking plot needs matplotlib: pip install lkm-pin[workspace]") from exc
    rows = [r for r in ranking.rows if math.isfinite(r.dexterity)]
    if not rows:
        raise LKMError("nothing to plot: no row has a finite dexterity")
    x = np.array([r.dexterity for r in rows])
    y = np.array([r.hull_volume for r in rows])
    c = np.array([r.condition for r in rows])
    figure, ax = plt.subplots(figsize=(9, 7))
    points = ax.scatter(
        x,
        y,
        c=c,
        s=14,
        cmap="viridis_r",
        norm=LogNorm(vmin=c.min(), vmax=max(c.max(), c.min() * 1.01)),
    )
    bar = figure.colorbar(points, ax=ax, label="condition of J_p at home (1 best)")
    bar.ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
    bar.ax.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
    front = [r for r in rows if r.pareto]
    if front:
        ax.scatter(
            [r.dexterity for r in front],
            [r.hull_volume for r in front],
            s=60,
            facecolors="none",
            edgecolors="black",
            linewidths=0.8,
            label="Pareto: no other set as good on all three and better on one",
        )
    # each label off its point, towards the middle of the axes, moved up or down until it
    # clears the labels placed before it (display coordinates), with a line to its point
    ax.set_xscale("log")
    ax.get_xlim(), ax.get_ylim()  # settle the limits, so that transData is final
    to_display = ax.transData.transform
    placed: list[tuple[float, float]] = []
    for r in rows[:best]:
        px, py = to_display((r.dexterity, r.hull_volume))
        (x0, y0), (x1, y1) = to_display((x.min(), y.min())), to_display((x.max(), y.max()))
        dx = 30.0 if (px - x0) < 0.6 * (x1 - x0) else -120.0
        dy = -30.0 if (py - y0) > 0.6 * (y1 - y0) else 26.0
        while any(abs(px + dx - qx) < 115 and abs(py + dy - qy) < 20 for qx, qy in placed):
            dy += 22.0 if dy > 0 else -22.0
        placed.append((px + dx, py + dy))
        ax.annotate(
            f"{r.rank}. {r.active}",
            (r.dexterity, r.hull_volume),
            xytext=(dx / figure.dpi * 72, dy / figure.dpi * 72),
            textcoords="offset points",
            fontsize=9,
            fontweight="bold",
            arrowprops={"arrowstyle": "-", "color": "black", "linewidth": 0.7},
            bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "alpha": 0.85},
        )
    if mark is not None:
        with contextlib.suppress(InputError):
            m = ranking.row(mark)
            ax.scatter(
                [m.dexterity],
                [m.hull_volume],
                marker="*",
                s=260,
                color="tab:red",
                edgecolors="black",
                zorder=5,
                label=f"{m.active} (rank {m.rank} of {len(ranking)})",
            )
    ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
    ax.xaxis.set_minor_formatter(
        FormatStrFormatter("%g")
        if x.max() / x.min() < 30
        else FuncFormatter(lambda v, _: f"{v:g}" if f"{v:.0e}"[0] in "25" else "")
    )
    ax.set_xlabel(
        "dexterity: condition number of active rates -> end-effector twist at home "
        "(1 isotropic, larger worse)"
    )
    ax.set_ylabel("convex hull volume of the end-effector positions [units^3]")
    samples = ranking.rows[0].samples if ranking.rows else 0
    ax.set_title(
        f"{ranking.knot}: {len(ranking)} active sets, {samples} samples each, "
        "interference checked\n"
        f"score = {SCORE}; best five labelled"
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2, frameon=False)
    figure.tight_layout()
    target = check_suffix(output, (".png", ".pdf", ".svg"), "plot")
    try:
        with atomic_path(target, "plot") as partial:
            figure.savefig(partial, dpi=110, format=target.suffix.lstrip(".").lower())
    finally:
        plt.close(figure)
    return target


__all__ = [
    "COLUMNS",
    "MAX_CANDIDATES",
    "SCORE",
    "ActuationRow",
    "Ranking",
    "candidate_count",
    "check_range",
    "evaluate",
    "plot",
    "select_sets",
    "sweep",
    "table",
]
