"""Request-scoped dependencies shared by every domain: settings, the DB session, the task buffer.

`get_db` is the one place a request commits: the endpoint runs, then the session commits (or rolls
back on any exception) and only after a successful commit are the buffered tasks published. An
expected error (`HTTPError`) may carry audit rows (a refused upload's rule event): they are stored
in a transaction of their own after the rollback. It is
declared with `scope="function"`, so the commit happens before the response is sent: a client never
sees 202 for a row that was not committed.

On SQLite, requests with an unsafe method (POST, PUT, PATCH, DELETE) begin with `BEGIN IMMEDIATE`
(`lock_for_write`): they are writers, SQLite serialises writers anyway, and taking the lock first
makes read-check-write sequences (quota) atomic and avoids lock-upgrade failures. GET requests read
from a WAL snapshot without blocking anyone.

Admission (`db_slot`): a process serves at most `DB_POOL_SIZE` requests that use the database at
once, as many as its pool has connections. The others wait in the event loop, holding neither a
thread nor a connection, and get 503 with `Retry-After` past `DB_WAIT_S`. Without it the thread
pool (40 threads) outnumbers the connections, threads block inside the pool while requests that
already hold a connection wait for a thread, and every client waits for the pool's timeout.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import AsyncIterator, Iterator
from contextlib import asynccontextmanager
from typing import Annotated

from fastapi import Depends, Path, Request
from sqlalchemy.orm import Session

from app.core.db import Database, lock_for_write
from app.core.errors import HTTPError
from app.core.queue import TaskBuffer, TaskQueue
from app.core.settings import Settings

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
log = logging.getLogger(__name__)


def get_settings_dep(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


def get_database(request: Request) -> Database:
    database: Database = request.app.state.database
    return database


def get_queue(request: Request) -> TaskQueue:
    queue: TaskQueue = request.app.state.queue
    return queue


class DatabaseBusy(HTTPError):
    status_code = 503
    code = "busy"


def request_slots(pool_size: int) -> asyncio.Semaphore:
    """The admission semaphore of one API process (one slot per pooled connection)."""
    return asyncio.Semaphore(pool_size)


@asynccontextmanager
async def db_slot_context(request: Request) -> AsyncIterator[None]:
    """Hold one of the process's database slots (503 `busy` after `DB_WAIT_S` of waiting)."""
    slots: asyncio.Semaphore = request.app.state.db_slots
    wait_s: float = request.app.state.settings.db_wait_s
    try:
        await asyncio.wait_for(slots.acquire(), timeout=wait_s)
    except TimeoutError:
        raise DatabaseBusy(
            f"the service is busy (every database connection was in use for {wait_s:g} s); retry shortly",
            headers={"Retry-After": str(max(1, math.ceil(wait_s / 3)))},
        ) from None
    try:
        yield
    finally:
        slots.release()


async def db_slot(request: Request) -> AsyncIterator[None]:
    """Hold a database slot for the lifetime of the request's session."""
    async with db_slot_context(request):
        yield


DbSlotDep = Annotated[None, Depends(db_slot, scope="function")]


def get_db(request: Request, _slot: DbSlotDep) -> Iterator[Session]:
    database = get_database(request)
    tasks = TaskBuffer()
    request.state.tasks = tasks
    db = database.session_factory()
    try:
        if request.method not in SAFE_METHODS:
            lock_for_write(db)
        yield db
        db.commit()
    except HTTPError as exc:
        db.rollback()
        tasks.discard()
        _persist_audit(db, exc)
        raise
    except BaseException:
        db.rollback()
        tasks.discard()
        raise
    else:
        tasks.flush(get_queue(request))
        if request.method not in SAFE_METHODS:
            # A change committed through this process shows on its next read at once (other
            # processes' micro-caches catch up within PUBLIC_CACHE_S).
            cache = getattr(request.app.state, "public_cache", None)
            if cache is not None:
                cache.clear()
    finally:
        db.close()


def apply_audit(db: Session, audit: list[object]) -> None:
    """Write an error's audit items with `db`: each an ORM row to add, or a callable that writes
    with the session (an upsert of a counter). Does not commit."""
    for item in audit:
        if callable(item):
            item(db)
        else:
            db.add(item)


def _persist_audit(db: Session, exc: HTTPError) -> None:
    """Store an expected error's audit rows in a transaction of their own (best effort)."""
    if not exc.audit:
        return
    try:
        apply_audit(db, exc.audit)
        db.commit()
    except Exception:
        db.rollback()
        log.exception("could not record the audit rows of a refused request")


SessionDep = Annotated[Session, Depends(get_db, scope="function")]
SettingsDep = Annotated[Settings, Depends(get_settings_dep)]
QueueDep = Annotated[TaskQueue, Depends(get_queue)]


def get_tasks(request: Request, db: SessionDep) -> TaskBuffer:
    """The buffer of tasks to publish after this request's commit (depends on the session)."""
    tasks: TaskBuffer = request.state.tasks
    return tasks


TasksDep = Annotated[TaskBuffer, Depends(get_tasks)]

MAX_ENTITY_ID = 2**31 - 1
"""Primary keys are 32-bit on PostgreSQL; a larger id in a URL is a 422, never a driver overflow."""

EntityId = Annotated[int, Path(ge=1, le=MAX_ENTITY_ID, description="a positive id")]
