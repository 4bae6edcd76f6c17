"""The generated baselines: found beside the benchmark, submitted through the REST API like any
user's submission (marked `baseline`), and published once scored.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.core.errors import UserError
from app.embedded.config import ADMIN_NAME, EmbeddedConfig, open_database
from app.embedded.first_start import State


@dataclass(frozen=True)
class Baseline:
    """A generated baseline submission: archive, track, method name and declared format."""

    archive: Path
    track: str
    method_name: str
    fmt: str = "tum"
    metadata: Mapping[str, str] = field(default_factory=dict)


#: Metadata keys of a baseline's `<method>.json` that are sent as submission form fields.
BASELINE_FORM_FIELDS = (
    "description",
    "setting",
    "monocular",
    "runtime_s",
    "hardware",
    "paper_url",
    "code_url",
)


def find_baselines(benchmark_dir: Path) -> list[Baseline]:
    """Baselines the generator wrote (`app.benchmarks.baselines`): `baselines/<track>/<method>.zip`
    beside `<method>.json` = {"method", "track", "format", "setting", "description", ...}, in a
    stable order (track, method)."""
    root = benchmark_dir / "baselines"
    if not root.is_dir():
        return []
    baselines = []
    for meta_path in sorted(root.glob("*/*.json")):
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise UserError(f"{meta_path}: line {exc.lineno}: not valid JSON ({exc.msg})") from None
        archive = meta_path.with_suffix(".zip")
        if not isinstance(meta, dict) or not archive.is_file():
            raise UserError(f"{meta_path}: expected a JSON object beside {archive.name}")
        baselines.append(
            Baseline(
                archive=archive.resolve(),
                track=str(meta.get("track") or meta_path.parent.name),
                method_name=str(meta.get("method") or meta_path.stem),
                fmt=str(meta.get("format") or "tum"),
                metadata={k: str(meta[k]) for k in BASELINE_FORM_FIELDS if meta.get(k) is not None},
            )
        )
    return baselines


class BaselinePublisher:
    """Submits the generated baselines through the REST API (as any user would, marked `baseline`)
    and publishes each once it is scored, so the leaderboards show them. Progress is kept in
    `state.json` (`baselines`: key → submission id, `baselines_done`: ids published or given up),
    so a restart finishes what an interrupted first start began and never submits twice."""

    def __init__(
        self, config: EmbeddedConfig, state: State, out: Callable[[str], None], *, token: str | None = None
    ) -> None:
        self.config = config
        self.state = state
        self.out = out
        self._token = token

    @property
    def submitted(self) -> dict[str, int]:
        return {str(k): int(v) for k, v in dict(self.state.data.get("baselines", {})).items()}

    @property
    def done_ids(self) -> set[int]:
        return {int(i) for i in self.state.data.get("baselines_done", [])}

    @property
    def pending(self) -> list[int]:
        return sorted(set(self.submitted.values()) - self.done_ids)

    @property
    def finished(self) -> bool:
        return self.state.done("baselines_submitted") and not self.pending

    def _client(self) -> Any:
        from app.client import ClientConfig, DrivebenchClient

        if self._token is None:
            # Not the admin's printed token (never stored): a short-lived one for this job.
            from app.accounts.service import create_token, get_user_by_name

            with open_database(self.config) as database, database.session() as db:
                admin = get_user_by_name(db, ADMIN_NAME)
                self._token = create_token(db, admin, "drivebench-serve-baselines", lifetime_days=1).plaintext
        return DrivebenchClient(ClientConfig(server=self.config.url, token=self._token))

    def submit_all(self) -> None:
        if self.state.done("baselines_submitted"):
            return
        baselines = find_baselines(self.config.benchmark_dir)
        submitted = self.submitted
        todo = [b for b in baselines if f"{b.track}:{b.method_name}" not in submitted]
        if todo:
            with self._client() as client:
                for baseline in todo:
                    body = client.submit(
                        baseline.archive,
                        track=baseline.track,
                        method_name=baseline.method_name,
                        fmt=baseline.fmt,
                        metadata={**baseline.metadata, "baseline": "true"},
                    )
                    submitted[f"{baseline.track}:{baseline.method_name}"] = int(body["id"])
                    self.state.mark("baselines", submitted)
                    what = f"baseline {baseline.method_name} on {baseline.track}"
                    self.out(f"submitted {what} (submission {body['id']})")
        self.state.mark("baselines_submitted")

    def publish_scored(self) -> None:
        """Publish the pending baselines that are scored; give up on those that cannot be."""
        pending = self.pending
        if not pending:
            return
        done = self.done_ids
        with self._client() as client:
            for submission_id in pending:
                status = str(client.status(submission_id).get("status"))
                if status == "scored":
                    client.publish(submission_id)
                    self.out(f"baseline submission {submission_id} scored and published")
                elif status in ("rejected", "failed", "cancelled", "withdrawn"):
                    self.out(f"baseline submission {submission_id} ended {status}; not published")
                else:
                    continue
                done.add(submission_id)
                self.state.mark("baselines_done", sorted(done))
