"""Per-process state of a worker: its database, created where it is used (never at import)."""

from __future__ import annotations

import os
import threading

from app.core.db import Database
from app.core.settings import Settings


class ProcessDatabase:
    """The worker process's database: created on first use in the process that uses it.

    `worker_process_init` makes every freshly forked pool process forget the parent's engine, so a
    child never uses a connection inherited through fork; the pid check covers pools that never send
    that signal (solo, threads).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._database: Database | None = None
        self._pid: int | None = None

    def get(self, settings: Settings) -> Database:
        with self._lock:
            stale = self._pid != os.getpid()
            if self._database is None or stale or self._database.url != settings.database_url:
                self._database = Database.from_settings(settings)
                self._pid = os.getpid()
            return self._database

    def forget(self) -> None:
        """Drop the reference without disposing: after fork the parent still owns those connections."""
        with self._lock:
            self._database = None
            self._pid = None

    def reset(self) -> None:
        """Dispose of this process's engine (worker shutdown, tests)."""
        with self._lock:
            if self._database is not None and self._pid == os.getpid():
                self._database.dispose()
            self._database = None
            self._pid = None


process_database = ProcessDatabase()
