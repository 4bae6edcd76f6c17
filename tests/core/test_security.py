"""Passwords are argon2id hashes; tokens are random, shown once, and stored only as their SHA-256."""

from __future__ import annotations

import hashlib

from app.core.security import (
    generate_token,
    hash_password,
    hash_token,
    looks_like_token,
    password_needs_rehash,
    verify_password,
)


def test_password_hash_is_argon2id_and_verifies_only_the_right_password() -> None:
    hashed = hash_password("correct horse")
    assert hashed.startswith("$argon2id$")
    assert verify_password(hashed, "correct horse")
    assert not verify_password(hashed, "correct horsE")
    assert not verify_password("not-a-hash", "correct horse")
    assert not password_needs_rehash(hashed)


def test_generated_tokens_are_unique_well_formed_and_hashed_with_sha256() -> None:
    tokens = [generate_token() for _ in range(50)]
    assert len({t.plaintext for t in tokens}) == 50
    for token in tokens:
        assert looks_like_token(token.plaintext)
        assert token.plaintext.startswith(f"dbk_{token.prefix}_")
        assert token.token_hash == hashlib.sha256(token.plaintext.encode()).hexdigest()
        assert hash_token(token.plaintext) == token.token_hash
    assert not looks_like_token("dbk_short")
    assert not looks_like_token("Bearer xyz")
