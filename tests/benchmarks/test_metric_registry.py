"""The metric registry (`app.benchmarks.metrics`) is the one declaration of every metric: the
leaderboard's columns, the flat aggregate scoring stores, the ranking direction and the CLI's
table all come from it, and no other module spells a metric key."""

from __future__ import annotations

import ast
import math
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.benchmarks.kinds import TrackKind
from app.benchmarks.metrics import (
    COLUMNS,
    METRICS,
    POOLED,
    POOLED_STRICT,
    RANK_METRICS,
    RECALL_THRESHOLDS,
    SESSION_COLUMNS,
    TRACKS,
    Better,
    lookup,
    stored_value,
)
from app.benchmarks.naming import session_to_filename
from app.benchmarks.spec import TrackSpec
from app.client import PREFERRED_COLUMNS, format_status
from app.leaderboard.service import column_reads, leaderboard, session_leaderboard
from app.models import BenchmarkSession
from app.submissions.repository import SubmissionRepository
from app.submissions.scoring import score_submission
from tests.service_helpers import (
    TEST_SESSIONS,
    estimate_text,
    load_tiny,
    make_user,
    submit,
    trajectory_archive,
    zip_archive,
)

ROOT = Path(__file__).resolve().parents[2]
REGISTRY = ROOT / "app" / "benchmarks" / "metrics.py"


def test_every_column_of_every_track_is_a_registered_metric_with_its_unit_and_direction() -> None:
    for kind in TrackKind:
        for column in COLUMNS[kind]:
            metric = METRICS[column.key]
            assert (column.unit, column.better, column.path) == (metric.unit, metric.better, metric.stored)
        for column in SESSION_COLUMNS[kind]:
            metric = METRICS[column.key]
            assert (column.label, column.unit, column.better) == (metric.label, metric.unit, metric.better)
            assert column.path == metric.session
        assert len({c.key for c in COLUMNS[kind]}) == len(COLUMNS[kind])


def test_every_stored_metric_lives_in_a_field_that_scoring_writes() -> None:
    for kind, track in TRACKS.items():
        fields = {f.key for f in track.aggregate}
        for column in track.columns:
            assert column.path[0] in fields, f"{kind}: {column.key} is read from a field never written"
        for field in track.aggregate:
            if field.source is not None and field.key in METRICS:
                assert METRICS[field.key].stored == (field.key,)
                assert METRICS[field.key].source == field.source


@pytest.mark.parametrize("kind", list(TrackKind))
def test_ranking_direction_and_defaults_come_from_the_registry(kind: TrackKind) -> None:
    track = TRACKS[kind]
    assert TrackSpec.model_validate({"name": "t", "kind": kind.value}).rank_by == track.rank_by
    for key in track.rankable:
        spec = TrackSpec.model_validate({"name": "t", "kind": kind.value, "rank_by": key})
        assert spec.higher_is_better is METRICS[key].higher_is_better is RANK_METRICS[key]
        assert key in {c.key for c in track.columns}, f"{kind} ranks by {key}, which it does not show"
        assert track.session_rank_key(key) in {c.key for c in track.session_columns}
    assert METRICS["t_err_pct"].better is Better.LOWER and METRICS["n_tp_per_m"].better is Better.HIGHER


def test_the_recall_columns_are_the_scorers_thresholds() -> None:
    from app.scoring.placerec import RECALL_THRESHOLDS as SCORER_THRESHOLDS

    assert RECALL_THRESHOLDS == SCORER_THRESHOLDS
    assert [c.label for c in COLUMNS[TrackKind.PLACE_RECOGNITION] if c.key.startswith("recall_")] == [
        "recall (0.25 m, 2°)",
        "recall (0.5 m, 5°)",
        "recall (5 m, 10°)",
    ]


def test_lookup_follows_keys_and_indices_and_gives_none_where_a_step_is_missing() -> None:
    data = {"a": {"b": [1.5, 2.5]}, "c": None}
    assert lookup(data, ("a", "b", 1)) == 2.5
    assert [lookup(data, p) for p in (("a", "b", 2), ("a", "x"), ("c", "d"), ("a", 0), ("a", "b", -1))] == [
        None
    ] * 5


