"""The submissions API end to end over a real database and a real Redis broker (no worker here:
scoring is driven by calling the worker's entry point, `score_submission`, directly)."""

from __future__ import annotations

import io
import stat
import zipfile
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.benchmarks.naming import session_to_filename
from app.models import Submission, SubmissionStatus
from app.submissions.scoring import score_submission
from tests.service_helpers import (
    TEST_SESSIONS,
    estimate_text,
    load_tiny,
    make_user,
    queued_tasks,
    token_for,
    trajectory_archive,
    upload,
    zip_archive,
)


@pytest.fixture
def setup(db: Session, tmp_path: Path) -> tuple[Session, dict[str, str], dict[str, str]]:
    load_tiny(db, tmp_path / "bench")
    alice = token_for(db, make_user(db, "alice"))
    bob = token_for(db, make_user(db, "bob"))
    return db, alice, bob


def _count_submissions(db: Session) -> int:
    db.rollback()
    return int(db.scalar(select(func.count()).select_from(Submission)) or 0)


def test_upload_is_committed_then_its_task_is_sent_by_name(client: Any, setup: Any, broker: Any) -> None:
    db, alice, _ = setup
    response = upload(client, alice, trajectory_archive())
    assert response.status_code == 202, response.text
    body = response.json()
    assert body["status"] == "queued" and body["url"] == f"/api/v1/submissions/{body['id']}"
    assert body["quota"]["remaining_day"] == 49
    assert response.headers["X-Quota-Remaining-Day"] == "49"
    assert queued_tasks(broker) == [("scoring.score_submission", [body["id"]])]
    db.rollback()
    row = db.get(Submission, body["id"])
    assert (
        row is not None
        and row.status == SubmissionStatus.QUEUED
        and row.manifest == {session_to_filename(s): s for s in TEST_SESSIONS}
    )


def test_status_then_results_once_scored(client: Any, setup: Any) -> None:
    db, alice, _ = setup
    sub_id = upload(client, alice, trajectory_archive()).json()["id"]
    before = client.get(f"/api/v1/submissions/{sub_id}", headers=alice).json()
    assert (before["status"], before["results"], before["track"], before["method_name"]) == (
        "queued",
        None,
        "odometry",
        "m1",
    )
    score_submission(db, sub_id, worker_id="test")
    db.commit()
    after = client.get(f"/api/v1/submissions/{sub_id}", headers=alice).json()
    assert after["status"] == "scored" and after["error"] is None
    results = after["results"]
    assert results["gt_version"] == 1 and results["complete"] is True
    assert set(results["sessions"]) == set(TEST_SESSIONS)
    assert results["aggregate"]["t_err_pct"] > 0
    assert results["sessions"][TEST_SESSIONS[0]]["ok"] is True
    assert results["sessions"][TEST_SESSIONS[0]]["ate"]["trans"]["n"] == 200


def test_results_stay_private_until_published(client: Any, setup: Any) -> None:
    db, alice, bob = setup
    sub_id = upload(client, alice, trajectory_archive()).json()["id"]
    score_submission(db, sub_id, worker_id="test")
    db.commit()
    assert client.get(f"/api/v1/submissions/{sub_id}", headers=bob).status_code == 404
    assert client.get(f"/api/v1/submissions/{sub_id}").status_code == 404
    assert client.get("/api/v1/leaderboards/odometry").json()["entries"] == []
    assert client.post(f"/api/v1/submissions/{sub_id}/publish", headers=bob).status_code == 404
    published = client.post(f"/api/v1/submissions/{sub_id}/publish", headers=alice)
    assert published.status_code == 200 and published.json()["published"] is True
    public = client.get(f"/api/v1/submissions/{sub_id}")
    assert public.status_code == 200 and public.json()["owner"] == "alice"
    entries = client.get("/api/v1/leaderboards/odometry").json()["entries"]
    assert [(e["rank"], e["submission_id"], e["owner"]) for e in entries] == [(1, sub_id, "alice")]
    client.post(f"/api/v1/submissions/{sub_id}/unpublish", headers=alice)
    assert client.get(f"/api/v1/submissions/{sub_id}").status_code == 404
    assert client.get("/api/v1/leaderboards/odometry").json()["entries"] == []


def test_anonymous_entries_hide_their_owner_from_others(client: Any, setup: Any) -> None:
    db, alice, bob = setup
    sub_id = upload(client, alice, trajectory_archive(), anonymous="true").json()["id"]
    score_submission(db, sub_id, worker_id="test")
    db.commit()
    client.post(f"/api/v1/submissions/{sub_id}/publish", headers=alice)
    assert client.get(f"/api/v1/submissions/{sub_id}", headers=bob).json()["owner"] is None
    assert client.get(f"/api/v1/submissions/{sub_id}", headers=alice).json()["owner"] == "alice"
    assert client.get("/api/v1/leaderboards/odometry").json()["entries"][0]["owner"] is None


