"""The migrations build exactly the ORM's schema, on SQLite and PostgreSQL, and are reversible."""

from __future__ import annotations

from sqlalchemy import inspect

from app.core import migrations
from app.core.db import create_db_engine
from app.models import Base


def test_migrated_schema_matches_the_models_with_no_differences(db_url: str) -> None:
    engine = create_db_engine(db_url)
    try:
        with engine.connect() as conn:
            assert migrations.current_revision(conn) is not None
            assert migrations.schema_differences(conn) == []
            assert set(inspect(conn).get_table_names()) == set(Base.metadata.tables) | {"alembic_version"}
    finally:
        engine.dispose()


def test_downgrade_to_base_removes_every_table_and_upgrade_restores_them(db_url: str) -> None:
    migrations.downgrade(db_url, "base")
    engine = create_db_engine(db_url)
    try:
        assert set(inspect(engine).get_table_names()) <= {"alembic_version"}
        engine.dispose()
        migrations.upgrade(db_url)
        with engine.connect() as conn:
            assert migrations.schema_differences(conn) == []
    finally:
        engine.dispose()


def test_schema_comparison_detects_a_table_the_migrations_do_not_create(db_url: str) -> None:
    engine = create_db_engine(db_url)
    try:
        with engine.begin() as conn:
            conn.exec_driver_sql("DROP TABLE rule_events")
            diffs = migrations.schema_differences(conn)
        added = [(d[0], d[1].name) for d in diffs if isinstance(d, tuple) and d[0] == "add_table"]
        assert added == [("add_table", "rule_events")]
    finally:
        engine.dispose()
