"""Alembic environment: runs migrations on the database of DATABASE_URL (or a connection handed in).

Tests and `drivebench db upgrade` pass `config.attributes["connection"]` or the `sqlalchemy.url`
option; the `alembic` command falls back to the process settings. SQLite uses batch mode (ALTER via
table copy); types are compared so that autogenerate sees column type drift.
"""

from __future__ import annotations

import logging.config

from alembic import context
from sqlalchemy import Connection

from app.core.db import create_db_engine
from app.models import Base

config = context.config
if config.config_file_name is not None and config.attributes.get("configure_logging", True):
    logging.config.fileConfig(config.config_file_name, disable_existing_loggers=False)

target_metadata = Base.metadata


def _url() -> str:
    url = config.get_main_option("sqlalchemy.url")
    if url:
        return url
    from app.core.settings import get_settings

    return get_settings().database_url


def _run(connection: Connection) -> None:
    context.configure(
        connection=connection,
        target_metadata=target_metadata,
        render_as_batch=connection.dialect.name == "sqlite",
        compare_type=True,
        # SQLite can roll DDL back too (app.core.db lets SQLAlchemy emit BEGIN): a failed
        # migration leaves the schema as it was, on both backends.
        transactional_ddl=True,
    )
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_offline() -> None:
    context.configure(
        url=_url(),
        target_metadata=target_metadata,
        literal_binds=True,
        render_as_batch=_url().startswith("sqlite"),
    )
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _run(connection)
        return
    engine = create_db_engine(_url())
    try:
        with engine.connect() as conn:
            _run(conn)
    finally:
        engine.dispose()


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
