"""The board page's rank confidence (interval beside the ranking number, the tie mark and its
legend), the mapping board's robustness figure, the CSV's interval columns and the metrics page's
definitions."""

from __future__ import annotations

import csv
import io
import re
from typing import Any

from sqlalchemy import update
from sqlalchemy.orm import Session

from app.models import SessionResult
from app.submissions.scoring import score_submission
from tests.pages.conftest import parse_strict
from tests.service_helpers import make_user, submit, trajectory_archive


def _scored(db: Session, method: str, track: str, scale: float) -> int:
    sub = submit(
        db, make_user(db, f"u-{method}"), trajectory_archive(scale=scale), method=method, track=track
    )
    assert score_submission(db, sub.id, worker_id="w").action == "scored"
    sub.published = True
    db.commit()
    return int(sub.id)


def _entries(web: Any, track: str) -> list[dict[str, Any]]:
    entries: list[dict[str, Any]] = web.get(f"/api/v1/leaderboards/{track}").json()["entries"]
    return entries


def test_the_board_shows_the_interval_beside_the_ranking_number_and_the_tie_mark(
    web: Any, tiny: Session
) -> None:
    # Identical estimates: identical intervals, so the second is tied with the first.
    _scored(tiny, "first", "mapping", 1.01)
    _scored(tiny, "twin", "mapping", 1.01)
    entries = _entries(web, "mapping")
    assert [e["tied_with_above"] for e in entries] == [False, True]
    low, high = entries[0]["ci_low"], entries[0]["ci_high"]
    assert low is not None and high is not None and low < high
    html = web.get("/leaderboards/mapping").text
    parse_strict(html)
    assert html.count('class="ci"') == 2
    assert html.count('<abbr class="tied"') == 1
    assert 'title="statistically tied with the entry ranked directly above' in html
    assert "Rank confidence: beside mean ATE RMSE" in html
    assert " style=" not in html


def test_the_mapping_board_draws_the_robustness_curves_with_a_table_alternative(
    web: Any, tiny: Session
) -> None:
    for i, scale in enumerate((1.01, 1.2, 1.5)):
        _scored(tiny, f"m{i}", "mapping", scale)
    entries = _entries(web, "mapping")
    html = web.get("/leaderboards/mapping").text
    parse_strict(html)
    figure = html.split('<section class="robustness"', 1)[1].split("</section>", 1)[0]
    assert figure.count("<polyline") == 3
    assert 'role="img"' in figure and "<title" in figure and "<desc" in figure
    assert "ATE RMSE threshold (m)" in figure and "fraction of sessions below" in figure
    rows = re.findall(r"<tr><td>(\d+)</td><th scope=\"row\">([^<]+)</th>", figure)
    assert rows == [(str(e["rank"]), e["method_name"]) for e in entries]
    # The table's AUC is the board's robustness AUC column.
    auc = [e["metrics"]["robustness_auc"] for e in entries]
    assert all(a is not None for a in auc)
    assert " style=" not in figure and "<script" not in figure
    assert '<section class="robustness"' not in web.get("/leaderboards/odometry").text


def test_the_csv_export_carries_the_interval_and_the_tie_mark(web: Any, tiny: Session) -> None:
    _scored(tiny, "first", "odometry", 1.01)
    _scored(tiny, "twin", "odometry", 1.01)
    text = web.get("/api/v1/leaderboards/odometry/export.csv").text
    rows = list(csv.DictReader(io.StringIO(text)))
    entries = _entries(web, "odometry")
    assert [float(r["ci_low"]) for r in rows] == [e["ci_low"] for e in entries]
    assert [float(r["ci_high"]) for r in rows] == [e["ci_high"] for e in entries]
    assert [r["tied_with_above"] for r in rows] == ["False", "True"]


def test_the_api_schema_documents_the_rank_confidence_fields(web: Any) -> None:
    schema = web.get("/api/openapi.json").json()["components"]["schemas"]["LeaderboardEntry"]
    for field in ("ci_low", "ci_high", "ci_note", "tied_with_above"):
        assert schema["properties"][field]["description"], field


