"""The actuation ranking: figures from independent derivations, executors, files, interruptions.

* ``condition`` and ``dexterity`` of a row are compared with the same figures
  computed from the paper's screws (Eq. 4, 5, 7): J_p's columns, and the
  end-effector twist as the sum of rate times screw over A..F (Eq. 15), moved
  to the end-effector's origin by hand.
* The workspace figures of a row are those of ``sample_workspace`` for that set.
* The ranking's order and Pareto marks are recomputed from the rows' figures.
* Rows are identical serially, with a process pool and with a Dask LocalCluster.
* An interrupted or broken sweep leaves a whole file of the rows done; the
  rerun ends with the file an uninterrupted run writes.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import re
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from test_interrupts import _wait_for

import lkm_pin
from lkm_pin.analysis.actuation import MAX_CANDIDATES, read_rows, select_sets
from lkm_pin.errors import InputError, Interrupted, LKMError
from lkm_pin.knots import catalog
from reference import EXACT, paper_jacobian

DIMS = (150.0, 100.0, 50.0)
#: A few admissible sets of the trefoil, the paper's among them (each is checked admissible).
SETS = ["ABCJKL", "ABCDEG", "ABHIKL", "BDFHJL", "ACEGIK", "DEFJKL"]
SAMPLES = 24


@pytest.fixture(scope="module")
def robot() -> lkm_pin.KnotManipulator:
    return lkm_pin.KnotManipulator(lkm_pin.trefoil(*DIMS))


@pytest.fixture(scope="module")
def admissible(robot) -> list[str]:
    return robot.admissible_active_sets()


@pytest.fixture(scope="module")
def sets(admissible) -> list[str]:
    chosen = [s for s in SETS if s in admissible]
    assert len(chosen) >= 4, chosen
    return chosen


@pytest.fixture(scope="module")
def serial(robot, sets) -> lkm_pin.actuation.Ranking:
    return lkm_pin.actuation.rank(robot, samples=SAMPLES, sets=sets, progress=False)


def _reference_figures(
    knot: lkm_pin.LatticeKnot, end_effector: int, active: str
) -> tuple[float, float, int]:
    """(condition, dexterity, twist rank) at home from screws built from the vertices, by hand.

    Joint i's screw is (s_i; p_i x s_i) with p_i its vertex and s_i its home
    axis; link e moves relative to link 0 through joints 0..e-1 (Eq. 15), and
    the twist is moved to link e's origin, the vertex of joint e.
    """
    n = knot.n
    J = np.vstack([knot.home_axes.T, np.cross(knot.vertices, knot.home_axes).T])
    L = knot.scale
    act = sorted(knot.labels.index(x) for x in (active.split() if " " in active else active))
    pas = [i for i in range(n) if i not in act]
    scaled = J.copy()
    scaled[3:] /= L
    sigma = np.linalg.svd(scaled[:, pas], compute_uv=False)
    condition = sigma[0] / sigma[-1]
    twists = []
    for k in act:  # unit rate of one active joint
        rates = np.zeros(n)
        rates[k] = 1.0
        rates[pas] = -np.linalg.solve(J[:, pas], J[:, k])
        twist = J[:, :end_effector] @ rates[:end_effector]
        w, v_origin = twist[:3], twist[3:]
        v_point = v_origin + np.cross(w, knot.vertices[end_effector])
        twists.append(np.concatenate([w, v_point / L]))
    s = np.linalg.svd(np.array(twists).T, compute_uv=False)
    rank = int(np.sum(s > 1e-9 * s[0]))
    return condition, s[0] / s[rank - 1], rank


def _paper_figures(active: str) -> tuple[float, float, int]:
    return _reference_figures(lkm_pin.trefoil(*DIMS), 6, active)


def test_condition_and_dexterity_match_the_paper_screws(serial, sets):
    """The paper's Eq. 4-5 screws are the vertices' (tests/test_velocity.py); here the vertices'."""
    J = paper_jacobian(*DIMS)
    knot = lkm_pin.trefoil(*DIMS)
    np.testing.assert_allclose(
        np.vstack([knot.home_axes.T, np.cross(knot.vertices, knot.home_axes).T]), J, atol=1e-12
    )
    for active in sets:
        row = serial.row(active)
        condition, dexterity, rank = _paper_figures(active)
        assert row.condition == pytest.approx(condition, rel=EXACT)
        assert row.dexterity == pytest.approx(dexterity, rel=EXACT)
        assert row.twist_rank == rank


