"""Settings come from the environment; defaults live under DATA_DIR; weak secrets are refused."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from app.core.settings import DEFAULT_SECRET_KEY, Environment, Settings, get_settings


def test_defaults_put_the_sqlite_database_and_broker_under_the_data_dir(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path)
    assert settings.database_url == f"sqlite:///{tmp_path.resolve() / 'drivebench.db'}"
    assert settings.broker_url == f"filesystem://localhost{tmp_path.resolve() / 'broker'}"
    assert settings.is_sqlite
    assert settings.environment is Environment.DEVELOPMENT


def test_environment_variables_override_defaults(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DATABASE_URL", "postgresql://u@db/x")
    monkeypatch.setenv("BROKER_URL", "redis://r:6379/0")
    monkeypatch.setenv("MAX_UPLOAD_BYTES", "1234")
    settings = Settings()
    assert (settings.database_url, settings.broker_url, settings.max_upload_bytes) == (
        "postgresql://u@db/x",
        "redis://r:6379/0",
        1234,
    )
    assert not settings.is_sqlite


@pytest.mark.parametrize("environment", ["production", "test"])
def test_default_or_short_secret_key_is_refused_outside_development(environment: str) -> None:
    with pytest.raises(ValidationError, match="SECRET_KEY must be a random string"):
        Settings(environment=environment, secret_key=DEFAULT_SECRET_KEY)
    with pytest.raises(ValidationError, match="SECRET_KEY"):
        Settings(environment=environment, secret_key="short")
    assert Settings(environment=environment, secret_key="x" * 40).secret_key == "x" * 40


def test_get_settings_is_cached_until_cleared(monkeypatch: pytest.MonkeyPatch) -> None:
    get_settings.cache_clear()
    monkeypatch.setenv("MAX_ATTEMPTS", "7")
    first = get_settings()
    monkeypatch.setenv("MAX_ATTEMPTS", "9")
    assert get_settings() is first and first.max_attempts == 7
    get_settings.cache_clear()
    assert get_settings().max_attempts == 9
    get_settings.cache_clear()
