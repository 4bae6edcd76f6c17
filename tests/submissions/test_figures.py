"""Figures drawn after scoring: stored with the results' versions, the ground-truth reveal policy
(structural: the plotting code never receives a hidden session's ground truth), and a failing
figure that leaves the scores intact."""

from __future__ import annotations

import dataclasses
import functools
import inspect
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.benchmarks.folder import read_benchmark
from app.benchmarks.naming import session_to_filename
from app.benchmarks.service import load_benchmark, load_groundtruth
from app.core.db import Database
from app.core.settings import Settings
from app.models import (
    AggregateResult,
    BenchmarkSession,
    ResultFigure,
    SessionResult,
    StoredFile,
    Submission,
    SubmissionStatus,
)
from app.plots import figures as plot_figures
from app.plots.figures import PNG_SIGNATURE, png_size
from app.scoring import SCORER_VERSION
from app.submissions.scoring import claim_submission, score_claimed, score_submission
from tests.service_helpers import (
    TEST_SESSIONS,
    estimate_text,
    load_tiny,
    make_user,
    submit,
    trajectory_archive,
    write_tiny_benchmark,
    zip_archive,
)

PUBLIC, HIDDEN = TEST_SESSIONS
TRAJECTORY_PUBLIC = {"trajectory", "error", "drift"}
TRAJECTORY_HIDDEN = {"error", "drift"}
PLACEREC_PUBLIC = {"localizations", "histogram"}
PLACEREC_HIDDEN = {"histogram"}


def _placerec_archive() -> bytes:
    # Localizations at ground-truth poses every 2 s: in the map frame they ARE the ground truth.
    return zip_archive(
        {
            session_to_filename(name): "\n".join(estimate_text(i + 1, scale=1.0).splitlines()[::20])
            for i, name in enumerate(TEST_SESSIONS)
        }
    )


def _figures_by_session(db: Session, submission_id: int) -> dict[str, set[str]]:
    rows = db.execute(
        select(BenchmarkSession.name, ResultFigure.name)
        .join(SessionResult, SessionResult.id == ResultFigure.session_result_id)
        .join(BenchmarkSession, BenchmarkSession.id == SessionResult.session_id)
        .where(SessionResult.submission_id == submission_id)
    ).all()
    out: dict[str, set[str]] = {}
    for session, name in rows:
        out.setdefault(session, set()).add(name)
    return out


# ---- recording every argument the plotting code receives ------------------------------------------


def _arrays_in(value: Any, depth: int = 0) -> Iterator[np.ndarray]:  # type: ignore[type-arg]
    """Every array reachable from an argument: dataclass fields, containers, numeric sequences."""
    if depth > 6:
        return
    if isinstance(value, np.ndarray):
        yield value
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            yield from _arrays_in(getattr(value, f.name), depth + 1)
    elif isinstance(value, dict):
        for item in value.values():
            yield from _arrays_in(item, depth + 1)
    elif isinstance(value, list | tuple) and value:
        if all(isinstance(v, int | float) for v in value):
            yield np.asarray(value, dtype=float)
        else:
            for item in value:
                yield from _arrays_in(item, depth + 1)