def test_the_end_effector_has_four_instantaneous_freedoms_at_home(robot, admissible):
    """Whatever drives it: the motions link 6 can make through A..F and through G..L.

    dim(span A..F  intersect  span G..L) = r1 + r2 - rank J, from the screws alone.
    """
    J = paper_jacobian(*DIMS)
    r1, r2 = np.linalg.matrix_rank(J[:, :6]), np.linalg.matrix_rank(J[:, 6:])
    shared = r1 + r2 - np.linalg.matrix_rank(J)
    assert shared == 4
    rng = np.random.default_rng(3)
    for active in rng.choice(admissible, 12, replace=False):
        assert _paper_figures(str(active))[2] == shared


def test_workspace_figures_are_those_of_sample_workspace(robot, serial, sets):
    for active in sets[:2]:
        summary = (
            robot.replace(active=active).sample_workspace(SAMPLES, 0.3, seed=0, progress=False)
        ).summary
        row = serial.row(active)
        assert (row.samples, row.kept) == (summary.samples, summary.kept)
        assert row.hull_volume == pytest.approx(summary.hull_volume, rel=1e-12)
        assert row.max_rotation == pytest.approx(summary.max_rotation, rel=1e-12)
        assert row.rejected == summary.rejected
        assert sum(row.rejected.values()) == row.samples - row.kept


def test_rows_are_sorted_by_the_documented_score_and_pareto_marks_are_right(serial):
    L3 = max(DIMS) ** 3
    rows = serial.rows
    for row in rows:
        expected = row.hull_volume / L3 / (row.condition * row.dexterity) if row.kept >= 4 else 0
        assert row.score == pytest.approx(expected, rel=1e-12)
    assert [r.rank for r in rows] == list(range(1, len(rows) + 1))
    assert all(a.score >= b.score for a, b in itertools.pairwise(rows))
    for r in rows:
        beaten = any(
            o.hull_volume >= r.hull_volume
            and o.dexterity <= r.dexterity
            and o.condition <= r.condition
            and (
                o.hull_volume > r.hull_volume
                or o.dexterity < r.dexterity
                or o.condition < r.condition
            )
            for o in rows
        )
        assert r.pareto is (not beaten)


def test_rows_are_identical_serially_with_a_process_pool_and_with_dask(robot, sets, serial):
    with ProcessPoolExecutor(2) as pool:
        pooled = lkm_pin.actuation.rank(
            robot, samples=SAMPLES, sets=sets, executor=pool, progress=False
        )
    assert pooled.rows == serial.rows
    from lkm_pin.workers import dask_executor

    with dask_executor(workers=2) as executor:
        dask = lkm_pin.actuation.rank(
            robot, samples=SAMPLES, sets=list(reversed(sets)), executor=executor, progress=False
        )
    assert dask.rows == serial.rows


def _admissible_by_hand(knot: lkm_pin.LatticeKnot) -> int:
    """How many of the C(n, 6) passive sets have an invertible J_p, from the vertices' screws."""
    J = np.vstack([knot.home_axes.T, np.cross(knot.vertices, knot.home_axes).T / knot.scale])
    count = 0
    for passive in itertools.combinations(range(knot.n), 6):
        s = np.linalg.svd(J[:, passive], compute_uv=False)
        count += bool(s[-1] > 1e-9 * s[0])
    return count