def test_the_metrics_page_defines_rank_confidence_and_the_robustness_auc(web: Any) -> None:
    html = web.get("/metrics").text
    assert "Rank confidence" in html and "B = 2000 replicates, seed 20181012" in html
    assert "Statistically tied" in html and "not" in html and "significance test" in html
    assert "Robustness AUC" in html


def _placerec(db: Session) -> int:
    from app.benchmarks.naming import session_to_filename
    from tests.service_helpers import TEST_SESSIONS, estimate_text, zip_archive

    content = zip_archive(
        {
            session_to_filename(name): "\n".join(estimate_text(i + 1, scale=1.0).splitlines()[::20])
            for i, name in enumerate(TEST_SESSIONS)
        }
    )
    sub = submit(db, make_user(db, "pr"), content, method="pr", track="place-recognition")
    assert score_submission(db, sub.id, worker_id="w").action == "scored"
    sub.published = True
    db.commit()
    return int(sub.id)


def test_place_recognition_names_each_session_as_its_mapping_to_test_pair(web: Any, tiny: Session) -> None:
    from tests.service_helpers import MAPPING_SESSION, TEST_SESSIONS

    submission_id = _placerec(tiny)
    board = web.get("/api/v1/leaderboards/place-recognition").json()
    assert board["sessions"] == [
        {"name": name, "mapping_session": MAPPING_SESSION, "label": f"{MAPPING_SESSION} → {name}"}
        for name in TEST_SESSIONS
    ]
    assert [c["key"] for c in board["columns"]][3:6] == ["n_p", "n_fp", "n_tp"]
    assert board["entries"][0]["metrics"]["n_tp"] == 20.0
    html = web.get("/leaderboards/place-recognition").text
    parse_strict(html)
    for name in TEST_SESSIONS:
        href = f'<a href="/leaderboards/place-recognition/sessions/{name}">'
        assert f"{href}<code>{MAPPING_SESSION}</code> → <code>{name}</code></a>" in html
    session_api = web.get(f"/api/v1/leaderboards/place-recognition/sessions/{TEST_SESSIONS[0]}").json()
    assert session_api["mapping_session"] == MAPPING_SESSION
    assert session_api["label"] == f"{MAPPING_SESSION} → {TEST_SESSIONS[0]}"
    session_html = web.get(f"/leaderboards/place-recognition/sessions/{TEST_SESSIONS[0]}").text
    parse_strict(session_html)
    assert f"Session pair <code>{MAPPING_SESSION}</code> → <code>{TEST_SESSIONS[0]}</code>" in session_html
    assert f"{MAPPING_SESSION} → {TEST_SESSIONS[0]}" in web.get("/").text
    # The submission page's per-session table: the pair, and Table III's columns with N_tp.
    page = web.get(f"/submissions/{submission_id}").text
    parse_strict(page)
    table = page.split("<h2>Results</h2>", 1)[1].split("</table>", 1)[0]
    assert "Session (mapping → test)" in table
    assert f"<code>{MAPPING_SESSION}</code> → <code>{TEST_SESSIONS[1]}</code>" in table
    headers = re.findall(r'<th scope="col" class="n">([^<]+)', table)
    assert [h.strip() for h in headers] == ["N_tp / L", "N_tp / t_n", "s_PRF", "N_p", "N_fp", "N_tp"]
    # A session that could not be scored is still named as its pair.
    tiny.execute(
        update(SessionResult)
        .where(SessionResult.submission_id == submission_id)
        .values(ok=False, error="could not be scored", metrics={})
    )
    tiny.commit()
    failed = web.get(f"/submissions/{submission_id}").text
    assert f"<code>{MAPPING_SESSION}</code> → <code>{TEST_SESSIONS[0]}</code>" in failed
    # Other tracks keep plain session names.
    odometry = web.get("/api/v1/leaderboards/odometry").json()["sessions"]
    assert odometry[0] == {"name": TEST_SESSIONS[0], "mapping_session": None, "label": TEST_SESSIONS[0]}