class Recorder:
    """Wraps every public function of `app.plots.figures` (and every reference to it held by an
    `app` module) and matplotlib's data-taking Axes methods, recording the arrays they receive."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.calls: list[tuple[str, list[np.ndarray]]] = []  # type: ignore[type-arg]
        from matplotlib.axes import Axes

        for name, original in inspect.getmembers(plot_figures, inspect.isfunction):
            if name.startswith("_") or original.__module__ != plot_figures.__name__:
                continue
            wrapped = self._wrap(name, original)
            for module in [m for key, m in sys.modules.items() if key.startswith("app.") and m is not None]:
                for attr, value in list(vars(module).items()):
                    if value is original:
                        monkeypatch.setattr(module, attr, wrapped)
        for method in ("plot", "scatter", "bar", "stairs", "fill_between", "hist", "imshow", "text"):
            monkeypatch.setattr(Axes, method, self._wrap(f"Axes.{method}", getattr(Axes, method)))

    def _wrap(self, name: str, original: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(original)
        def recording(*args: Any, **kwargs: Any) -> Any:
            arrays = [a for v in (*args, *kwargs.values()) for a in _arrays_in(v)]
            self.calls.append((name, arrays))
            return original(*args, **kwargs)

        return recording

    def names(self) -> set[str]:
        return {name for name, _ in self.calls}


def _leaks(arrays: list[np.ndarray], positions: np.ndarray, *, any_points: bool = True) -> list[str]:  # type: ignore[type-arg]
    """Where `arrays` hold ground-truth positions (N, 3): a row equal to a ground-truth x-y, a 1-D
    series sharing coordinates with it, or (`any_points`: when every session is hidden) any array
    of points at all (2 or 3 columns), which would be an estimate aligned to it or a map."""
    coordinates = set(positions[:, :2].ravel().tolist())
    rows = {tuple(r) for r in positions[:, :2].tolist()}
    found = []
    for a in arrays:
        if not np.issubdtype(a.dtype, np.number):
            continue
        if a.ndim >= 2 and a.shape[-1] in (2, 3) and a.shape[0] > 1:
            if any_points:
                found.append(f"array of points {a.shape}")
            if any(tuple(r[:2]) in rows for r in a.reshape(-1, a.shape[-1]).tolist()):
                found.append("ground-truth x-y rows")
        elif a.ndim == 1 and len(coordinates.intersection(a.tolist())) > 1:
            found.append(f"series sharing {len(coordinates.intersection(a.tolist()))} coordinates")
    return found


def _hidden_positions(db: Session) -> dict[str, np.ndarray]:  # type: ignore[type-arg]
    version = db.scalar(select(AggregateResult.gt_version_id).limit(1))
    sessions = db.scalars(select(BenchmarkSession).where(BenchmarkSession.name.in_(TEST_SESSIONS))).all()
    return {s.name: load_groundtruth(db, version, s.id).positions for s in sessions}


@pytest.fixture
def hidden_bench(db: Session, tmp_path: Path) -> Session:
    load_tiny(db, tmp_path / "bench")  # both test sessions hidden
    return db


@pytest.mark.parametrize("track", ["odometry", "mapping", "place-recognition"])
def test_hidden_sessions_plotting_code_never_receives_ground_truth(
    hidden_bench: Session, monkeypatch: pytest.MonkeyPatch, track: str
) -> None:
    db = hidden_bench
    recorder = Recorder(monkeypatch)
    content = _placerec_archive() if track == "place-recognition" else trajectory_archive()
    sub = submit(db, make_user(db), content, track=track)
    assert score_submission(db, sub.id, worker_id="w").action == "scored"
    db.commit()
    # The recorder saw the drawing (the proof below is about real calls) ...
    assert "draw_session" in recorder.names() and any(n.startswith("Axes.") for n in recorder.names())
    # ... and no argument of any of them holds a hidden session's positions.
    for session, positions in _hidden_positions(db).items():
        for name, arrays in recorder.calls:
            assert _leaks(arrays, positions) == [], (session, name)
    expected = PLACEREC_HIDDEN if track == "place-recognition" else TRAJECTORY_HIDDEN
    assert _figures_by_session(db, sub.id) == {PUBLIC: expected, HIDDEN: expected}


@pytest.mark.parametrize("track", ["odometry", "place-recognition"])
def test_a_public_session_gets_the_revealing_figures_and_the_recorder_sees_its_ground_truth(
    db: Session, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, track: str
) -> None:
    # The same check, with the first test session's ground truth public (`groundtruth_in_plots`):
    # its trajectory / map figures exist, and the detector finds its positions in the arguments,
    # which shows that the assertion of the test above can fail.
    load_tiny(db, tmp_path / "bench", shown=(PUBLIC,))
    recorder = Recorder(monkeypatch)
    content = _placerec_archive() if track == "place-recognition" else trajectory_archive()
    sub = submit(db, make_user(db), content, track=track)
    assert score_submission(db, sub.id, worker_id="w").action == "scored"
    db.commit()
    positions = _hidden_positions(db)
    assert any(_leaks(arrays, positions[PUBLIC], any_points=False) for _, arrays in recorder.calls)
    # (Whether the hidden one leaks cannot be read from content here: the tiny benchmark's test
    # sessions drive the same circle, so their positions coincide. The test above, with every
    # session hidden, is the proof; this one shows its detector finds a ground truth when passed.)
    public, hidden = (
        (PLACEREC_PUBLIC, PLACEREC_HIDDEN)
        if track == "place-recognition"
        else (TRAJECTORY_PUBLIC, TRAJECTORY_HIDDEN)
    )
    assert _figures_by_session(db, sub.id) == {PUBLIC: public, HIDDEN: hidden}


def test_train_sessions_show_their_ground_truth_by_default(db: Session, tmp_path: Path) -> None:
    from app.benchmarks.service import shows_groundtruth

    load_tiny(db, tmp_path / "bench", shown=(PUBLIC,))
    shown = {s.name: shows_groundtruth(s) for s in db.scalars(select(BenchmarkSession))}
    assert sorted(name for name, yes in shown.items() if yes) == sorted(
        [PUBLIC, *(set(shown) - set(TEST_SESSIONS))]
    )
    assert shown[HIDDEN] is False


# ---- storage, versions, failures ------------------------------------------------------------------


def test_stored_figures_are_pngs_with_their_size_and_the_results_versions(
    db: Session, tmp_path: Path
) -> None:
    load_tiny(db, tmp_path / "bench", shown=(PUBLIC,))
    sub = submit(db, make_user(db), trajectory_archive())
    assert score_submission(db, sub.id, worker_id="w").action == "scored"
    db.commit()
    figures = db.execute(
        select(ResultFigure, SessionResult, StoredFile)
        .join(SessionResult, SessionResult.id == ResultFigure.session_result_id)
        .join(StoredFile, StoredFile.id == ResultFigure.file_id)
    ).all()
    assert len(figures) == 5
    aggregate = db.scalars(select(AggregateResult)).one()
    for figure, result, file in figures:
        assert (result.gt_version_id, result.scorer_version) == (aggregate.gt_version_id, SCORER_VERSION)
        assert (file.kind, file.media_type, file.size_bytes) == ("plot", "image/png", figure.size_bytes)
        from app.core.storage import decode

        png = decode(file)
        assert png[:8] == PNG_SIGNATURE and png_size(png) == (figure.width_px, figure.height_px)
        assert file.sha256 == figure.sha256


def test_a_rescore_for_a_new_ground_truth_draws_new_figures_and_keeps_the_old(
    db: Session, tmp_path: Path
) -> None:
    load_tiny(db, tmp_path / "bench")
    sub = submit(db, make_user(db), trajectory_archive())
    assert score_submission(db, sub.id, worker_id="w").action == "scored"
    db.commit()
    first = set(db.scalars(select(ResultFigure.id)).all())
    # A new ground-truth version (changed ground truth), then the re-score.
    load_benchmark(db, read_benchmark(write_tiny_benchmark(tmp_path / "bench", gt_phase=0.05)))
    db.commit()
    from app.core.queue import TaskBuffer
    from app.submissions.service import request_rescore

    assert request_rescore(db, TaskBuffer()) == [sub.id]
    db.commit()
    assert score_submission(db, sub.id, worker_id="w").action == "scored"
    db.commit()
    by_version: dict[int, int] = dict(
        db.execute(
            select(SessionResult.gt_version_id, func.count(ResultFigure.id))
            .join(ResultFigure, ResultFigure.session_result_id == SessionResult.id)
            .group_by(SessionResult.gt_version_id)
        ).all()
    )
    assert sorted(by_version.values()) == [4, 4]  # 2 hidden sessions x (error, drift), per version
    assert first <= set(db.scalars(select(ResultFigure.id)).all())


def test_scoring_again_for_the_same_versions_replaces_the_figures_and_their_files(
    db: Session, tmp_path: Path
) -> None:
    load_tiny(db, tmp_path / "bench")
    sub = submit(db, make_user(db), trajectory_archive())
    assert score_submission(db, sub.id, worker_id="w1").action == "scored"
    db.commit()
    row = db.get(Submission, sub.id)
    assert row is not None
    row.status = SubmissionStatus.QUEUED  # as a forced re-score leaves it
    db.commit()
    assert score_submission(db, sub.id, worker_id="w2").action == "scored"
    db.commit()
    assert db.scalar(select(func.count()).select_from(ResultFigure)) == 4
    # The replaced figures' files went with them (ids may be reused by SQLite: count them).
    assert db.scalar(select(func.count()).select_from(StoredFile).where(StoredFile.kind == "plot")) == 4


def test_a_figure_that_fails_to_draw_leaves_the_scores_and_the_other_figures(
    db: Session, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    load_tiny(db, tmp_path / "bench")

    def broken(*_: object, **__: object) -> None:
        raise RuntimeError("no figure today")

    monkeypatch.setattr(plot_figures, "draw_drift", broken)
    sub = submit(db, make_user(db), trajectory_archive())
    outcome = score_submission(db, sub.id, worker_id="w")
    db.commit()
    assert (outcome.action, outcome.sessions, outcome.failed_sessions) == ("scored", 2, 0)
    assert db.scalars(select(AggregateResult)).one().complete
    assert _figures_by_session(db, sub.id) == {PUBLIC: {"error"}, HIDDEN: {"error"}}


def test_the_worker_stores_scores_first_and_a_failed_figure_store_changes_nothing(
    database: Database, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    settings = Settings()
    with database.session() as db:
        load_tiny(db, tmp_path / "bench")
        sub_id = submit(db, make_user(db), trajectory_archive()).id
        other_id = submit(db, make_user(db, "bob"), trajectory_archive()).id
    for submission_id in (sub_id, other_id):
        with database.session() as db:
            assert claim_submission(db, submission_id, worker_id="w", settings=settings) is None
    # The worker's path: scores in one transaction, then the figures in another.
    assert score_claimed(database, sub_id, worker_id="w", settings=settings).action == "scored"
    import app.submissions.figures as result_figures

    def broken_store(*_: object, **__: object) -> int:
        raise RuntimeError("storage fault")

    monkeypatch.setattr(result_figures, "store_figures", broken_store)
    outcome = score_claimed(database, other_id, worker_id="w", settings=settings)
    assert (outcome.action, outcome.status) == ("scored", "scored")
    with database.session() as db:
        assert set(_figures_by_session(db, sub_id)) == set(TEST_SESSIONS)
        assert _figures_by_session(db, other_id) == {}
        other = db.get(Submission, other_id)
        assert other is not None and other.status == SubmissionStatus.SCORED
        assert (
            db.scalar(
                select(func.count()).select_from(SessionResult).where(SessionResult.submission_id == other_id)
            )
            == 2
        )