def test_publishing_before_scoring_is_a_conflict(client: Any, setup: Any) -> None:
    _, alice, _ = setup
    sub_id = upload(client, alice, trajectory_archive()).json()["id"]
    response = client.post(f"/api/v1/submissions/{sub_id}/publish", headers=alice)
    assert response.status_code == 409
    assert response.json() == {
        "error": "invalid_state",
        "detail": f"submission {sub_id} is queued; only scored submissions can be published",
    }


def test_withdrawing_cancels_queued_work_and_removes_scored_entries(client: Any, setup: Any) -> None:
    db, alice, _ = setup
    queued = upload(client, alice, trajectory_archive()).json()["id"]
    response = client.post(f"/api/v1/submissions/{queued}/withdraw", headers=alice)
    assert response.json()["status"] == "cancelled"
    assert score_submission(db, queued, worker_id="w").action == "skipped"
    db.commit()
    scored = upload(client, alice, trajectory_archive(), method="m2").json()["id"]
    score_submission(db, scored, worker_id="w")
    db.commit()
    client.post(f"/api/v1/submissions/{scored}/publish", headers=alice)
    assert len(client.get("/api/v1/leaderboards/odometry").json()["entries"]) == 1
    assert (
        client.post(f"/api/v1/submissions/{scored}/withdraw", headers=alice).json()["status"] == "withdrawn"
    )
    assert client.get("/api/v1/leaderboards/odometry").json()["entries"] == []
    mine = client.get("/api/v1/submissions", headers=alice).json()
    assert [(m["id"], m["status"]) for m in mine] == [(scored, "withdrawn"), (queued, "cancelled")]


def test_uploads_need_a_valid_token(client: Any, setup: Any) -> None:
    response = upload(client, {}, trajectory_archive())
    assert response.status_code == 401 and response.json()["error"] == "not_authenticated"
    assert response.headers["WWW-Authenticate"] == "Bearer"
    bad = upload(client, {"Authorization": "Bearer dbk_00000000_" + "x" * 43}, trajectory_archive())
    assert bad.status_code == 401 and bad.json() == {"error": "invalid_token", "detail": "unknown API token"}


def test_missing_and_unexpected_session_files_are_named(client: Any, setup: Any, broker: Any) -> None:
    db, alice, _ = setup
    content = zip_archive({session_to_filename(TEST_SESSIONS[0]): estimate_text(1), "notes.txt": "hello"})
    response = upload(client, alice, content)
    assert response.status_code == 422
    assert response.json() == {
        "error": "invalid_archive",
        "detail": f"results.zip: missing 1 session file(s): {session_to_filename(TEST_SESSIONS[1])}; "
        "unexpected file(s): notes.txt",
    }
    assert _count_submissions(db) == 0 and queued_tasks(broker) == []


def _zip_with(info: zipfile.ZipInfo, content: bytes) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(info, content)
    return buffer.getvalue()


def _symlink_zip() -> bytes:
    info = zipfile.ZipInfo(session_to_filename(TEST_SESSIONS[0]))
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return _zip_with(info, b"/etc/passwd")


UNSAFE = {
    "absolute path": (
        zip_archive({"/etc/B2_F1__2018-10-12_07-05-30.txt": "x"}),
        "absolute paths are not allowed",
    ),
    "dot-dot": (zip_archive({"../B2_F1__2018-10-12_07-05-30.txt": "x"}), "'..' is not allowed"),
    "symlink": (_symlink_zip(), "is a symbolic link"),
    "nested zip": (
        zip_archive({"inner.zip": zip_archive({"a.txt": "x"})}),
        "nested archives are not allowed",
    ),
    "nested by content": (zip_archive({"B2_F1__2018-10-12_07-05-30.txt": zip_archive({"a": "b"})}), "nested"),
    "too many files": (zip_archive({f"f{i}.txt": "x" for i in range(501)}), "holds 501 files; at most 500"),
    "zip bomb ratio": (
        zip_archive({"B2_F1__2018-10-12_07-05-30.txt": b"0" * 2_000_000}),
        "compression ratio",
    ),
    "not a zip": (b"just some text\n", "not a zip archive; this track needs one file per session"),
}


