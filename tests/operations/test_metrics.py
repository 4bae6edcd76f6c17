"""`GET /-/metrics`: request counts by route template, refusals by cause, and database state."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import update
from sqlalchemy.orm import Session

from app.accounts.service import ACCOUNT_FREE_FAILURES
from app.models import Track
from tests.e2e.test_observability import value
from tests.service_helpers import load_tiny, make_user, token_for, trajectory_archive, upload

Samples = dict[tuple[str, frozenset[tuple[str, str]]], float]


def scrape(client: Any) -> Samples:
    import re

    from tests.e2e.test_observability import SAMPLE

    response = client.get("/-/metrics")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/plain")
    samples: Samples = {}
    for line in response.text.splitlines():
        match = SAMPLE.match(line)
        if match and not line.startswith("#"):
            labels = frozenset(re.findall(r'(\w+)="([^"]*)"', match["labels"] or ""))
            samples[(match["name"], labels)] = float(match["value"])
    return samples


def test_requests_are_counted_by_route_template_and_unknown_paths_share_one_label(client: Any) -> None:
    route = "/api/v1/submissions/{submission_id}"
    before = scrape(client)
    for submission_id in (101, 102, 103):
        assert client.get(f"/api/v1/submissions/{submission_id}").status_code == 404  # none, or private
    assert client.get("/no/such/path/12345").status_code == 404
    after = scrape(client)

    def delta(name: str, **labels: str) -> float:
        return value(after, name, **labels) - value(before, name, **labels)

    assert delta("drivebench_http_requests_total", method="GET", route=route, status="404") == 3
    assert delta("drivebench_http_request_duration_seconds_count", method="GET", route=route) == 3
    assert delta("drivebench_http_requests_total", method="GET", route="<unmatched>", status="404") == 1
    assert not any("12345" in dict(labels).get("route", "") for _name, labels in after)


def test_the_metrics_path_leaves_slash_metrics_to_the_pages(client: Any) -> None:
    # /metrics is the metric-definitions page (HTML); the Prometheus text lives at /-/metrics.
    page = client.get("/metrics")
    assert page.status_code == 200
    assert page.headers["content-type"].startswith("text/html")
    assert "# TYPE drivebench_" not in page.text
    assert "# TYPE drivebench_" in client.get("/-/metrics").text


def test_quota_refusals_and_login_throttling_are_counted_and_state_is_read_from_the_database(
    client: Any, db: Session, tmp_path: Path
) -> None:
    load_tiny(db, tmp_path / "bench")
    alice = token_for(db, make_user(db, "alice"))
    make_user(db, "bob")
    db.execute(update(Track).values(max_per_day=1, min_gap_s=None))
    db.commit()
    before = scrape(client)
    assert upload(client, alice, trajectory_archive()).status_code == 202
    assert upload(client, alice, trajectory_archive()).status_code == 429
    # After ACCOUNT_FREE_FAILURES refusals the account waits (1 s, 2 s, ...) before the next attempt.
    for _ in range(ACCOUNT_FREE_FAILURES):
        client.post("/api/v1/tokens", json={"name": "t", "login": "bob", "password": "wrong"})
    throttled = client.post("/api/v1/tokens", json={"name": "t", "login": "bob", "password": "wrong"})
    assert throttled.status_code == 429
    after = scrape(client)

    def delta(name: str, **labels: str) -> float:
        return value(after, name, **labels) - value(before, name, **labels)

    assert delta("drivebench_quota_refusals_total", route="/api/v1/submissions") == 1
    assert delta("drivebench_login_throttled_total", route="/api/v1/tokens") == 1
    assert delta("drivebench_submission_transitions_total", from_status="new", to_status="queued") == 1
    # State gauges come from the database itself at scrape time.
    assert value(after, "drivebench_database_up") == 1
    assert value(after, "drivebench_submissions", track="odometry", status="queued") == 1
    assert value(after, "drivebench_queue_depth") == 1
    assert value(after, "drivebench_queue_oldest_age_seconds") >= 0
    assert value(after, "drivebench_workers_alive") == 0


def test_sweeper_actions_are_counted_resent_requeued_and_failed(
    db: Session, database: Any, tmp_path: Path
) -> None:
    from datetime import timedelta

    from prometheus_client import REGISTRY

    from app.core.settings import Settings
    from app.models import Submission, utcnow
    from app.operations import events
    from tests.service_helpers import submit
    from worker.sweeper import sweep_once

    events.install()  # what the sweeper's main() does: re-queues are counted where they commit
    load_tiny(db, tmp_path / "bench")
    alice = make_user(db, "alice")
    stale, expired, exhausted = (submit(db, alice, trajectory_archive(), method=f"m{i}") for i in range(3))
    long_ago = utcnow() - timedelta(hours=1)
    db.execute(update(Submission).where(Submission.id == stale.id).values(last_sent_at=long_ago))
    for row, attempts in ((expired, 1), (exhausted, 3)):
        db.execute(
            update(Submission)
            .where(Submission.id == row.id)
            .values(status="running", attempts=attempts, lease_expires_at=long_ago, worker_id="w@gone/1/t#0")
        )
    db.commit()

    def actions(action: str) -> float:
        return REGISTRY.get_sample_value("drivebench_sweeper_actions_total", {"action": action}) or 0.0

    before = {a: actions(a) for a in ("resent", "requeued", "failed")}
    sent: list[int] = []
    report = sweep_once(database, Settings(database_url=database.url, max_attempts=3), sent.append)
    assert sorted(report.resent) == sorted([stale.id, expired.id]) and report.failed == (exhausted.id,)
    assert {a: actions(a) - before[a] for a in before} == {"resent": 2, "requeued": 1, "failed": 1}
