"""GET /api/v1/submissions/{id}/figures/{figure_id}: the submission's visibility rule (owner and
admins always; others once published and not hidden), cache headers, and the figures listed in the
submission's JSON."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from sqlalchemy.orm import Session

from app.core.http import FIGURE_MAX_AGE_S
from app.plots.figures import PNG_SIGNATURE, png_size
from app.scoring import SCORER_VERSION
from app.submissions.scoring import score_submission
from tests.service_helpers import TEST_SESSIONS, load_tiny, make_user, token_for, trajectory_archive, upload

PUBLIC, HIDDEN = TEST_SESSIONS


@pytest.fixture
def scored(client: Any, db: Session, tmp_path: Path) -> dict[str, Any]:
    """Alice's scored, unpublished submission (first test session's ground truth public) and a
    second one of hers; tokens of alice, bob and an admin."""
    load_tiny(db, tmp_path / "bench", shown=(PUBLIC,))
    alice = token_for(db, make_user(db, "alice"))
    bob = token_for(db, make_user(db, "bob"))
    admin = token_for(db, make_user(db, "host", admin=True))
    ids = []
    for method in ("m1", "m2"):
        sub_id = upload(client, alice, trajectory_archive(), method=method).json()["id"]
        assert score_submission(db, sub_id, worker_id="test").action == "scored"
        db.commit()
        ids.append(sub_id)
    figures = client.get(f"/api/v1/submissions/{ids[0]}", headers=alice).json()["figures"]
    return {"alice": alice, "bob": bob, "admin": admin, "id": ids[0], "other": ids[1], "figures": figures}


def test_the_submission_json_lists_its_figures_per_session_with_versions(client: Any, scored: Any) -> None:
    figures = scored["figures"]
    assert [(f["session"], f["name"]) for f in figures] == [
        (PUBLIC, "trajectory"),
        (PUBLIC, "error"),
        (PUBLIC, "drift"),
        (HIDDEN, "error"),
        (HIDDEN, "drift"),
    ]
    for f in figures:
        assert f["url"] == f"/api/v1/submissions/{scored['id']}/figures/{f['id']}"
        assert (f["gt_version"], f["scorer_version"]) == (1, SCORER_VERSION)
        assert f["session"] in f["alt"] and f["width_px"] == 640 and f["height_px"] in (420, 520)


def test_an_unpublished_figure_is_served_only_to_its_owner_and_admins_and_never_cached(
    client: Any, scored: Any
) -> None:
    url = scored["figures"][0]["url"]
    for who in ("alice", "admin"):
        response = client.get(url, headers=scored[who])
        assert response.status_code == 200, who
        assert response.headers["content-type"] == "image/png"
        assert response.content[:8] == PNG_SIGNATURE
        assert png_size(response.content) == (
            scored["figures"][0]["width_px"],
            scored["figures"][0]["height_px"],
        )
        assert response.headers["cache-control"] == "private, no-store"
        assert "etag" not in response.headers
        assert response.headers["x-content-type-options"] == "nosniff"
    for headers in (scored["bob"], {}):
        refused = client.get(url, headers=headers)
        assert refused.status_code == 404
        assert refused.json()["error"] == "submission_not_found"  # the same 404 as the submission's


def test_a_published_figure_is_public_with_max_age_and_etag_until_hidden(client: Any, scored: Any) -> None:
    url = scored["figures"][1]["url"]
    assert (
        client.post(f"/api/v1/submissions/{scored['id']}/publish", headers=scored["alice"]).status_code == 200
    )
    public = client.get(url)
    assert public.status_code == 200 and public.content[:8] == PNG_SIGNATURE
    assert public.headers["cache-control"] == f"public, max-age={FIGURE_MAX_AGE_S}"
    etag = public.headers["etag"]
    again = client.get(url, headers={"If-None-Match": etag})
    assert again.status_code == 304 and again.content == b"" and again.headers["etag"] == etag
    assert client.get(url, headers={"If-None-Match": '"other"'}).status_code == 200
    # Hidden by an admin: a 404 for everyone but the owner and admins, as the submission itself.
    hide = client.post(
        f"/api/v1/admin/submissions/{scored['id']}", headers=scored["admin"], json={"hidden": True}
    )
    assert hide.status_code == 200
    assert client.get(url).status_code == 404
    assert client.get(url, headers=scored["bob"]).status_code == 404
    owner = client.get(url, headers=scored["alice"])
    assert owner.status_code == 200 and owner.headers["cache-control"] == "private, no-store"


def test_unpublishing_makes_the_figure_private_again(client: Any, scored: Any) -> None:
    url = scored["figures"][0]["url"]
    client.post(f"/api/v1/submissions/{scored['id']}/publish", headers=scored["alice"])
    assert client.get(url).status_code == 200
    client.post(f"/api/v1/submissions/{scored['id']}/unpublish", headers=scored["alice"])
    assert client.get(url).status_code == 404


def test_a_figure_id_of_another_submission_is_a_404_even_for_the_owner(client: Any, scored: Any) -> None:
    figure_id = scored["figures"][0]["id"]
    for who in ("alice", "admin"):
        response = client.get(
            f"/api/v1/submissions/{scored['other']}/figures/{figure_id}", headers=scored[who]
        )
        assert response.status_code == 404
        assert response.json()["error"] == "figure_not_found"
    missing = client.get(f"/api/v1/submissions/{scored['id']}/figures/999999", headers=scored["alice"])
    assert missing.status_code == 404 and missing.json()["error"] == "figure_not_found"
    assert (
        client.get(f"/api/v1/submissions/{scored['id']}/figures/0", headers=scored["alice"]).status_code
        == 422
    )