def test_every_admissible_set_is_swept_and_larger_knots_need_narrowing(robot, admissible):
    chosen = select_sets(robot.loop)
    assert len(chosen) == _admissible_by_hand(robot.knot) == 748  # of C(12, 6) = 924
    figure_eight = lkm_pin.KnotManipulator(catalog.get("figure_eight"))
    assert math.comb(14, 6) == 3003 <= MAX_CANDIDATES
    assert len(select_sets(figure_eight.loop)) == _admissible_by_hand(figure_eight.knot)
    large = lkm_pin.KnotManipulator(catalog.get("trefoil_48"))
    with pytest.raises(InputError, match=r"at most 3003 candidate.*12271512.*sets= or draw="):
        lkm_pin.actuation.rank(large, samples=4)
    with pytest.raises(InputError, match=r"draw: got 3004; expected at most 3003"):
        lkm_pin.actuation.rank(large, samples=4, draw=3004)
    drawn = lkm_pin.actuation.rank(large, samples=2, draw=3, progress=False)
    assert 0 < len(drawn) <= 3 and drawn.candidates == 12271512
    again = lkm_pin.actuation.rank(large, samples=2, draw=3, progress=False)
    assert again.rows == drawn.rows  # the draw is seeded
    few = select_sets(robot.loop, draw=100, seed=5)
    assert len(set(few)) == len(few) and set(few) <= set(chosen) and len(few) > 50
    for name in ("unknot", "trefoil_grid", "torus_2_5"):  # flat at home: rank J = 3
        flat = lkm_pin.KnotManipulator(catalog.get(name))
        for options in ({}, {"draw": 5}):
            with pytest.raises(InputError, match=r"rank 3 < 6 there"):
                lkm_pin.actuation.rank(flat, samples=2, **options)


def test_the_figure_eight_ranks_its_sets_with_the_figures_of_its_screws():
    robot = lkm_pin.KnotManipulator(catalog.get("figure_eight"))
    sets = [str(s) for s in np.random.default_rng(1).choice(robot.admissible_active_sets(), 3)]
    ranking = lkm_pin.actuation.rank(robot, samples=8, sets=sets, progress=False)
    assert sorted(r.active for r in ranking.rows) == sorted(set(sets))
    for row in ranking.rows:
        condition, dexterity, rank = _reference_figures(
            robot.knot, robot.end_effector_link, row.active
        )
        assert row.condition == pytest.approx(condition, rel=EXACT)
        assert row.dexterity == pytest.approx(dexterity, rel=EXACT)
        assert row.twist_rank == rank and row.samples == 8


def _stop_after(count: int):
    def progress(done: int, total: int) -> None:
        if done >= count:
            raise KeyboardInterrupt

    return progress


def test_an_interrupted_sweep_resumes_to_the_file_of_an_uninterrupted_one(robot, sets, tmp_path):
    whole = tmp_path / "whole.csv"
    lkm_pin.actuation.rank(robot, samples=SAMPLES, sets=sets, output=whole, progress=False)
    part = tmp_path / "part.csv"
    with pytest.raises(Interrupted) as stop:
        lkm_pin.actuation.rank(
            robot, samples=SAMPLES, sets=sets, output=part, progress=_stop_after(2)
        )
    assert (stop.value.done, stop.value.total) == (2, len(sets))
    key_rows = read_rows(part, _key(robot))
    assert len(key_rows) == 2 and "2 of" in part.read_text().splitlines()[2]
    seen = []
    resumed = lkm_pin.actuation.rank(
        robot, samples=SAMPLES, sets=sets, output=part, progress=lambda d, t: seen.append(d)
    )
    assert resumed.resumed == 2 and seen[0] == 2 and seen[-1] == len(sets)
    assert part.read_text() == whole.read_text()


def _key(robot):
    from lkm_pin.analysis.actuation import arguments_key

    return arguments_key(robot.loop, SAMPLES, 0.3, 0)


def test_a_killed_pool_worker_loses_only_the_sets_in_flight(robot, sets, serial, tmp_path):
    out = tmp_path / "ranking.csv"
    pool = ProcessPoolExecutor(2)
    killed = threading.Event()

    def kill_one(done: int, total: int) -> None:
        if done >= 1 and not killed.is_set():
            killed.set()
            os.kill(next(iter(pool._processes)), signal.SIGKILL)

    try:
        with pytest.raises(LKMError, match=r"the sweep stopped after \d+ of .*run again"):
            lkm_pin.actuation.rank(
                robot, samples=SAMPLES * 4, sets=sets, executor=pool, output=out, progress=kill_one
            )
    finally:
        pool.shutdown(cancel_futures=True)
    kept = read_rows(out, _key_of(robot, SAMPLES * 4))
    assert 1 <= len(kept) < len(sets)
    finished = lkm_pin.actuation.rank(
        robot, samples=SAMPLES * 4, sets=sets, output=out, progress=False
    )
    assert finished.resumed == len(kept) and finished.complete


