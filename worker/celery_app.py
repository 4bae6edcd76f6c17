"""The Celery application of the scoring workers, configured from `app.core.settings`.

Run a worker with `python -m celery -A worker.celery_app worker` (what `drivebench worker` does).

Configuration follows Celery's guidance for long, idempotent tasks (STYLE.md):
- `task_acks_late` + `task_reject_on_worker_lost`: a message is acknowledged only after the task
  finished, so a worker that dies mid-task leaves it to be redelivered. Safe because the task is
  idempotent (it re-reads the submission row and acts only on its state).
- `worker_prefetch_multiplier = 1`: a worker holds at most one message per pool process, so a long
  task never keeps others waiting behind it on a busy worker.
- soft time limit < hard time limit (`TASK_TIME_LIMIT_S`) < hard time limit + lease < broker
  visibility timeout: the task is interrupted (soft), then killed (hard); the renewable lease
  (`LEASE_S`, renewed every `LEASE_HEARTBEAT_S` by the task's heartbeat thread, see
  `worker.heartbeat`) lives on after a kill for at most one lease, then the sweeper re-queues the
  submission; and Redis never redelivers a message whose task may still run or hold a live lease.
  The lease is separate from the time limits: a long scoring keeps its lease by renewing it, and
  a dead worker loses it within `LEASE_S` instead of the whole time limit.
- A lost broker is waited for as long as it is away (`broker_connection_max_retries` None unless
  `BROKER_CONNECTION_MAX_RETRIES` is set): with Celery's default budget (100 tries, about 48
  minutes) a worker exits with "Unrecoverable error: OperationalError" during a long Redis
  outage, and nothing scores until someone restarts it. When the broker is back the worker
  reconnects within one retry interval (at most 30 s) and the sweeper re-sends what the outage lost.
- JSON only: a task message is `["scoring.score_submission", [submission_id]]`; nothing pickled.
- No database engine at import: `worker_process_init` creates one per pool process (a forked
  child must never reuse its parent's connections); `worker_process_shutdown` disposes of it.

Embedded transport (`drivebench serve`): `BROKER_URL=filesystem://localhost/ABS/DIR` uses kombu's filesystem
transport with its message, control and processed folders under DIR (see `broker_transport_options`).
Its limitations, from kombu 5.7's source: messages are files taken by an atomic rename, so each is
delivered once; unacknowledged messages live only in the consuming worker's memory (restored to the
folder on a clean shutdown, lost on `kill -9`), which is why the sweeper re-sends queued work whose
message is gone; there is no visibility timeout; fanout (remote control, `inspect ping`) works
through the shared control folder but only at the polling interval.
"""

from __future__ import annotations

import logging
from typing import Any

from celery import Celery
from celery.signals import worker_process_init, worker_process_shutdown

from app.core.broker import filesystem_transport_options
from app.core.queue import SWEEP_SUBMISSIONS_TASK
from app.core.settings import Settings, get_settings
from worker import observability, tasks
from worker.runtime import process_database

logger = logging.getLogger(__name__)


def time_limits_s(settings: Settings) -> tuple[float, float, float]:
    """(soft time limit, hard time limit, broker visibility timeout) in seconds.

    The hard limit is `TASK_TIME_LIMIT_S`; the soft limit leaves the task a tenth of it (at most
    60 s) to stop cleanly; Redis's visibility timeout is twice the hard limit plus the lease, so
    soft < hard < hard + lease < visibility always holds (module docstring).
    """
    hard = settings.task_time_limit_s
    soft = hard - min(60.0, hard / 10.0)
    visibility = 2.0 * (hard + settings.lease_s)
    return soft, hard, visibility


def broker_transport_options(settings: Settings) -> dict[str, Any]:
    """Transport options for `settings.broker_url`; the filesystem ones are shared with the API's
    sender (`app.core.broker.filesystem_transport_options`)."""
    filesystem = filesystem_transport_options(settings.broker_url)
    if filesystem is not None:
        return filesystem
    _soft, _hard, visibility = time_limits_s(settings)
    return {"visibility_timeout": visibility}


def celery_config(settings: Settings) -> dict[str, Any]:
    """The complete Celery configuration for `settings` (pure: no connection is made)."""
    soft, hard, _visibility = time_limits_s(settings)
    # Often enough to resend a lost message about `queued_resend_s` after it was sent, and to find
    # an expired lease within half a lease of its expiry.
    sweep_interval_s = max(1.0, min(60.0, settings.queued_resend_s / 2.0, settings.lease_s / 2.0))
    return {
        "broker_url": settings.broker_url,
        "broker_transport_options": broker_transport_options(settings),
        "broker_connection_retry_on_startup": True,
        "broker_connection_retry": True,
        # None: retry for as long as the broker is away (module docstring).
        "broker_connection_max_retries": settings.broker_connection_max_retries,
        "task_serializer": "json",
        "result_serializer": "json",
        "accept_content": ["json"],
        "event_serializer": "json",
        # Results live in the database; a result backend would be a second source of truth.
        "task_ignore_result": True,
        "result_backend": None,
        "task_acks_late": True,
        "task_reject_on_worker_lost": True,
        "worker_prefetch_multiplier": 1,
        "worker_max_memory_per_child": settings.worker_max_memory_mib * 1024,  # KiB; recycle after the task
        "worker_cancel_long_running_tasks_on_connection_loss": True,
        "task_soft_time_limit": soft,
        "task_time_limit": hard,
        # Task events (and `task_send_sent_event` on the senders) let Flower follow tasks live.
        "worker_send_task_events": True,
        "task_send_sent_event": True,
        "worker_hijack_root_logger": False,
        "beat_schedule": {
            "sweep-submissions": {"task": SWEEP_SUBMISSIONS_TASK, "schedule": sweep_interval_s},
        },
    }


def create_celery_app(settings: Settings | None = None) -> Celery:
    """A configured Celery app; registers the tasks of `worker.tasks`."""
    settings = settings or get_settings()
    celery = Celery("drivebench", set_as_current=False)
    celery.conf.update(celery_config(settings))
    celery.conf.drivebench_settings = settings
    tasks.register_tasks(celery)
    return celery


@worker_process_init.connect
def _forget_inherited_database(**_kwargs: Any) -> None:
    process_database.forget()


@worker_process_shutdown.connect
def _dispose_process_database(**_kwargs: Any) -> None:
    process_database.reset()


app = create_celery_app()
__all__ = ["app", "observability"]  # observability: signal handlers, connected on import
