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
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError, VerifyMismatchError

from app.core.errors import ServiceUnavailable

T = TypeVar("T")
TOKEN_SCHEME = "dbk"
_hasher = PasswordHasher()

MAX_CONCURRENT_HASHES = 2
"""Password hashes computed at once per process. Each argon2id hash takes 64 MiB and 4 threads:
twenty concurrent logins would take 1.3 GB and every core, slowing every other request; beyond
this many, a login waits for a slot (`HASH_WAIT_S`) and then gets 503 with Retry-After."""

HASH_WAIT_S = 10.0
_hash_slots = threading.BoundedSemaphore(MAX_CONCURRENT_HASHES)


def _with_hash_slot(work: Callable[[], T]) -> T:
    if not _hash_slots.acquire(timeout=HASH_WAIT_S):
        raise ServiceUnavailable(
            "too many logins are being checked at once; retry in a few seconds", headers={"Retry-After": "2"}
        )
    try:
        return work()
    finally:
        _hash_slots.release()


def hash_password(password: str) -> str:
    return _with_hash_slot(lambda: _hasher.hash(password))


def verify_password(password_hash: str, password: str) -> bool:
    """True when `password` matches; never raises for a wrong password or a malformed hash (only
    `ServiceUnavailable` when every hashing slot stays busy for `HASH_WAIT_S`)."""

    def verify() -> bool:
        try:
            return _hasher.verify(password_hash, password)
        except (VerifyMismatchError, VerificationError, InvalidHashError):
            return False

    return _with_hash_slot(verify)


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