def _key_of(robot, samples):
    from lkm_pin.analysis.actuation import arguments_key

    return arguments_key(robot.loop, samples, 0.3, 0)


def test_a_killed_dask_worker_is_replaced_and_the_rows_are_the_same(robot, sets):
    """SIGKILL of a worker running a set: Dask runs that set again elsewhere; nothing is lost."""
    from distributed import Client, LocalCluster

    samples = SAMPLES * 8  # about half a second a set
    expected = lkm_pin.actuation.rank(robot, samples=samples, sets=sets, progress=False)
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        pids = client.run(os.getpid)
        victim: list[int] = []

        def kill_one(done: int, total: int) -> None:
            if done >= 1 and not victim:
                busy = [address for address, keys in client.processing().items() if keys]
                if busy:
                    victim.append(pids[busy[0]])
                    os.kill(victim[0], signal.SIGKILL)

        ranking = lkm_pin.actuation.rank(
            robot, samples=samples, sets=sets, executor=client.get_executor(), progress=kill_one
        )
    assert victim, "no worker was running a set after the first finished"
    assert ranking.rows == expected.rows


def test_an_interrupt_cancels_the_sets_queued_on_dask(robot, sets):
    """One worker, six sets: after the first row, at most the set already running also runs."""
    from distributed import Client, LocalCluster, get_task_stream

    with (
        LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
        get_task_stream(client) as stream,
    ):
        with pytest.raises(Interrupted) as stop:
            lkm_pin.actuation.rank(
                robot,
                samples=SAMPLES * 8,
                sets=sets,
                executor=client.get_executor(),
                progress=_stop_after(1),
            )
        assert stop.value.done == 1 and len(stop.value.partial) == 1
        assert _wait_for(lambda: not any(client.processing().values()), 30)
        time.sleep(2.0)  # were any left queued, the worker would now be running them
        assert not any(client.processing().values())
    ran = [t for t in stream.data if "_evaluate_remote" in t["key"]]
    assert 1 <= len(ran) <= 2 < len(sets), [t["key"] for t in ran]


def test_a_worker_of_other_releases_is_refused(robot, sets, monkeypatch):
    from lkm_pin.analysis import actuation
    from lkm_pin.errors import SweepError
    from lkm_pin.workers import dask_executor

    with dask_executor(workers=1) as executor:
        monkeypatch.setitem(actuation.VERSIONS, "lkm-pin", "0.0.0")  # this process only
        runs = re.escape(f"a worker runs {{'lkm-pin': '{lkm_pin.__version__}'")
        with pytest.raises(SweepError, match=runs):
            lkm_pin.actuation.rank(robot, samples=4, sets=sets[:2], executor=executor)


def test_a_local_cluster_that_cannot_start_is_one_line(monkeypatch):
    from lkm_pin.workers import dask_executor

    monkeypatch.setattr("lkm_pin.workers.CLUSTER_HOST", "lkm_pin.no_such_module")
    with pytest.raises(LKMError, match=r"did not start: .*No module named lkm_pin.no_such_module"):
        with dask_executor(workers=1):
            pass


def test_a_row_cut_short_by_a_crash_is_not_read(robot, sets, tmp_path):
    out = tmp_path / "ranking.csv"
    lkm_pin.actuation.rank(robot, samples=SAMPLES, sets=sets[:3], output=out, progress=False)
    whole = out.read_text()
    lines = whole.splitlines(keepends=True)
    out.write_text("".join(lines[:-1]) + lines[-1][:20])  # the last row torn mid-line
    assert len(read_rows(out, _key(robot))) == 2
    again = lkm_pin.actuation.rank(robot, samples=SAMPLES, sets=sets[:3], output=out)
    assert again.resumed == 2 and out.read_text() == whole