@pytest.mark.parametrize("case", sorted(UNSAFE))
def test_unsafe_archives_are_refused_with_a_reason(client: Any, setup: Any, broker: Any, case: str) -> None:
    db, alice, _ = setup
    content, reason = UNSAFE[case]
    response = upload(client, alice, content)
    assert response.status_code == 422, response.text
    assert response.json()["error"] == "invalid_archive" and reason in response.json()["detail"]
    assert _count_submissions(db) == 0 and queued_tasks(broker) == []


def test_an_upload_above_the_size_limit_is_refused_while_streaming(api_settings: Any, setup: Any) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app

    _, alice, _ = setup
    small = api_settings.model_copy(update={"max_upload_bytes": 50_000})
    with TestClient(create_app(small)) as client:
        big = upload(client, alice, trajectory_archive() + b"\0" * 2_000_000)
        assert big.status_code == 413 and big.json()["error"] == "upload_too_large"
        just_over = upload(client, alice, b"x" * 60_000)  # under the multipart allowance, over the file limit
        assert just_over.status_code == 413
        assert just_over.json() == {
            "error": "upload_too_large",
            "detail": "results.zip: larger than the upload limit of 50000 bytes",
        }


def test_bad_form_fields_are_422_json(client: Any, setup: Any) -> None:
    _, alice, _ = setup
    no_track = client.post(
        "/api/v1/submissions", headers=alice, data={"method_name": "m"}, files={"file": ("a.zip", b"x")}
    )
    assert no_track.status_code == 422
    assert no_track.json() == {"error": "invalid_request", "detail": "track: Field required"}
    bad_format = upload(client, alice, trajectory_archive(), format="csv")
    assert bad_format.status_code == 422
    assert bad_format.json()["detail"] == "format 'csv' is not one of tum, kitti, euroc, drive"
    unknown_track = upload(client, alice, trajectory_archive(), track="nope")
    assert unknown_track.status_code == 404
    assert unknown_track.json() == {
        "error": "track_not_found",
        "detail": "no track 'nope' (tracks: odometry, mapping, place-recognition)",
    }


def test_per_session_leaderboard_ranks_on_that_session_only(client: Any, setup: Any) -> None:
    db, alice, _ = setup
    # "split": good on the first session, poor on the second; "steady": the reverse mix.
    split = zip_archive(
        {
            session_to_filename(TEST_SESSIONS[0]): estimate_text(1, scale=1.001),
            session_to_filename(TEST_SESSIONS[1]): estimate_text(2, scale=1.08),
        }
    )
    steady = zip_archive(
        {
            session_to_filename(TEST_SESSIONS[0]): estimate_text(1, scale=1.03),
            session_to_filename(TEST_SESSIONS[1]): estimate_text(2, scale=1.03),
        }
    )
    ids = {}
    for name, content in (("split", split), ("steady", steady)):
        ids[name] = upload(client, alice, content, method=name).json()["id"]
        score_submission(db, ids[name], worker_id="w")
        db.commit()
        client.post(f"/api/v1/submissions/{ids[name]}/publish", headers=alice)
    first = client.get(f"/api/v1/leaderboards/odometry/sessions/{TEST_SESSIONS[0]}").json()
    second = client.get(f"/api/v1/leaderboards/odometry/sessions/{TEST_SESSIONS[1]}").json()
    assert first["session"] == TEST_SESSIONS[0] and first["rank_by"] == "t_err_pct"
    assert [e["method_name"] for e in first["entries"]] == ["split", "steady"]
    assert [e["method_name"] for e in second["entries"]] == ["steady", "split"]
    assert first["entries"][0]["metrics"]["t_err_pct"] < first["entries"][1]["metrics"]["t_err_pct"]
    unknown = client.get("/api/v1/leaderboards/odometry/sessions/B2_F1/2000-01-01_00-00-00")
    assert unknown.status_code == 404 and unknown.json()["error"] == "track_not_found"


def test_admins_moderate_and_hidden_entries_leave_the_leaderboard(client: Any, setup: Any) -> None:
    db, alice, bob = setup
    admin = token_for(db, make_user(db, "host", admin=True))
    sub_id = upload(client, alice, trajectory_archive()).json()["id"]
    score_submission(db, sub_id, worker_id="w")
    db.commit()
    client.post(f"/api/v1/submissions/{sub_id}/publish", headers=alice)
    refused = client.post(f"/api/v1/admin/submissions/{sub_id}", headers=bob, json={"hidden": True})
    assert refused.status_code == 403 and refused.json()["error"] == "admin_required"
    verified = client.post(f"/api/v1/admin/submissions/{sub_id}", headers=admin, json={"verified": True})
    assert verified.status_code == 200
    assert client.get("/api/v1/leaderboards/odometry").json()["entries"][0]["verified"] is True
    client.post(f"/api/v1/admin/submissions/{sub_id}", headers=admin, json={"hidden": True})
    assert client.get("/api/v1/leaderboards/odometry").json()["entries"] == []
    assert client.get(f"/api/v1/submissions/{sub_id}").status_code == 404
    status = client.get("/api/v1/status").json()
    assert status["submissions"]["scored"] == 1 and status["finished_last_hour"] == 1


