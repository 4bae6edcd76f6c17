"""`drivebench db upgrade | dataset load | user create | token create | rescore` on a real database."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import create_engine, inspect, select

from app.cli import main
from app.core.settings import get_settings
from tests.service_helpers import write_tiny_benchmark


@pytest.fixture
def env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, broker_url: str) -> str:
    url = f"sqlite:///{tmp_path / 'cli.db'}"
    monkeypatch.setenv("DATABASE_URL", url)
    monkeypatch.setenv("BROKER_URL", broker_url)
    get_settings.cache_clear()
    yield url  # type: ignore[misc]
    get_settings.cache_clear()


def test_admin_commands_set_up_a_working_service(
    env: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["db", "upgrade"]) == 0
    assert capsys.readouterr().out.strip() == "database at revision 0008_rank_confidence"
    engine = create_engine(env)
    assert "submissions" in inspect(engine).get_table_names()
    bench = write_tiny_benchmark(tmp_path / "bench")
    assert main(["dataset", "load", str(bench)]) == 0
    out = capsys.readouterr().out.strip()
    assert out == (
        "benchmark 'tiny' created: 3 sessions (3 with ground truth), 3 tracks; ground truth version 1 (new)"
    )
    assert main(["dataset", "load", str(bench)]) == 0
    assert capsys.readouterr().out.strip().endswith("ground truth version 1 (unchanged)")
    assert (
        main(["user", "create", "root", "--email", "root@x.org", "--password", "long-password", "--admin"])
        == 0
    )
    assert capsys.readouterr().out.strip() == "created admin root <root@x.org>"
    assert main(["token", "create", "root"]) == 0
    token = capsys.readouterr().out.strip().splitlines()[-1]
    assert token.startswith("dbk_")
    from app.accounts.service import authenticate_token
    from app.core.db import Database

    database = Database(env)
    with database.session() as db:
        assert authenticate_token(db, token).name == "root"
        from app.models import User

        assert db.scalars(select(User.role)).all() == ["admin"]
    database.dispose()
    assert main(["rescore", "--all"]) == 0
    assert capsys.readouterr().out.strip() == "queued 0 submission(s) for re-scoring; 0 task(s) sent"
    engine.dispose()


def test_bad_input_is_one_error_line_and_exit_2(env: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["db", "upgrade"]) == 0
    capsys.readouterr()
    assert main(["user", "create", "a", "--email", "a@x.org", "--password", "long-password"]) == 2
    assert capsys.readouterr().err.strip() == (
        "error: user name 'a': use 2-64 letters, digits, '_', '.' or '-'"
    )
    assert main(["token", "create", "nobody"]) == 2
    assert capsys.readouterr().err.strip() == "error: no user 'nobody'"
    assert main(["rescore"]) == 2
    assert capsys.readouterr().err.strip() == "error: rescore: give --track T or --all"


def test_rescore_after_a_ground_truth_change_sends_one_task_per_entry(
    env: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], broker: object
) -> None:
    from app.core.db import Database
    from app.submissions.scoring import score_submission
    from tests.service_helpers import make_user, queued_tasks, submit, trajectory_archive

    assert main(["db", "upgrade"]) == 0
    assert main(["dataset", "load", str(write_tiny_benchmark(tmp_path / "v1"))]) == 0
    database = Database(env)
    with database.session() as db:
        sub_id = submit(db, make_user(db), trajectory_archive()).id
    with database.session() as db:
        assert score_submission(db, sub_id, worker_id="w").action == "scored"
    database.dispose()
    capsys.readouterr()
    assert main(["dataset", "load", str(write_tiny_benchmark(tmp_path / "v2", gt_phase=0.03))]) == 0
    assert capsys.readouterr().out.strip().endswith("ground truth version 2 (new)")
    assert main(["rescore", "--track", "odometry"]) == 0
    assert capsys.readouterr().out.strip() == "queued 1 submission(s) for re-scoring; 1 task(s) sent"
    assert queued_tasks(broker) == [("scoring.score_submission", [sub_id])]


@pytest.mark.parametrize("days", ["0", "-1", "ten", "99999"])
def test_token_create_refuses_a_lifetime_outside_1_to_36500_days(
    env: str, days: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["token", "create", "root", "--days", days])
    assert exit_info.value.code == 2
    assert "argument --days" in capsys.readouterr().err


def test_rescore_all_and_force_never_requeue_a_rejected_upload_nor_charge_the_quota(
    env: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], broker: object
) -> None:
    from app.benchmarks.naming import session_to_filename
    from app.core.db import Database
    from app.models import Submission
    from app.submissions.scoring import score_submission
    from app.submissions.service import quota_for
    from tests.service_helpers import (
        TEST_SESSIONS,
        estimate_text,
        make_user,
        queued_tasks,
        submit,
        trajectory_archive,
        zip_archive,
    )

    assert main(["db", "upgrade"]) == 0
    assert main(["dataset", "load", str(write_tiny_benchmark(tmp_path / "v1"))]) == 0
    bad = zip_archive(
        {
            session_to_filename(TEST_SESSIONS[0]): estimate_text(1),
            session_to_filename(TEST_SESSIONS[1]): "garbage\n",
        }
    )
    database = Database(env)
    with database.session() as db:
        user = make_user(db)
        good_id = submit(db, user, trajectory_archive(), method="good").id
        bad_id = submit(db, user, bad, method="bad").id
    with database.session() as db:
        assert score_submission(db, good_id, worker_id="w").action == "scored"
        assert score_submission(db, bad_id, worker_id="w").action == "rejected"
    capsys.readouterr()
    for _ in range(2):
        assert main(["rescore", "--all"]) == 0
        assert capsys.readouterr().out.strip() == "queued 0 submission(s) for re-scoring; 0 task(s) sent"
    assert main(["rescore", "--track", "odometry", "--force"]) == 0
    assert capsys.readouterr().out.strip() == "queued 1 submission(s) for re-scoring; 1 task(s) sent"
    assert queued_tasks(broker) == [("scoring.score_submission", [good_id])]
    with database.session() as db:
        statuses = {row.id: row.status for row in db.execute(select(Submission.id, Submission.status))}
        assert statuses == {good_id: "queued", bad_id: "rejected"}
        quota = quota_for(db, db.merge(user), "odometry")
        # Two uploads: one counts against the normal quota, one against the rejected quota.
        assert (quota.remaining_day, quota.remaining_rejected_day) == (49, 19)
    database.dispose()
