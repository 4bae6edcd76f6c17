"""score_submission: claims, validates every file, scores against the hidden ground truth, stores
results exactly once per (ground-truth version, scorer version), and never retries a bad file."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.benchmarks.naming import session_to_filename
from app.benchmarks.service import load_groundtruth, track_spec
from app.models import AggregateResult, BenchmarkSession, SessionResult, SubmissionStatus, Track
from app.scoring import SCORER_VERSION
from app.scoring.evaluation import evaluate_trajectory, pool_evaluations
from app.scoring.formats import parse_trajectory
from app.submissions.scoring import ScoreOutcome, _json_safe, claim_submission, score_submission
from tests.service_helpers import (
    ALL_SESSIONS,
    TEST_SESSIONS,
    estimate_text,
    groundtruth,
    load_tiny,
    make_user,
    submit,
    trajectory_archive,
    zip_archive,
)


def _count(db: Session, model: type) -> int:
    return int(db.scalar(select(func.count()).select_from(model)) or 0)


def test_scoring_a_good_submission_stores_session_and_aggregate_results(tiny: Session) -> None:
    db = tiny
    sub = submit(db, make_user(db), trajectory_archive())
    outcome = score_submission(db, sub.id, worker_id="w1")
    db.commit()
    assert (outcome.action, outcome.status, outcome.sessions, outcome.failed_sessions) == (
        "scored",
        "scored",
        2,
        0,
    )
    db.refresh(sub)
    assert sub.status == SubmissionStatus.SCORED and sub.attempts == 1 and sub.lease_expires_at is None
    rows = db.scalars(select(SessionResult).order_by(SessionResult.id)).all()
    assert [r.ok for r in rows] == [True, True]
    # The stored numbers are exactly the scorer's on the same inputs (local == server).
    expected = evaluate_trajectory(groundtruth(1), parse_trajectory(estimate_text(1), "tum"))
    assert rows[0].metrics["ate"]["trans"]["rmse"] == expected.ate_trans.rmse
    aggregate = db.scalars(select(AggregateResult)).one()
    assert aggregate.complete and aggregate.scorer_version == SCORER_VERSION
    assert aggregate.rank_value == aggregate.metrics["t_err_pct"]
    # The aggregate is exactly `pool_evaluations` of the scorer's evaluations on the same inputs:
    # the stored ground truth of the current version, the submitted files, the track's options.
    track = db.scalars(select(Track).where(Track.name == "odometry")).one()
    options = track_spec(track).evaluation_options()
    evaluations = []
    for name in TEST_SESSIONS:
        session = db.scalars(select(BenchmarkSession).where(BenchmarkSession.name == name)).one()
        gt = load_groundtruth(db, aggregate.gt_version_id, session.id)
        estimate = parse_trajectory(estimate_text(ALL_SESSIONS.index(name)), "tum")
        evaluations.append(evaluate_trajectory(gt, estimate, options))
    pooled = pool_evaluations(evaluations)
    assert aggregate.metrics["pooled"] == _json_safe(pooled)
    assert aggregate.rank_value == pooled["drift"]["t_err_pct"]
    assert aggregate.metrics["ate_rmse_m"] == pooled["ate"]["rmse_mean"]
    assert aggregate.metrics["rte_m"] == pooled["rpe"]["trans"]["rmse"]


def test_scoring_twice_leaves_one_set_of_results(tiny: Session) -> None:
    db = tiny
    sub = submit(db, make_user(db), trajectory_archive())
    assert score_submission(db, sub.id, worker_id="w1").action == "scored"
    db.commit()
    again = score_submission(db, sub.id, worker_id="w2")
    db.commit()
    assert again.action == "already-scored"
    assert (_count(db, SessionResult), _count(db, AggregateResult)) == (2, 1)


def test_a_run_that_crashed_after_claiming_is_rerun_by_the_same_worker_without_duplicates(
    tiny: Session,
) -> None:
    db = tiny
    sub = submit(db, make_user(db), trajectory_archive())
    assert claim_submission(db, sub.id, worker_id="w1") is None
    db.commit()
    assert score_submission(db, sub.id, worker_id="w2").action == "busy"  # live lease of w1
    db.rollback()
    assert score_submission(db, sub.id, worker_id="w1").action == "scored"
    db.commit()
    assert (_count(db, SessionResult), _count(db, AggregateResult)) == (2, 1)


def test_a_bad_file_rejects_the_submission_naming_file_and_line_without_results(tiny: Session) -> None:
    db = tiny
    good = estimate_text(1)
    lines = estimate_text(2).splitlines()
    lines[4] = "1.0 2.0 nan"
    content = zip_archive(
        {session_to_filename(TEST_SESSIONS[0]): good, session_to_filename(TEST_SESSIONS[1]): "\n".join(lines)}
    )
    sub = submit(db, make_user(db), content)
    outcome = score_submission(db, sub.id, worker_id="w1")
    db.commit()
    assert outcome.action == "rejected"
    assert outcome.error is not None and outcome.error.startswith(
        f"{session_to_filename(TEST_SESSIONS[1])}:5"
    )
    db.refresh(sub)
    assert sub.status == SubmissionStatus.REJECTED and sub.error == outcome.error
    assert (_count(db, SessionResult), _count(db, AggregateResult)) == (0, 0)
    assert score_submission(db, sub.id, worker_id="w1").action == "skipped"  # never retried


def test_a_session_that_cannot_be_matched_makes_the_entry_incomplete_not_rejected(tiny: Session) -> None:
    db = tiny
    shifted = "\n".join(
        f"{float(parts[0]) + 1000.0!r} {' '.join(parts[1:])}"
        for parts in (line.split() for line in estimate_text(2).splitlines())
    )
    content = zip_archive(
        {
            session_to_filename(TEST_SESSIONS[0]): estimate_text(1),
            session_to_filename(TEST_SESSIONS[1]): shifted,
        }
    )
    sub = submit(db, make_user(db), content)
    outcome = score_submission(db, sub.id, worker_id="w1")
    db.commit()
    assert (outcome.action, outcome.failed_sessions) == ("scored", 1)
    aggregate = db.scalars(select(AggregateResult)).one()
    assert not aggregate.complete and aggregate.n_failed == 1
    assert sub.error is not None and session_to_filename(TEST_SESSIONS[1]) in sub.error
    # The reason speaks of the submitter's file, never of the hidden ground truth's time span.
    gt = groundtruth(ALL_SESSIONS.index(TEST_SESSIONS[1]))
    gt_span = f"{gt.t_ns[0] / 1e9:.3f}..{gt.t_ns[-1] / 1e9:.3f}"
    assert "no pose within 0.02 s of a ground-truth pose" in sub.error and gt_span not in sub.error


def test_new_ground_truth_version_rescoring_keeps_the_old_results(tiny: Session, tmp_path: Path) -> None:
    from app.core.queue import TaskBuffer
    from app.submissions.service import request_rescore

    db = tiny
    sub = submit(db, make_user(db), trajectory_archive())
    score_submission(db, sub.id, worker_id="w1")
    db.commit()
    load_tiny(db, tmp_path / "bench2", gt_phase=0.02)
    stray = score_submission(db, sub.id, worker_id="w9")  # a late duplicate message changes nothing
    db.commit()
    assert (stray.action, stray.gt_version) == ("already-scored", 2)
    assert stray.error == "results are for an older version; request a rescore"
    tasks = TaskBuffer()
    assert request_rescore(db, tasks) == [sub.id]
    db.commit()
    assert tasks.pending == [("scoring.score_submission", [sub.id])]
    assert score_submission(db, sub.id, worker_id="w1").action == "scored"
    db.commit()
    aggregates = db.scalars(select(AggregateResult).order_by(AggregateResult.id)).all()
    assert len(aggregates) == 2 and aggregates[0].gt_version_id != aggregates[1].gt_version_id
    assert aggregates[0].metrics["ate_rmse_m"] != aggregates[1].metrics["ate_rmse_m"]
    assert _count(db, SessionResult) == 4
    assert request_rescore(db, TaskBuffer()) == []  # everything is current now


def test_place_recognition_submission_is_scored_with_paper_and_strict_figures(tiny: Session) -> None:
    db = tiny
    # Localizations: ground-truth poses every 2 s (in the map frame = world frame here).
    content = zip_archive(
        {
            session_to_filename(name): "\n".join(estimate_text(i + 1, scale=1.0).splitlines()[::20])
            for i, name in enumerate(TEST_SESSIONS)
        }
    )
    sub = submit(db, make_user(db), content, track="place-recognition")
    outcome = score_submission(db, sub.id, worker_id="w1")
    db.commit()
    assert outcome.action == "scored", outcome.error
    aggregate = db.scalars(select(AggregateResult)).one()
    assert aggregate.complete
    assert aggregate.metrics["n_p"] == 20
    assert aggregate.metrics["n_fp"] == 0.0
    assert aggregate.rank_value == pytest.approx(20 / aggregate.metrics["length_m"], rel=1e-12)
    assert aggregate.metrics["strict_n_fp"] == 0.0


def test_a_place_recognition_file_without_localizations_counts_as_n_p_zero_not_rejected(
    tiny: Session,
) -> None:
    db = tiny
    silent, answered = TEST_SESSIONS[0], TEST_SESSIONS[1]
    content = zip_archive(
        {
            session_to_filename(silent): "# no frame of this session was localized\n\n",
            session_to_filename(answered): "\n".join(estimate_text(2, scale=1.0).splitlines()[::20]),
        }
    )
    sub = submit(db, make_user(db), content, track="place-recognition")
    outcome = score_submission(db, sub.id, worker_id="w1")
    db.commit()
    assert outcome.action == "scored", outcome.error
    names = {row.id: row.name for row in db.execute(select(BenchmarkSession.id, BenchmarkSession.name))}
    rows = {names[r.session_id]: r for r in db.scalars(select(SessionResult))}
    assert rows[silent].ok and rows[silent].metrics["n_p"] == 0
    assert rows[silent].metrics["n_tp"] == 0.0
    aggregate = db.scalars(select(AggregateResult)).one()
    assert aggregate.complete
    assert aggregate.metrics["n_p"] == rows[answered].metrics["n_p"] > 0


def _placerec_submission(db: Session, first_session_text: str) -> ScoreOutcome:
    """Score a place-recognition submission whose first session holds `first_session_text`."""
    files = {
        session_to_filename(name): "\n".join(estimate_text(i + 1, scale=1.0).splitlines()[::20])
        for i, name in enumerate(TEST_SESSIONS)
    }
    files[session_to_filename(TEST_SESSIONS[0])] = first_session_text
    sub = submit(db, make_user(db), zip_archive(files), track="place-recognition")
    outcome = score_submission(db, sub.id, worker_id="w1")
    db.commit()
    return outcome


def test_localizations_padded_beyond_the_session_are_rejected_naming_file_and_line(tiny: Session) -> None:
    # §4.8 gives a localization without a reference pose weight 0, so each would count as a true
    # positive: 50 copies of the last pose an hour after the session would inflate N_tp/L.
    answered = "\n".join(estimate_text(1, scale=1.0).splitlines()[::20])
    last = answered.splitlines()[-1].split()
    t_last = int(last[0].split(".")[0])
    padding = [" ".join([f"{t_last + 3600 + k}.000000000", *last[1:]]) for k in range(50)]
    text = "# padded\n" + answered + "\n" + "\n".join(padding) + "\n"
    outcome = _placerec_submission(tiny, text)
    assert outcome.action == "rejected"
    member = session_to_filename(TEST_SESSIONS[0])
    first_pad_line = 1 + len(answered.splitlines()) + 1
    assert outcome.error is not None
    assert outcome.error.startswith(f"{member}:{first_pad_line}: localization at {t_last + 3600}.000000000 s")
    assert "is not a query frame" in outcome.error
    assert _count(tiny, AggregateResult) == 0


def test_localizations_at_the_camera_rate_are_rejected_not_counted(tiny: Session) -> None:
    # An odometry stream at 10 Hz submitted as localizations: the first frame between two query
    # frames answers none.
    outcome = _placerec_submission(tiny, estimate_text(1, scale=1.0))
    assert outcome.action == "rejected"
    assert outcome.error is not None and "is not a query frame" in outcome.error
    assert outcome.error.startswith(f"{session_to_filename(TEST_SESSIONS[0])}:2: ")


def test_an_empty_file_on_a_trajectory_track_is_rejected_naming_it(tiny: Session) -> None:
    db = tiny
    files = {
        session_to_filename(name): estimate_text(i + 1, scale=1.0) for i, name in enumerate(TEST_SESSIONS)
    }
    files[session_to_filename(TEST_SESSIONS[0])] = "# nothing\n"
    sub = submit(db, make_user(db), zip_archive(files), track="odometry")
    outcome = score_submission(db, sub.id, worker_id="w1")
    db.commit()
    assert outcome.action == "rejected"
    assert outcome.error is not None
    assert session_to_filename(TEST_SESSIONS[0]) in outcome.error and "empty file" in outcome.error


def test_a_method_declared_monocular_is_aligned_with_sim3_on_the_mapping_track(tiny: Session) -> None:
    db = tiny
    user = make_user(db)
    scaled = trajectory_archive(scale=1.05)  # a pure scale error
    metric = submit(db, user, scaled, track="mapping", method="metric")
    mono = submit(db, user, scaled, track="mapping", method="mono", monocular=True)
    for sub in (metric, mono):
        assert score_submission(db, sub.id, worker_id="w").action == "scored"
        db.commit()
    rows = {r.submission_id: r.metrics for r in db.scalars(select(SessionResult))}
    assert rows[metric.id]["alignment"]["method"] == "se3" and rows[mono.id]["alignment"]["method"] == "sim3"
    assert rows[mono.id]["alignment"]["scale"] == pytest.approx(1 / 1.05, rel=1e-9)
    assert rows[mono.id]["ate"]["trans"]["rmse"] < 1e-9 < rows[metric.id]["ate"]["trans"]["rmse"]


def test_two_localizations_answering_one_query_frame_are_rejected(tiny: Session) -> None:
    answered = "\n".join(estimate_text(1, scale=1.0).splitlines()[::20]).splitlines()
    first = answered[0].split()
    seconds, fraction = first[0].split(".")
    again = " ".join([f"{seconds}.{int(fraction.ljust(9, '0')) + 500_000:09d}", *first[1:]])  # +0.5 ms
    outcome = _placerec_submission(tiny, "\n".join([answered[0], again, *answered[1:]]))
    assert outcome.action == "rejected"
    assert outcome.error is not None
    assert outcome.error.startswith(f"{session_to_filename(TEST_SESSIONS[0])}:2: ")
    assert "answers the same query frame as the one before it" in outcome.error


def test_a_place_recognition_track_against_wheel_odometry_scores_in_its_gravity_aligned_frame(
    db: Session, tmp_path: Path
) -> None:
    # odometry.txt is T_C(t0)C (z forward); the server re-expresses it as T_Cp0_C (z up) before
    # the gravity check. Scored against the raw file every localization would fail that check.
    load_tiny(db, tmp_path / "bench", place_recognition={"reference": "odometry"})
    content = zip_archive(
        {
            session_to_filename(name): "\n".join(estimate_text(i + 1, scale=1.0).splitlines()[::20])
            for i, name in enumerate(TEST_SESSIONS)
        }
    )
    sub = submit(db, make_user(db), content, track="place-recognition")
    outcome = score_submission(db, sub.id, worker_id="w1")
    db.commit()
    assert outcome.action == "scored", outcome.error
    aggregate = db.scalars(select(AggregateResult)).one()
    assert aggregate.complete and aggregate.metrics["n_p"] == 20
    assert aggregate.metrics["n_fp"] == 0.0
