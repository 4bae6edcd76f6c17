"""The worker's import order (celery_app → tasks → sweeper → app) seen from a fresh interpreter: the
sweeper process builds no worker Celery app, only the API's queue client, and sends with it."""

from __future__ import annotations

import base64
import json
import os
import subprocess
import sys
from pathlib import Path

from tests.e2e.procs import ROOT

# Counts every Celery app constructed in the child, by the name it is given (`main`).
COUNT_CELERY_APPS = (
    "import json, celery\n"
    "created = []\n"
    "_init = celery.Celery.__init__\n"
    "def _counting_init(self, main=None, *args, **kwargs):\n"
    "    created.append(main)\n"
    "    _init(self, main, *args, **kwargs)\n"
    "celery.Celery.__init__ = _counting_init\n"
)


def _run(code: str, tmp_path: Path) -> dict[str, object]:
    env = {
        **os.environ,
        "DATABASE_URL": f"sqlite:///{tmp_path / 'drivebench.db'}",
        "BROKER_URL": f"filesystem://localhost{tmp_path / 'broker'}",
        "DATA_DIR": str(tmp_path),
    }
    result = subprocess.run(
        [sys.executable, "-c", COUNT_CELERY_APPS + code],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    report: dict[str, object] = json.loads(result.stdout.strip().splitlines()[-1])
    return report


def test_importing_the_sweeper_builds_no_celery_app_and_imports_no_task_module(tmp_path: Path) -> None:
    report = _run(
        "import sys\n"
        "import worker.sweeper\n"
        "modules = sorted(m for m in sys.modules if m.startswith('worker'))\n"
        "print(json.dumps({'created': created, 'modules': modules}))\n",
        tmp_path,
    )
    assert report == {"created": [], "modules": ["worker", "worker.sweeper"]}


def test_the_sweeper_process_sends_with_the_queue_client_and_builds_no_second_app(tmp_path: Path) -> None:
    # main() as `drivebench sweeper --once` runs it, with the pass replaced by one send of id 7.
    report = _run(
        "import sys\n"
        "import worker.sweeper as sweeper\n"
        "def one_send(database, settings, send, **kwargs):\n"
        "    send(7)\n"
        "    return 0\n"
        "sweeper.run_loop = one_send\n"
        "code = sweeper.main(['--once'])\n"
        "imported = 'worker.celery_app' in sys.modules\n"
        "print(json.dumps({'code': code, 'created': created, 'celery_app_imported': imported}))\n",
        tmp_path,
    )
    assert report == {"code": 0, "created": ["drivebench-client"], "celery_app_imported": False}
    messages = list((tmp_path / "broker" / "queue").iterdir())
    assert len(messages) == 1
    body = json.loads(messages[0].read_text(encoding="utf-8"))
    assert body["headers"]["task"] == "scoring.score_submission"
    assert json.loads(base64.b64decode(body["body"]))[0] == [7]


def test_importing_the_worker_app_builds_exactly_one_celery_app(tmp_path: Path) -> None:
    report = _run(
        "import worker.celery_app\nprint(json.dumps({'created': created}))\n",
        tmp_path,
    )
    assert report == {"created": ["drivebench"]}
