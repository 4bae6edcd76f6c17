"""A token made with a token never outlives it, and revoking a token revokes what it made."""

from __future__ import annotations

from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy.orm import Session

from app.accounts import service
from app.accounts.exceptions import InvalidToken
from app.models import ApiToken, utcnow
from tests.service_helpers import make_user


def _bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def test_a_token_made_with_a_token_expires_with_it_and_is_revoked_with_it(client: Any, db: Session) -> None:
    user = make_user(db, "alice")
    parent = service.create_token(db, user, "laptop", lifetime_days=30)
    db.commit()
    child = client.post(
        "/api/v1/tokens", headers=_bearer(parent.plaintext), json={"name": "ci", "lifetime_days": 3650}
    )
    assert child.status_code == 201, child.text
    assert (
        child.json()["expires_at"]
        == client.get("/api/v1/tokens", headers=_bearer(parent.plaintext)).json()[0]["expires_at"]
    )
    grandchild = client.post("/api/v1/tokens", headers=_bearer(child.json()["token"]), json={"name": "job"})
    assert grandchild.status_code == 201
    for token in (child.json()["token"], grandchild.json()["token"]):
        assert client.get("/api/v1/me", headers=_bearer(token)).status_code == 200
    revoked = client.delete(f"/api/v1/tokens/{parent.token.id}", headers=_bearer(parent.plaintext))
    assert revoked.status_code == 200
    for token in (parent.plaintext, child.json()["token"], grandchild.json()["token"]):
        after = client.get("/api/v1/me", headers=_bearer(token))
        assert after.status_code == 401 and "revoked" in after.json()["detail"], after.text
    db.rollback()
    rows = db.query(ApiToken).order_by(ApiToken.id).all()
    assert [r.parent_token_id for r in rows] == [None, rows[0].id, rows[1].id]
    assert all(r.revoked_at is not None for r in rows)


def test_a_token_whose_parent_was_revoked_or_expired_is_refused_even_without_the_cascade(db: Session) -> None:
    user = make_user(db, "bob")
    now = utcnow()
    parent = service.create_token(db, user, "p", lifetime_days=2, now=now)
    child = service.create_token(db, user, "c", lifetime_days=None, parent=parent.token, now=now)
    assert child.token.expires_at == parent.token.expires_at  # "never" becomes the parent's expiry
    db.flush()
    # Expiry is inherited; a parent revoked behind the cascade's back (a race) still stops the child.
    with pytest.raises(InvalidToken, match="expired on"):
        service.authenticate_token(db, child.plaintext, now=now + timedelta(days=3))
    parent.token.revoked_at = now
    db.flush()
    with pytest.raises(InvalidToken, match=f"was made by token '{parent.token.prefix}', which was revoked"):
        service.authenticate_token(db, child.plaintext, now=now)


def test_a_password_made_token_keeps_its_requested_lifetime(client: Any, db: Session, tmp_path: Path) -> None:
    make_user(db, "carol")
    made = client.post(
        "/api/v1/tokens",
        json={"name": "long", "login": "carol", "password": "password-123", "lifetime_days": 3650},
    )
    assert made.status_code == 201
    db.rollback()
    token = db.query(ApiToken).one()
    assert token.parent_token_id is None
    assert token.expires_at is not None and token.expires_at - token.created_at == timedelta(days=3650)
