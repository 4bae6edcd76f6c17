"""Over the API: uploads refused for their content (422 invalid archive, 413 too large) are charged
to the rejected quota although their request rolls back; past it, uploads get 429 + Retry-After."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from app.models import RuleEvent, Submission, Track
from tests.service_helpers import load_tiny, make_user, token_for, trajectory_archive, upload, zip_archive


def test_bad_archives_use_up_the_rejected_quota_then_every_upload_is_refused_with_retry_after(
    client: Any, db: Session, tmp_path: Path
) -> None:
    load_tiny(db, tmp_path / "bench")
    db.execute(update(Track).values(max_rejected_per_day=2, min_gap_s=None))
    db.commit()
    alice = token_for(db, make_user(db, "alice"))
    bob = token_for(db, make_user(db, "bob"))

    not_a_zip = upload(client, alice, b"this is not a zip file")
    assert not_a_zip.status_code == 422 and not_a_zip.json()["error"] == "invalid_archive"
    assert client.get("/api/v1/tracks/odometry/quota", headers=alice).json()["remaining_rejected_day"] == 1
    slip = upload(client, alice, zip_archive({"../evil.txt": "x"}))
    assert slip.status_code == 422 and slip.json()["error"] == "invalid_archive"

    refused = upload(client, alice, trajectory_archive())  # a good archive, but the quota is used up
    assert refused.status_code == 429, refused.text
    assert refused.json()["error"] == "quota_exceeded"
    assert "2 rejected uploads per 24 h" in refused.json()["detail"]
    assert 86_390 <= int(refused.headers["Retry-After"]) <= 86_400
    quota = client.get("/api/v1/tracks/odometry/quota", headers=alice).json()
    assert quota["remaining_rejected_day"] == 0 and quota["next_allowed_at"] is not None

    db.rollback()
    kinds = db.scalars(select(RuleEvent.kind).order_by(RuleEvent.id)).all()
    assert [k for k in kinds if k in ("upload_refused", "quota_refused")] == [
        "upload_refused",
        "upload_refused",
        "quota_refused",
    ]
    assert db.scalars(select(Submission)).all() == []  # nothing of the refused requests was kept
    assert upload(client, bob, trajectory_archive()).status_code == 202  # another user is not affected