def test_the_cli_table_shows_the_registry_columns_first() -> None:
    for kind in TrackKind:
        for column in SESSION_COLUMNS[kind]:
            assert ".".join(str(s) for s in column.path) in PREFERRED_COLUMNS
    session = {"n_fp": 1.0, "zz": 3, "n_tp_per_m": 0.5, "n_p": 7}
    text = format_status({"id": 1, "status": "scored", "results": {"sessions": {"S": session}}})
    assert text.splitlines()[2].split() == ["session", "n_tp_per_m", "n_p", "n_fp", "zz"]


def _metric_key_literals(path: Path, keys: set[str], root: Path = ROOT) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    # Names of the stored error-series arrays (`storage.store_arrays({...})`, or the dict a
    # `*series*` function builds for it) are not metrics, although one of them is spelt like the
    # rotation-ATE metric.
    array_dicts = [
        arg
        for call in ast.walk(tree)
        if isinstance(call, ast.Call) and getattr(call.func, "attr", None) == "store_arrays"
        for arg in call.args
        if isinstance(arg, ast.Dict)
    ] + [
        node.value
        for function in ast.walk(tree)
        if isinstance(function, ast.FunctionDef) and "series" in function.name
        for node in ast.walk(function)
        if isinstance(node, ast.Return) and isinstance(node.value, ast.Dict)
    ]
    array_names = {id(key) for array_dict in array_dicts for key in array_dict.keys}
    return [
        f"{path.relative_to(root).as_posix()}:{node.lineno}: {node.value!r}"
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and node.value in keys
        and id(node) not in array_names
    ]


def test_no_module_outside_the_registry_spells_a_metric_key() -> None:
    # The scorer (`app/scoring`) defines the §9 JSON of `evaluate`/`placerec`, whose names the
    # registry's `source`/`session` paths point into; its readers (the plots and the evaluate
    # command) read that JSON, not the leaderboard's metrics.
    scorer_json = ("app/scoring/", "app/plots/", "app/commands/")
    keys = set(METRICS) | {f.key for t in TRACKS.values() for f in t.aggregate}
    offenders = [
        hit
        for path in sorted([*(ROOT / "app").rglob("*.py"), *(ROOT / "worker").rglob("*.py")])
        if path != REGISTRY and not path.relative_to(ROOT).as_posix().startswith(scorer_json)
        for hit in _metric_key_literals(path, keys)
    ]
    assert offenders == []


def test_the_key_scan_sees_a_metric_key_but_not_an_array_name(tmp_path: Path) -> None:
    module = tmp_path / "probe.py"
    module.write_text(
        'x = {"t_err_pct": 1}\nstorage.store_arrays(db, {"ate_rot_deg": a}, kind="series")\n',
        encoding="utf-8",
    )
    assert _metric_key_literals(module, {"t_err_pct", "ate_rot_deg"}, tmp_path) == ["probe.py:1: 't_err_pct'"]


# ---- through scoring and the leaderboard ---------------------------------------------------------


@pytest.fixture
def scored(db: Session, tmp_path: Path) -> dict[str, int]:
    """One published, scored submission per track of the tiny benchmark (track name → id)."""
    load_tiny(db, tmp_path / "bench")
    user = make_user(db)
    localizations = zip_archive(
        {
            session_to_filename(name): "\n".join(estimate_text(i + 1, scale=1.0).splitlines()[::10])
            for i, name in enumerate(TEST_SESSIONS)
        }
    )
    archives = {
        "odometry": trajectory_archive(),
        "mapping": trajectory_archive(),
        "place-recognition": localizations,
    }
    ids = {}
    for track, content in archives.items():
        sub = submit(db, user, content, track=track, method=f"m-{track}")
        assert score_submission(db, sub.id, worker_id="w").action == "scored"
        sub.published = True
        ids[track] = int(sub.id)
    db.commit()
    return ids


def _sources(kind: TrackKind, metrics: dict[str, Any]) -> dict[str, Any]:
    """The pooled results a stored aggregate keeps, under the registry's source roots."""
    if kind is TrackKind.PLACE_RECOGNITION:
        return {"paper": metrics[POOLED], "strict": metrics[POOLED_STRICT]}
    return {"pooled": metrics[POOLED]}


