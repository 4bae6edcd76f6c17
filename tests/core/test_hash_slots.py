"""At most MAX_CONCURRENT_HASHES password hashes run at once per process; a login that finds every
slot busy for HASH_WAIT_S is a 503 with Retry-After, not one more 64 MiB argon2 run."""

from __future__ import annotations

import pytest

from app.core import security
from app.core.errors import ServiceUnavailable


def test_a_hash_waits_for_a_slot_and_gives_up_with_503_when_all_stay_busy(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    stored = security.hash_password("correct horse")
    monkeypatch.setattr(security, "HASH_WAIT_S", 0.01)
    taken = 0
    try:
        for _ in range(security.MAX_CONCURRENT_HASHES):
            assert security._hash_slots.acquire(timeout=5)
            taken += 1
        with pytest.raises(ServiceUnavailable) as busy:
            security.verify_password(stored, "correct horse")
        assert busy.value.status_code == 503 and busy.value.headers == {"Retry-After": "2"}
    finally:
        for _ in range(taken):
            security._hash_slots.release()
    assert security.verify_password(stored, "correct horse") is True  # slots free again
    assert security.verify_password(stored, "wrong") is False
