"""Which joints to drive: every admissible actuation of a knot, ranked.

:func:`rank` evaluates each admissible active set at home (the condition of
its J_p, the dexterity of its end-effector map, a workspace sample with
interference checked) and sorts them by a score; the definitions are in
:mod:`lkm_pin.analysis.actuation`. The sets go to any
``concurrent.futures.Executor``, one task each; past one machine the
documented way is Dask (``pip install -e ".[cluster]"``)::

    from dask.distributed import Client
    with Client("tcp://scheduler:8786") as client:
        ranking = lkm_pin.actuation.rank(robot, executor=client.get_executor())

>>> import lkm_pin
>>> robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
>>> ranking = lkm_pin.actuation.rank(robot, samples=8, sets=["ABCJKL", "ABHIKL"])
>>> sorted(row.active for row in ranking.rows), [row.rank for row in ranking.rows]
(['ABCJKL', 'ABHIKL'], [1, 2])
>>> ranking.rows[0].score >= ranking.rows[1].score
True
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .analysis.actuation import (
    COLUMNS,
    MAX_CANDIDATES,
    SCORE,
    ActuationRow,
    Ranking,
    check_range,
    plot,
    select_sets,
    sweep,
    table,
)
from .errors import InputError
from .files import check_suffix, check_writable
from .inputs import check_count
from .progress import ProgressBar

if TYPE_CHECKING:
    from .manipulator import KnotManipulator

#: Sweeps of at least this many sets show a progress bar (unless progress=False).
PROGRESS_SETS = 20


def rank(
    robot: KnotManipulator,
    samples: int = 2000,
    active_range: float = 0.3,
    seed: int = 0,
    executor: Executor | None = None,
    sets: Iterable[str | Sequence[int | str]] | None = None,
    *,
    draw: int | None = None,
    output: str | Path | None = None,
    progress: bool | Callable[[int, int], None] | None = None,
    max_candidates: int = MAX_CANDIDATES,
) -> Ranking:
    """Rank every admissible active set of the robot's knot at home.

    Each set's row has ``active``, ``condition`` (of the normalised J_p at
    home), ``dexterity`` (condition of the normalised map from active rates to
    the end-effector twist (w; v_E) at home), the workspace figures of
    ``robot.sample_workspace(samples, active_range, seed=seed)`` for that set
    (``kept``, ``hull_volume``, ``max_rotation``, ``rejected`` by reason, with
    interference checked), and its ``score``::

        score = (hull_volume / L**3) / (condition * dexterity)

    (L the longest stick; higher is better; 0 without a hull). Rows are
    sorted by score, ties by label; ``pareto`` marks the sets no other beats
    on hull volume, dexterity and condition together. The robot's own active
    set does not matter. The result is the same for a seed whatever the
    executor.

    Args:
        robot: The manipulator (its knot, links, limits and stick radius).
        samples: Workspace samples per set.
        active_range: Half-width of the sampled box of active angles [rad], one value
            for every joint of every set (so that they are compared on the same draw).
        seed: Seed of the workspace draw (the same for every set) and of ``draw``.
        executor: Where to evaluate the sets, one task each (default: here).
        sets: Evaluate these active sets (labels such as "ABCJKL", or joint
            lists) instead of every admissible one; each must be admissible.
        draw: Evaluate the admissible ones among this many candidates drawn
            uniformly (seeded), for knots with too many to sweep.
        output: A CSV file: each finished set's row is appended as it
            finishes, and the file rewritten whole, ranked, at the end; if it
            holds a ranking of the same arguments, its rows are taken and only
            the other sets evaluated.
        progress: True or False to force a progress bar on stderr, a callback
            progress(done, total), or None for a bar from 20 sets.
        max_candidates: Refuse a sweep of every set when C(n, 6) is larger.

    Raises:
        InputError: For a bad argument, a knot with more than ``max_candidates``
            candidates and neither ``sets`` nor ``draw``, or an ``output`` that
            holds something else (left as it is).
        Interrupted: On Ctrl-C, with the :class:`Ranking` of the sets finished
            as ``.partial`` (and in ``output``); queued tasks are cancelled.
        SweepError: If a task fails (a worker died, a cluster went away, a worker
            runs other releases), with the :class:`Ranking` of the sets finished
            as ``.partial`` (and in ``output``).
    """
    from .manipulator import KnotManipulator

    if not isinstance(robot, KnotManipulator):
        raise InputError("robot", robot, "a KnotManipulator")
    samples = check_count("samples", samples, 1, "a positive number of workspace samples")
    seed = check_count("seed", seed, 0, "a whole number >= 0")
    max_candidates = check_count("max_candidates", max_candidates, 1, "a positive number")
    if executor is not None and not isinstance(executor, Executor):
        raise InputError("executor", executor, "None or a concurrent.futures.Executor")
    if not (progress is None or isinstance(progress, (bool, np.bool_)) or callable(progress)):
        raise InputError("progress", progress, "None, True, False or a callable")
    if output is not None:
        if not isinstance(output, (str, Path)):
            raise InputError("output", output, "None or a .csv file path")
        check_suffix(output, (".csv",), "output")
        check_writable(output, "output")
    half = check_range(active_range)
    chosen = select_sets(robot.loop, sets, draw, seed, max_candidates)
    report: Callable[[int, int], None] | None
    if callable(progress):
        report = progress
    elif progress or (progress is None and len(chosen) >= PROGRESS_SETS):
        report = ProgressBar("ranking", unit="sets")
    else:
        report = None
    return sweep(robot.loop, chosen, samples, half, seed, executor, output, report)


__all__ = [
    "COLUMNS",
    "MAX_CANDIDATES",
    "SCORE",
    "ActuationRow",
    "Ranking",
    "plot",
    "rank",
    "table",
]
