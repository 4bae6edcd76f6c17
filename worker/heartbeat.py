"""The scoring task's lease heartbeat: a background thread that renews the lease while it scores.

The lease (`LEASE_S`, 60 s by default) is short so that a worker killed mid-task (SIGKILL, the OOM
killer, a lost host) gives its submission up within about a minute: the sweeper re-queues it once
the lease expired. A live worker keeps it by renewing it every `LEASE_HEARTBEAT_S` (15 s), each
renewal a short transaction of its own through `app.submissions.lifecycle.renew_lease`. The thread
stops when scoring ends (the `with` block exits), when the worker no longer holds the lease (the
write step then writes nothing either), or with its process: a killed worker renews nothing.
A failed renewal (the database briefly down) is logged and tried again at the next beat; two
beats fit in one lease, so one failure does not lose it.
"""

from __future__ import annotations

import logging
import threading
from datetime import UTC, datetime
from types import TracebackType

from app.core.db import Database
from app.core.settings import Settings
from app.submissions import lifecycle

logger = logging.getLogger(__name__)


class LeaseHeartbeat:
    """`with LeaseHeartbeat(database, submission_id, worker_id, settings): score(...)`."""

    def __init__(self, database: Database, submission_id: int, worker_id: str, settings: Settings) -> None:
        self.database = database
        self.submission_id = submission_id
        self.worker_id = worker_id
        self.settings = settings
        self.renewals = 0
        self.lost = False
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._run, name=f"lease-heartbeat-{submission_id}", daemon=True
        )

    def __enter__(self) -> LeaseHeartbeat:
        self._thread.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self._stop.set()
        # A renewal in flight finishes on its own (daemon thread); scoring does not wait for it
        # longer than one beat.
        self._thread.join(timeout=self.settings.lease_heartbeat_s)

    def _run(self) -> None:
        while not self._stop.wait(self.settings.lease_heartbeat_s):
            try:
                with self.database.session(write=True) as db:
                    held = lifecycle.renew_lease(
                        db, self.submission_id, self.worker_id, datetime.now(UTC), self.settings
                    )
            except Exception:
                logger.warning(
                    "could not renew the lease of submission %s; trying again in %.0f s",
                    self.submission_id,
                    self.settings.lease_heartbeat_s,
                    exc_info=True,
                )
                continue
            if not held:
                self.lost = True
                logger.warning(
                    "submission %s is no longer held by %s; its results will not be written",
                    self.submission_id,
                    self.worker_id,
                )
                return
            self.renewals += 1
