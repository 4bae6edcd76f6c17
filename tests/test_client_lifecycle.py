"""The CLI client's lifecycle tables and its token check (the commands themselves run against a
real server in tests/e2e/test_cli_lifecycle.py)."""

from __future__ import annotations

import pytest

from app.client import ClientConfig, format_methods, format_submissions, require_token
from app.core.errors import UserError


def test_submissions_table_shows_status_and_quota_per_track() -> None:
    rows = [
        {"id": 12, "track": "odometry", "method_name": "vio", "status": "scored", "published": True,
         "rank_value": 0.8125, "created_at": "2026-12-16T16:00:05.123456"},
        {"id": 11, "track": "mapping", "method_name": "slam", "status": "rejected", "published": False,
         "rank_value": None, "created_at": "2026-12-15T09:30:00"},
    ]  # fmt: skip
    quotas = {
        "odometry": {"remaining_day": 2, "remaining_month": 19, "remaining_rejected_day": 5,
                     "next_allowed_at": "2026-12-16T16:10:05"},
        "mapping": {"remaining_day": None, "remaining_month": None, "remaining_rejected_day": None,
                    "next_allowed_at": None},
    }  # fmt: skip
    text = format_submissions(rows, quotas).splitlines()
    assert text[0].split() == [
        "id",
        "track",
        "method",
        "status",
        "published",
        "rank",
        "value",
        "created",
        "(UTC)",
    ]
    assert text[2].split() == ["12", "odometry", "vio", "scored", "yes", "0.8125", "2026-12-16", "16:00"]
    assert text[3].split() == ["11", "mapping", "slam", "rejected", "no", "-", "2026-12-15", "09:30"]
    assert "remaining quota ('-': no limit)" in text
    quota_rows = [line.split() for line in text[text.index("remaining quota ('-': no limit)") + 3 :]]
    assert quota_rows == [
        ["odometry", "2", "19", "5", "2026-12-16", "16:10"],
        ["mapping", "-", "-", "-", "-"],
    ]
    assert format_submissions([], {}) == "no submissions yet"


def test_methods_table_and_empty_list() -> None:
    method = {"id": 3, "name": "vio", "setting": "mono+IMU", "monocular": True, "runtime_s": 0.05}
    text = format_methods(
        [{**method, "hardware": "", "paper_url": "", "code_url": "https://example.org/vio"}]
    )
    assert text.splitlines()[2].split() == [
        "3",
        "vio",
        "mono+IMU",
        "yes",
        "0.05",
        "-",
        "-",
        "https://example.org/vio",
    ]
    assert "first submission" in format_methods([])


def test_commands_that_need_a_token_say_so() -> None:
    with pytest.raises(
        UserError, match=r"`drivebench publish` needs an API token: pass --token or set DRIVEBENCH_TOKEN"
    ):
        require_token(ClientConfig("http://127.0.0.1:8000", None), "`drivebench publish`")
    require_token(ClientConfig("http://127.0.0.1:8000", "dbk_x"), "`drivebench publish`")