def test_a_file_of_other_arguments_or_content_is_refused_and_left_as_is(robot, sets, tmp_path):
    out = tmp_path / "ranking.csv"
    lkm_pin.actuation.rank(robot, samples=SAMPLES, sets=sets[:2], output=out, progress=False)
    before = out.read_bytes()
    with pytest.raises(InputError, match=r"same arguments.*samples=24"):
        lkm_pin.actuation.rank(robot, samples=SAMPLES + 1, sets=sets[:2], output=out)
    with pytest.raises(InputError, match=r"same arguments.*seed=0"):
        lkm_pin.actuation.rank(robot, samples=SAMPLES, seed=1, sets=sets[:2], output=out)
    with pytest.raises(InputError, match=r"same arguments.*model="):
        lkm_pin.actuation.rank(
            robot.replace(link_radius=1.0), samples=SAMPLES, sets=sets[:2], output=out
        )
    with pytest.raises(
        InputError, match=rf"selection of sets.*holds {min(sets[:2])}, {max(sets[:2])}\)"
    ):
        lkm_pin.actuation.rank(robot, samples=SAMPLES, sets=sets[2:4], output=out)
    assert out.read_bytes() == before
    other = tmp_path / "notes.csv"
    other.write_text("x,y\n1,2\n")
    with pytest.raises(InputError, match="neither"):
        lkm_pin.actuation.rank(robot, samples=SAMPLES, sets=sets[:1], output=other)
    assert other.read_text() == "x,y\n1,2\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.csv", "ranking.csv"]


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"samples": 0}, "samples"),
        ({"seed": -1}, "seed"),
        ({"active_range": 4.0}, r"active_range.*\(0, pi\]"),
        ({"active_range": [0.3] * 5}, "active_range"),
        ({"executor": "pool"}, "concurrent.futures.Executor"),
        ({"sets": ["ABCDEF"]}, "ABCDEF.*singular"),
        ({"sets": ["ABCJK"]}, "6 distinct joints"),
        ({"sets": []}, "at least one"),
        ({"sets": ["ABCJKL"], "draw": 3}, "one way to narrow"),
        ({"draw": 0}, "draw"),
        ({"output": "ranking.txt"}, r"\.csv"),
        ({"progress": "yes"}, "progress"),
    ],
)
def test_bad_arguments_get_one_line_errors(robot, options, match, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(lkm_pin.LKMError, match=match) as error:
        lkm_pin.actuation.rank(robot, **options)
    assert "\n" not in str(error.value)
    assert list(tmp_path.iterdir()) == []


def test_the_progress_bar_shows_sets_rate_and_time_left(robot, sets, capsys):
    lkm_pin.actuation.rank(robot, samples=8, sets=sets[:3], progress=True)
    err = capsys.readouterr().err
    last = err.rsplit("\r", 1)[-1]
    assert last.startswith("ranking [") and "3/3" in last
    assert " sets/s, " in last and last.rstrip().endswith("0:00 left")


def test_the_plot_is_written_whole(robot, serial, tmp_path):
    out = lkm_pin.actuation.plot(serial, tmp_path / "ranking.png", mark="ABCJKL")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(InputError, match=r"\.png"):
        lkm_pin.actuation.plot(serial, tmp_path / "ranking.txt")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ranking.png"]


def test_rows_round_trip_through_the_file_exactly(robot, serial, tmp_path):
    out = tmp_path / "r.csv"
    best = serial.rows[0]
    lkm_pin.actuation.rank(robot, samples=SAMPLES, sets=[best.active], output=out, progress=False)
    (row,) = read_rows(out, _key(robot))
    assert row == dataclasses.replace(best, rank=0, pareto=False)  # ranks are the file's order


def test_a_ranked_rewrite_that_fails_keeps_the_rows_and_the_result(
    robot, sets, tmp_path, monkeypatch
):
    """The ranked rewrite fails (a full disk): the rows appended stay, the ranking is returned."""
    from lkm_pin.analysis import actuation

    out = tmp_path / "ranking.csv"

    def refuse(path, text, option="path"):
        raise InputError(option, str(path), "a writable file path (No space left on device)")

    def fail_later(done: int, total: int) -> None:
        if done == 1:  # after the journal is open: only the ranked rewrite fails
            monkeypatch.setattr(actuation, "write_text", refuse)

    with pytest.warns(UserWarning, match="keeps its rows in the order they finished"):
        ranking = lkm_pin.actuation.rank(
            robot, samples=SAMPLES, sets=sets[:3], output=out, progress=fail_later
        )
    assert ranking.complete and len(ranking) == 3
    assert "in progress" in out.read_text().splitlines()[2]
    assert sorted(r.active for r in read_rows(out, _key(robot))) == sorted(sets[:3])
