"""Password hashing (argon2id) and API token material.

Passwords: argon2id via argon2-cffi, with its default (RFC 9106 low-memory) parameters; hashes are
re-computed on login when the parameters change (`needs_rehash`).

API tokens: `dbk_<prefix>_<secret>`, 256 random bits in the secret, shown once. Only the SHA-256
of the whole token is stored: a token is a high-entropy random key, not a guessable password, so a
fast hash is enough (and lets every request look its token up by an indexed equality).
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from dataclasses import dataclass

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError, VerifyMismatchError

TOKEN_SCHEME = "dbk"
_hasher = PasswordHasher()


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def verify_password(password_hash: str, password: str) -> bool:
    """True when `password` matches; never raises for a wrong password or a malformed hash."""
    try:
        return _hasher.verify(password_hash, password)
    except (VerifyMismatchError, VerificationError, InvalidHashError):
        return False


def password_needs_rehash(password_hash: str) -> bool:
    return _hasher.check_needs_rehash(password_hash)


@dataclass(frozen=True)
class NewToken:
    """A freshly generated token: `plaintext` is given to the user once; `token_hash` is stored."""

    plaintext: str
    prefix: str
    token_hash: str


def hash_token(plaintext: str) -> str:
    return hashlib.sha256(plaintext.encode("utf-8")).hexdigest()


def generate_token() -> NewToken:
    prefix = secrets.token_hex(4)
    plaintext = f"{TOKEN_SCHEME}_{prefix}_{secrets.token_urlsafe(32)}"
    return NewToken(plaintext=plaintext, prefix=prefix, token_hash=hash_token(plaintext))


def looks_like_token(value: str) -> bool:
    parts = value.split("_", 2)
    return len(parts) == 3 and parts[0] == TOKEN_SCHEME and len(parts[1]) == 8 and len(parts[2]) >= 32


def constant_time_equal(a: str, b: str) -> bool:
    return hmac.compare_digest(a.encode("utf-8"), b.encode("utf-8"))
