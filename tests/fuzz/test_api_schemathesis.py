"""schemathesis against the app's OpenAPI schema: every operation, anonymous and with tokens (a
user's and an admin's), positive and negative examples, over the ASGI transport in-process against
a migrated SQLite database with the tiny benchmark loaded and one scored submission. No response
may be a 5xx, every error is the JSON error shape, and nothing hangs (pytest-timeout).

The number of examples is bounded (`MAX_EXAMPLES` per operation) so that the whole run stays
within about two minutes on two cores; raise FUZZ_EXAMPLES for a longer run.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, settings

from app.core.settings import Settings
from app.main import create_app
from tests.conftest import TEST_SECRET

MAX_EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "12"))

# The schema does not depend on the database: read it from an app that never connects.
schema = schemathesis.openapi.from_dict(
    create_app(Settings(environment="test", secret_key=TEST_SECRET, data_dir=Path("/nonexistent"))).openapi()
)


@pytest.fixture(scope="module")
def fuzz_app(
    sqlite_template: Path, tmp_path_factory: pytest.TempPathFactory, redis_url: str
) -> Iterator[tuple[Any, dict[str, dict[str, str]]]]:
    """The app on its own SQLite copy (tiny benchmark, a scored published submission) and the
    headers of each kind of caller."""
    from app.core.db import Database
    from app.submissions.scoring import score_submission
    from tests.service_helpers import load_tiny, make_user, submit, token_for, trajectory_archive

    root = tmp_path_factory.mktemp("fuzz")
    path = root / "fuzz.db"
    shutil.copyfile(sqlite_template, path)
    url = f"sqlite:///{path}"
    database = Database(url)
    with database.session() as db:
        load_tiny(db, root / "bench")
        owner = make_user(db, "fuzzer")
        admin = make_user(db, "root", admin=True)
        # Hypothesis favours small ids: spare tokens take them, so that `DELETE /tokens/{id}`
        # rarely revokes the callers' own tokens and the rest of the run stays authenticated.
        for _ in range(100):
            token_for(db, owner)
        callers = {"anonymous": {}, "user": token_for(db, owner), "admin": token_for(db, admin)}
        submission = submit(db, owner, trajectory_archive())
        score_submission(db, submission.id, worker_id="fuzz")
        submission.published = True
        db.commit()
    database.dispose()
    # A Redis database nobody consumes (the conftest's claims use 1..14): tasks are sent as in
    # production, never run eagerly, and flushed afterwards.
    broker = redis_url.rsplit("/", 1)[0] + "/15"
    app = create_app(
        Settings(
            environment="test",
            secret_key=TEST_SECRET,
            data_dir=root / "data",
            database_url=url,
            broker_url=broker,
        )
    )
    yield app, callers
    app.state.database.dispose()
    app.state.queue.close()
    import redis

    client = redis.Redis.from_url(broker)
    client.flushdb()
    client.close()


@pytest.mark.timeout(600)
@schema.parametrize()
@settings(
    max_examples=MAX_EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=list(HealthCheck),
    database=None,
)
def test_no_operation_answers_5xx_or_a_non_json_error(
    case: Any, fuzz_app: tuple[Any, dict[str, dict[str, str]]]
) -> None:
    app, callers = fuzz_app
    for caller, headers in callers.items():
        response = case.call(app=app, headers=headers)
        where = f"{case.method} {case.formatted_path} as {caller}"
        assert response.status_code < 500, f"{where}: {response.status_code} {response.text[:500]}"
        if response.status_code >= 400 and response.status_code != 405:
            body = response.json()
            assert set(body) == {"error", "detail"}, f"{where}: {body}"
        assert response.headers.get("x-content-type-options") == ["nosniff"], where
