"""First start: migrations, the demo benchmark, the admin account. `state.json` records the
steps done, so a restart never redoes them.
"""

from __future__ import annotations

import json
import secrets
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from app.embedded.config import ADMIN_EMAIL, ADMIN_NAME, DEMO_PRESET, EmbeddedConfig, open_database
from app.embedded.supervisor import run_step


class State:
    """`state.json`: the first-start steps already done, so that a restart never repeats them."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.data: dict[str, Any] = {}
        if path.is_file():
            self.data = json.loads(path.read_text(encoding="utf-8"))

    def done(self, step: str) -> bool:
        return bool(self.data.get(step))

    def mark(self, step: str, value: Any = True) -> None:
        self.data[step] = value
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.data, indent=2, sort_keys=True), encoding="utf-8")
        tmp.replace(self.path)


def first_start(
    config: EmbeddedConfig, env: Mapping[str, str], state: State, out: Callable[[str], None]
) -> dict[str, str] | None:
    """Steps before the processes start. Returns the admin credentials when created now."""
    log = config.log_dir / "setup.log"
    out("applying database migrations")
    run_step(config, env, ["db", "upgrade"], log=log)
    if not state.done("benchmark_generated"):
        out(f"generating the demo benchmark in {config.benchmark_dir}")
        run_step(
            config, env, ["dataset", "generate", str(config.benchmark_dir), "--preset", DEMO_PRESET], log=log
        )
        state.mark("benchmark_generated")
    if not state.done("benchmark_loaded"):
        out("loading the benchmark into the database")
        run_step(config, env, ["dataset", "load", str(config.benchmark_dir)], log=log)
        state.mark("benchmark_loaded")
    credentials = None
    if not state.done("admin_created"):
        # In this process, not through `drivebench user create`: a password on a command line is
        # visible to every local user in the process list.
        password = secrets.token_urlsafe(18)
        with open_database(config) as database, database.session() as db:
            from app.accounts.service import create_token, create_user

            admin = create_user(db, ADMIN_NAME, ADMIN_EMAIL, password, admin=True)
            # Expires like any token (DESIGN §6); `drivebench token create admin` makes a new one.
            from app.core.settings import Settings

            lifetime_days = Settings().token_lifetime_days  # TOKEN_LIFETIME_DAYS, as for any token
            token = create_token(db, admin, "drivebench-serve", lifetime_days=lifetime_days).plaintext
        state.mark("admin_created")
        credentials = {"user": ADMIN_NAME, "password": password, "token": token}
    return credentials


def mark_restored(data_dir: Path) -> None:
    """After `drivebench db restore --data-dir`: the first-start steps are in the restored database
    (benchmark, admin, baselines), so `serve` on this folder must not do them again."""
    state = State(data_dir / "state.json")
    for step in ("benchmark_generated", "benchmark_loaded", "admin_created", "baselines_submitted"):
        state.mark(step)
