"""The submission and method views (`app.submissions.views`) that the API and the pages render:
the visible-method rule is a query over all of a method's submissions, and the list of my
submissions costs the same number of SQL statements however many rows it holds."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import event
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from app.core.queue import TaskBuffer
from app.models import Submission
from app.submissions import service, views
from app.submissions.exceptions import SubmissionNotFound
from app.submissions.scoring import score_submission
from app.submissions.service import request_rescore
from tests.service_helpers import (
    TEST_SESSIONS,
    load_tiny,
    make_user,
    submit,
    token_for,
    trajectory_archive,
)


@contextmanager
def counting_statements() -> Iterator[list[str]]:
    """Every SQL statement any engine sends while the block runs."""
    statements: list[str] = []

    def count(conn: Any, cursor: Any, statement: str, *args: Any) -> None:
        statements.append(statement)

    event.listen(Engine, "before_cursor_execute", count)
    try:
        yield statements
    finally:
        event.remove(Engine, "before_cursor_execute", count)


def _copies(db: Session, template: Submission, n: int, method_id: int) -> None:
    """`n` more submissions of the template's owner and track under another method (rows only:
    what matters here is how many there are, not their files)."""
    db.add_all(
        Submission(
            user_id=template.user_id,
            method_id=method_id,
            track_id=template.track_id,
            status=template.status,
            format=template.format,
            archive_file_id=template.archive_file_id,
            archive_filename=template.archive_filename,
            manifest=dict(template.manifest),
            created_at=template.created_at,
        )
        for _ in range(n)
    )
    db.commit()


def test_a_method_whose_only_published_entry_is_older_than_the_newest_200_is_visible(
    client: Any, tiny: Session
) -> None:
    db = tiny
    owner = make_user(db, "owner")
    old = submit(db, owner, trajectory_archive(), method="old-method")
    assert score_submission(db, old.id, worker_id="w").action == "scored"
    old.published = True
    db.commit()
    newer = submit(db, owner, trajectory_archive(), method="busy-method")
    _copies(db, newer, 200, newer.method_id)

    assert client.get(f"/api/v1/methods/{old.method_id}").json()["name"] == "old-method"
    private = client.get(f"/api/v1/methods/{newer.method_id}")
    assert private.status_code == 404 and private.json()["error"] == "method_not_found"
    old.anonymous = True  # an anonymous entry does not reveal its method either
    db.commit()
    assert client.get(f"/api/v1/methods/{old.method_id}").status_code == 404
    owner_view = client.get(f"/api/v1/methods/{old.method_id}", headers=token_for(db, owner))
    assert owner_view.status_code == 200


def _list_mine(client: Any, headers: dict[str, str]) -> tuple[list[dict[str, Any]], int]:
    with counting_statements() as statements:
        response = client.get("/api/v1/submissions", headers=headers)
    assert response.status_code == 200, response.text
    return response.json(), len(statements)


def test_my_submissions_cost_the_same_statements_for_two_rows_and_for_eight(
    client: Any, tiny: Session
) -> None:
    db = tiny
    user = make_user(db, "alice")
    headers = token_for(db, user)
    ids = []
    for i in range(8):
        sub = submit(db, user, trajectory_archive(scale=1.01 + 0.01 * i), method=f"method-{i}")
        if i % 2 == 0:  # half of them scored (with results), half still queued
            assert score_submission(db, sub.id, worker_id="w").action == "scored"
            db.commit()
        ids.append(sub.id)
        if i == 1:
            two, statements_for_two = _list_mine(client, headers)
    eight, statements_for_eight = _list_mine(client, headers)

    assert [row["id"] for row in two] == ids[1::-1] and [row["id"] for row in eight] == ids[::-1]
    assert statements_for_eight == statements_for_two
    by_id = {row["id"]: row for row in eight}
    for i, sub_id in enumerate(ids):
        row = by_id[sub_id]
        assert row["method_name"] == f"method-{i}" and row["track"] == "odometry"
        assert (row["status"], row["complete"] is not None, row["rank_value"] is not None) == (
            ("scored", True, True) if i % 2 == 0 else ("queued", False, False)
        )


def test_my_submissions_show_the_results_of_the_current_versions_else_the_latest(
    tiny: Session, tmp_path: Path
) -> None:
    db = tiny
    user = make_user(db)
    rescored, kept = (submit(db, user, trajectory_archive(scale=s), method=f"m{s}") for s in (1.02, 1.04))
    for sub in (rescored, kept):
        assert score_submission(db, sub.id, worker_id="w").action == "scored"
        db.commit()
    before = {row.id: row.rank_value for row in views.my_submissions(db, user)}
    load_tiny(db, tmp_path / "bench2", gt_phase=0.02)  # ground truth version 2
    assert request_rescore(db, TaskBuffer()) == [rescored.id, kept.id]
    db.commit()
    assert score_submission(db, rescored.id, worker_id="w").action == "scored"
    db.commit()

    rows = {row.id: row for row in views.my_submissions(db, user)}
    for sub in (rescored, kept):
        aggregate, _ = service.results_of(db, sub)
        assert aggregate is not None and rows[sub.id].rank_value == aggregate.rank_value
    assert rows[kept.id].rank_value == before[kept.id] and rows[kept.id].status == "queued"
    assert rows[rescored.id].rank_value != before[rescored.id]  # the version-2 numbers
    with pytest.raises(dataclasses.FrozenInstanceError):
        rows[kept.id].rank_value = 0.0  # type: ignore[misc]


def test_the_submission_view_names_the_owner_of_an_anonymous_entry_only_to_who_may_manage_it(
    tiny: Session,
) -> None:
    db = tiny
    owner, stranger, admin = (
        make_user(db, "owner"),
        make_user(db, "stranger"),
        make_user(db, "root", admin=True),
    )
    sub = submit(db, owner, trajectory_archive(), anonymous=True)
    assert score_submission(db, sub.id, worker_id="w").action == "scored"
    db.commit()
    with pytest.raises(SubmissionNotFound):  # private until published, to anyone else
        views.submission_view(db, sub.id, stranger)
    views.publish_submission(db, sub.id, owner)
    db.commit()

    seen = {
        who: views.submission_view(db, sub.id, user) for who, user in (("owner", owner), ("admin", admin))
    }
    seen["stranger"] = views.submission_view(db, sub.id, stranger)
    seen["anyone"] = views.submission_view(db, sub.id, None)
    assert {who: (v.owner, v.can_manage) for who, v in seen.items()} == {
        "owner": ("owner", True),
        "admin": ("owner", True),
        "stranger": (None, False),
        "anyone": (None, False),
    }
    view = seen["anyone"]
    assert view.results is not None and sorted(view.results.sessions) == sorted(TEST_SESSIONS)
    assert view.history == () and view.method_id == sub.method_id
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.owner = "owner"  # type: ignore[misc]