def test_leaderboard_csv_export(client: Any, setup: Any) -> None:
    db, alice, _ = setup
    sub_id = upload(client, alice, trajectory_archive(), setting="mono").json()["id"]
    score_submission(db, sub_id, worker_id="w")
    db.commit()
    client.post(f"/api/v1/submissions/{sub_id}/publish", headers=alice)
    response = client.get("/api/v1/leaderboards/odometry/export.csv")
    assert response.status_code == 200 and response.headers["content-type"].startswith("text/csv")
    header, row = response.text.splitlines()
    assert header.split(",")[:7] == [
        "rank",
        "submission_id",
        "method",
        "owner",
        "setting",
        "complete",
        "t_err_pct",
    ]
    cells = row.split(",")
    assert cells[:6] == ["1", str(sub_id), "m1", "alice", "mono", "True"]
    board = client.get("/api/v1/leaderboards/odometry").json()
    assert float(cells[6]) == board["entries"][0]["metrics"]["t_err_pct"]


def test_admin_rescore_queues_only_entries_without_current_results(
    client: Any, setup: Any, broker: Any
) -> None:
    db, alice, _ = setup
    admin = token_for(db, make_user(db, "host", admin=True))
    sub_id = upload(client, alice, trajectory_archive()).json()["id"]
    score_submission(db, sub_id, worker_id="w")
    db.commit()
    broker.delete("celery")
    assert client.post("/api/v1/admin/rescore", headers=admin, json={}).json() == {"queued": []}
    forced = client.post("/api/v1/admin/rescore", headers=admin, json={"track": "odometry", "force": True})
    assert forced.json() == {"queued": [sub_id]}
    assert queued_tasks(broker) == [("scoring.score_submission", [sub_id])]
    assert client.get(f"/api/v1/submissions/{sub_id}", headers=alice).json()["status"] == "queued"


def test_quota_refusal_is_429_with_retry_after_and_is_recorded(client: Any, setup: Any, broker: Any) -> None:
    from sqlalchemy import update

    from app.models import RuleEvent, Track

    db, alice, _ = setup
    db.execute(update(Track).values(max_per_day=1, min_gap_s=None))
    db.commit()
    assert upload(client, alice, trajectory_archive()).status_code == 202
    refused = upload(client, alice, trajectory_archive())
    assert refused.status_code == 429
    assert refused.json()["error"] == "quota_exceeded"
    assert "1 submissions per 24 h" in refused.json()["detail"]
    assert 86_000 < int(refused.headers["Retry-After"]) <= 86_400
    assert refused.headers["X-Quota-Remaining-Day"] == "0"
    quota = client.get("/api/v1/tracks/odometry/quota", headers=alice).json()
    assert quota["remaining_day"] == 0 and quota["next_allowed_at"] is not None
    assert _count_submissions(db) == 1 and len(queued_tasks(broker)) == 1
    kinds = db.scalars(select(RuleEvent.kind).order_by(RuleEvent.id)).all()
    assert kinds == ["accepted", "quota_refused"]


def test_parallel_http_uploads_cannot_exceed_the_daily_limit(api_settings: Any, setup: Any) -> None:
    import threading

    from fastapi.testclient import TestClient
    from sqlalchemy import update

    from app.main import create_app
    from app.models import Track

    db, alice, _ = setup
    db.execute(update(Track).values(max_per_day=2, min_gap_s=None))
    db.commit()
    app = create_app(api_settings)
    content = trajectory_archive()
    codes: list[int] = []
    lock = threading.Lock()

    def one(i: int) -> None:
        client = TestClient(app)  # one client (and event loop portal) per thread
        code = upload(client, alice, content, method=f"m{i}").status_code
        with lock:
            codes.append(code)

    threads = [threading.Thread(target=one, args=(i,)) for i in range(6)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert sorted(codes) == [202, 202, 429, 429, 429, 429]
    assert _count_submissions(db) == 2


def test_only_an_admin_may_mark_an_upload_as_a_baseline(client: Any, setup: Any) -> None:
    _, alice, _ = setup
    response = upload(client, alice, trajectory_archive(), baseline="true")
    assert response.status_code == 403
    assert response.json() == {
        "error": "admin_required",
        "detail": "only admins can mark a submission as a baseline",
    }
