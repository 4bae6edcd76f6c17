"""Boards shown in another order than the ranking: the database sorts and cuts the page (SQLite and
PostgreSQL alike), entries without a value last in either order, ties in rank order, every entry
keeping its rank; a bad `sort` or `order` names itself and the allowed values."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.leaderboard.exceptions import BadBoardQuery
from app.leaderboard.service import leaderboard, session_leaderboard
from app.models import LeaderboardEntry, LeaderboardSessionEntry, Method
from app.submissions.scoring import score_submission
from tests.leaderboard.fabricate import fabricate_entries
from tests.service_helpers import TEST_SESSIONS, load_tiny, make_user, submit, trajectory_archive

FIXED = {"method": "method_name", "setting": "setting", "runtime": "runtime_s", "date": "created_at"}


@pytest.fixture
def board(db: Session, tmp_path: Path) -> Session:
    """60 fabricated entries with the awkward cases: metric values that order differently as text
    (9 < 10 < 100), negatives, absent keys and JSON nulls, equal values, mixed-case names, empty
    settings and methods without a runtime."""
    load_tiny(db, tmp_path / "bench")
    ids = fabricate_entries(db, "odometry", 60, users=4)
    entries = {e.submission_id: e for e in db.scalars(select(LeaderboardEntry))}
    special = {0: 100.0, 1: 9.0, 2: 10.0, 3: -2.5, 4: None, 5: 10.0}
    for i, submission_id in enumerate(ids):
        columns = dict(entries[submission_id].columns)
        if i in special:
            columns["ate_rmse_m"] = special[i]
        if i % 7 == 0:
            columns.pop("r_err_deg_per_m")  # absent, not null
        entries[submission_id].columns = columns
    methods = list(db.scalars(select(Method).order_by(Method.id)))
    for j, method in enumerate(methods):
        method.name = ("Zeta", "alpha", "Beta", "gamma", "_under", "Ärger")[j % 6] + f"-{j:02d}"
        method.runtime_s = None if j % 3 == 0 else float((j * 7) % 5)
        if j % 5 == 0:
            method.setting = ""
    db.commit()
    return db


def _reference(entries: list[dict[str, Any]], key: str, descending: bool) -> list[int]:
    """The expected order, computed in Python from the whole ranked board."""

    def value(e: dict[str, Any]) -> Any:
        raw = e.get(FIXED[key]) if key in FIXED else e["metrics"].get(key)
        return raw.lower() if isinstance(raw, str) else raw

    ranked = sorted(entries, key=lambda e: e["rank"])
    present = [e for e in ranked if value(e) not in (None, "")]
    missing = [e for e in ranked if value(e) in (None, "")]
    present.sort(key=value, reverse=descending)  # stable: equal values keep the rank order
    return [e["submission_id"] for e in present + missing]


KEYS = ["rank", "method", "setting", "runtime", "date", "t_err_pct", "r_err_deg_per_m", "ate_rmse_m", "rte_m"]


@pytest.mark.parametrize("key", KEYS)
@pytest.mark.parametrize("order", ["asc", "desc"])
def test_pages_in_any_order_equal_a_python_sort_of_the_whole_board_and_keep_the_ranks(
    board: Session, key: str, order: str
) -> None:
    whole = leaderboard(board, "odometry")["entries"]
    rank_of = {e["submission_id"]: e["rank"] for e in whole}
    pages = [
        leaderboard(board, "odometry", sort=key, order=order, limit=25, offset=offset)
        for offset in (0, 25, 50)
    ]
    assert [len(p["entries"]) for p in pages] == [25, 25, 10]
    assert {(p["sort"], p["order"], p["total"]) for p in pages} == {(key, order, 60)}
    shown = [e for p in pages for e in p["entries"]]
    expected = (
        [e["submission_id"] for e in sorted(whole, key=lambda e: e["rank"], reverse=order == "desc")]
        if key == "rank"
        else _reference(whole, key, order == "desc")
    )
    assert [e["submission_id"] for e in shown] == expected
    assert all(e["rank"] == rank_of[e["submission_id"]] for e in shown)


def test_numbers_sort_as_numbers_and_missing_values_come_last_in_both_orders(board: Session) -> None:
    def values(order: str) -> list[Any]:
        entries = leaderboard(board, "odometry", sort="ate_rmse_m", order=order)["entries"]
        return [e["metrics"]["ate_rmse_m"] for e in entries]

    ascending, descending = values("asc"), values("desc")
    assert ascending[0] == -2.5 and ascending[-1] is None
    assert descending[:4] == [100.0, 10.0, 10.0, 9.0] and descending[-1] is None
    assert ascending.count(None) == descending.count(None) == 1
    runtimes = [
        e["runtime_s"] for e in leaderboard(board, "odometry", sort="runtime", order="desc")["entries"]
    ]
    assert runtimes[0] == 4.0 and runtimes[-1] is None


def test_the_default_order_is_better_first_for_a_metric_and_newest_first_for_the_date(board: Session) -> None:
    assert leaderboard(board, "odometry", sort="t_err_pct", limit=1)["order"] == "asc"  # lower is better
    assert leaderboard(board, "odometry", sort="coverage", limit=1)["order"] == "desc"  # higher is better
    assert leaderboard(board, "odometry", sort="date", limit=1)["order"] == "desc"
    assert leaderboard(board, "odometry", sort="method", limit=1)["order"] == "asc"
    assert leaderboard(board, "odometry", limit=1)["sort"] == "rank"


def test_a_setting_filter_sorts_within_the_setting_with_ranks_of_the_filtered_board(board: Session) -> None:
    ranked = leaderboard(board, "odometry", setting="mono")["entries"]
    by_runtime = leaderboard(board, "odometry", setting="mono", sort="runtime", limit=100)["entries"]
    assert sorted(e["rank"] for e in by_runtime) == list(range(1, len(ranked) + 1))
    assert [e["submission_id"] for e in by_runtime] == _reference(ranked, "runtime", False)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sort": "nope"}, r"sort='nope' is not a column of track 'odometry' \(allowed: rank, method, "),
        ({"sort": "rank", "order": "up"}, r"order='up' is not an order \(allowed: asc, desc\)"),
    ],
)
def test_a_bad_sort_or_order_names_itself_and_the_allowed_values(
    board: Session, kwargs: dict[str, Any], message: str
) -> None:
    with pytest.raises(BadBoardQuery, match=message) as raised:
        leaderboard(board, "odometry", **kwargs)
    if "sort" in kwargs and kwargs["sort"] == "nope":
        assert "t_err_pct" in str(raised.value) and "ate_rmse_m" in str(raised.value)


def test_session_boards_sort_by_their_own_columns_in_the_database(db: Session, tmp_path: Path) -> None:
    load_tiny(db, tmp_path / "bench")
    users = [make_user(db, name) for name in ("ann", "bob", "cyd")]
    for user, runtime in zip(users, (3.0, None, 1.0), strict=True):
        sub = submit(db, user, trajectory_archive(), method=f"m-{user.name}", runtime_s=runtime)
        assert score_submission(db, sub.id, worker_id="w").action == "scored"
        sub.published = True
    db.commit()
    session = TEST_SESSIONS[0]
    # Give the session rows (of every session) distinct values of one column, one of them null.
    rows = db.scalars(select(LeaderboardSessionEntry).order_by(LeaderboardSessionEntry.submission_id))
    values = iter([0.3, None, 0.1, 0.2, 0.5, 0.4] * 4)
    for row in rows:
        row.columns = {**row.columns, "ate_rmse_m": next(values)}
    db.commit()
    whole = session_leaderboard(db, "odometry", session)["entries"]
    for key in ("ate_rmse_m", "runtime", "method"):
        for order in ("asc", "desc"):
            page = session_leaderboard(db, "odometry", session, sort=key, order=order, limit=2)
            rest = session_leaderboard(db, "odometry", session, sort=key, order=order, limit=2, offset=2)
            shown = page["entries"] + rest["entries"]
            assert [e["submission_id"] for e in shown] == _reference(whole, key, order == "desc"), (
                key,
                order,
            )
            assert {e["submission_id"]: e["rank"] for e in shown} == {
                e["submission_id"]: e["rank"] for e in whole
            }
    with pytest.raises(BadBoardQuery, match=r"not a column of track 'odometry', session .*allowed: rank"):
        session_leaderboard(db, "odometry", session, sort="nope")
