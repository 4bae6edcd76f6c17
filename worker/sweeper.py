"""The sweeper: nothing submitted is ever lost (DESIGN.md §6).

One pass (`sweep_once`), in its own committed unit of work:
- a `queued` submission whose message was never sent, or sent too long ago without being claimed
  (`QUEUED_RESEND_S`), is sent again;
- a `running` submission whose lease expired (its worker died or hung) is put back to `queued` and
  sent again, or, after `MAX_ATTEMPTS` claims, marked `failed` with the reason: a system fault,
  never counted against the user's quota.
The database work is `app.submissions.service.requeue_lost`; tasks are sent only after it committed,
and a duplicate message is harmless because the scoring task is idempotent.

Runs as the Celery beat task `submissions.sweep` (see `worker.celery_app`) and as a plain loop:
`python -m worker.sweeper [--interval S] [--once]` (what `drivebench sweeper` runs).
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from app.core.db import Database
from app.core.observability import count_sweep
from app.core.queue import SCORE_SUBMISSION_TASK, TaskQueue
from app.core.settings import Settings, get_settings
from app.operations.events import setup_process_logs

logger = logging.getLogger("worker.sweeper")

SendTask = Callable[[int], None]


@dataclass(frozen=True)
class SweepReport:
    """What one pass did: submission ids whose task was sent again (stale `queued` ones and expired
    `running` ones put back to `queued`), ids marked `failed`, and sends that raised (those rows
    stay `queued` with a fresh `last_sent_at`, so a later pass sends them again)."""

    resent: tuple[int, ...] = ()
    failed: tuple[int, ...] = ()
    send_errors: tuple[int, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "resent": list(self.resent),
            "failed": list(self.failed),
            "send_errors": list(self.send_errors),
        }

    @property
    def empty(self) -> bool:
        return not (self.resent or self.failed or self.send_errors)


def sweep_once(
    database: Database, settings: Settings, send: SendTask, *, now: datetime | None = None
) -> SweepReport:
    """One sweeper pass; see the module docstring. `send(submission_id)` publishes a scoring task."""
    from app.submissions import service

    now = now or datetime.now(UTC)
    with database.session() as db:
        outcome = service.requeue_lost(db, now, settings=settings)
    # Committed: only now may the messages go out (a worker must find the row in its new state).
    send_errors = []
    for submission_id in outcome.resend:
        try:
            send(submission_id)
        except Exception:
            logger.exception("could not send submission %s; a later pass re-sends it", submission_id)
            send_errors.append(submission_id)
    report = SweepReport(
        resent=tuple(outcome.resend), failed=tuple(outcome.failed), send_errors=tuple(send_errors)
    )
    if not report.empty:
        logger.info("sweep: %s", report.to_dict())
    count_sweep(resent=len(report.resent), failed=len(report.failed), send_errors=len(report.send_errors))
    return report


def run_loop(
    database: Database,
    settings: Settings,
    send: SendTask,
    *,
    interval_s: float,
    stop: threading.Event,
    once: bool = False,
) -> int:
    """Sweep every `interval_s` until `stop` is set. A failing pass is logged and the loop goes on:
    the sweeper is the recovery path, so a database hiccup must not take it down."""
    while not stop.is_set():
        try:
            sweep_once(database, settings, send)
        except Exception:
            logger.exception("sweeper pass failed; retrying in %.1f s", interval_s)
            if once:
                return 1
        if once:
            return 0
        stop.wait(interval_s)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="drivebench sweeper", description=__doc__.split("\n\n")[0])
    parser.add_argument("--interval", type=float, default=30.0, help="seconds between passes")
    parser.add_argument("--once", action="store_true", help="run one pass and exit")
    args = parser.parse_args(argv)
    if args.interval <= 0:
        parser.error(f"--interval {args.interval}: must be positive")
    setup_process_logs(get_settings(), "sweeper")

    settings = get_settings()
    # The API's queue client, not the worker app: the sweeper only sends (worker imports run
    # celery_app → tasks → sweeper, never back), and building the worker app here would be a second one.
    queue = TaskQueue(settings.broker_url)
    database = Database(settings.database_url, echo=settings.sql_echo)
    stop = threading.Event()

    def request_stop(_signum: int, _frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, request_stop)
    signal.signal(signal.SIGINT, request_stop)

    def send(submission_id: int) -> None:
        queue.send(SCORE_SUBMISSION_TASK, [submission_id])

    logger.info(
        "sweeper started (every %.1f s, lease %.0f s, %d attempts)",
        args.interval,
        settings.lease_s,
        settings.max_attempts,
    )
    try:
        return run_loop(database, settings, send, interval_s=args.interval, stop=stop, once=args.once)
    finally:
        database.dispose()
        queue.close()


if __name__ == "__main__":
    sys.exit(main())