def test_scoring_stores_the_registry_fields_and_the_boards_show_the_registry_columns(
    db: Session, scored: dict[str, int]
) -> None:
    repo = SubmissionRepository(db)
    for track_name, submission_id in scored.items():
        kind = TrackKind(track_name)
        aggregate = repo.latest_aggregate(submission_id)
        assert aggregate is not None
        metrics = dict(aggregate.metrics)
        assert list(metrics) == [f.key for f in TRACKS[kind].aggregate]
        for field in TRACKS[kind].aggregate:
            if field.source is not None:
                assert metrics[field.key] == lookup(_sources(kind, metrics), field.source), field.key
        for column in COLUMNS[kind]:
            value = column.value(metrics)
            assert isinstance(value, float | int) and math.isfinite(value), (track_name, column.key)
        assert aggregate.rank_value == stored_value(metrics, TRACKS[kind].rank_by)

        board = leaderboard(db, track_name)
        assert board["columns"] == column_reads(COLUMNS[kind])
        assert board["higher_is_better"] is METRICS[board["rank_by"]].higher_is_better
        (entry,) = board["entries"]
        assert entry["metrics"] == {c.key: c.value(metrics) for c in COLUMNS[kind]}

        session = TEST_SESSIONS[0]
        session_id = db.scalars(select(BenchmarkSession.id).where(BenchmarkSession.name == session)).one()
        per_session = session_leaderboard(db, track_name, session)
        assert per_session["columns"] == column_reads(SESSION_COLUMNS[kind])
        assert per_session["rank_by"] == TRACKS[kind].session_rank_key(board["rank_by"])
        assert per_session["higher_is_better"] is METRICS[per_session["rank_by"]].higher_is_better
        row = next(
            r
            for r in repo.session_results(submission_id, aggregate.gt_version_id, aggregate.scorer_version)
            if r.session_id == session_id
        )
        (entry,) = per_session["entries"]
        assert entry["metrics"] == {
            c.key: lookup(row.metrics, METRICS[c.key].session) for c in SESSION_COLUMNS[kind]
        }
        assert all(isinstance(v, float | int) for v in entry["metrics"].values()), entry["metrics"]


# ---- the documentation -----------------------------------------------------------------------------

DOC = ROOT / "docs" / "metrics-leaderboard.md"
BEGIN, END = "<!-- registry:begin -->", "<!-- registry:end -->"


def registry_markdown() -> str:
    """The registry as the tables of docs/metrics-leaderboard.md (between its markers)."""
    lines: list[str] = []
    for kind, track in TRACKS.items():
        others = ", ".join(f"`{k}`" for k in track.rankable[1:])
        lines += [
            "",
            f"### {kind.value}",
            "",
            f"Ranked by `{track.rank_by}` unless the track sets `rank_by` (one of {others}).",
            "",
            "| column | label | unit | better | definition |",
            "| --- | --- | --- | --- | --- |",
        ]
        for column in track.columns:
            metric = METRICS[column.key]
            unit = column.unit or "–"
            lines.append(
                f"| `{column.key}` | {column.label} | {unit} | {column.better.value} | {metric.definition} |"
            )
        session_keys = ", ".join(f"`{c.key}`" for c in track.session_columns)
        rank = f"`{track.session_rank_by}`" if track.session_rank_by else "the track's own ranking metric"
        lines += ["", f"Per session: {session_keys}; ranked by {rank}."]
    shown = {c.key for t in TRACKS.values() for c in t.columns}
    lines += [
        "",
        "### Stored beside the columns",
        "",
        "| key | label | unit | definition |",
        "| --- | --- | --- | --- |",
        *(
            f"| `{m.key}` | {m.label} | {m.unit or '–'} | {m.definition} |"
            for m in METRICS.values()
            if m.key not in shown
        ),
        "",
    ]
    return "\n".join(lines)


def test_the_leaderboard_metrics_page_shows_the_registry() -> None:
    text = DOC.read_text(encoding="utf-8")
    documented = text.split(BEGIN, 1)[1].split(END, 1)[0]
    assert documented == registry_markdown(), (
        f"docs/metrics-leaderboard.md is out of date; put this between its markers:\n{registry_markdown()}"
    )
