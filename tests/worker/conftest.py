"""The worker tests use the end-to-end fixtures (fresh PostgreSQL database, private Redis database)."""

from tests.e2e.conftest import pg_url, redis_broker  # noqa: F401 - re-exported fixtures
