"""The read path's micro-cache: fresh within its TTL, one refresh at a time after it, off at 0."""

from __future__ import annotations

import time
from typing import Any

from app.core.http import MicroCache, Rendered


def test_a_fresh_entry_is_served_and_an_expired_one_is_rendered_again_by_one_reader() -> None:
    cache = MicroCache(ttl_s=0.05)
    old = Rendered(b"old", '"1"')
    assert cache.get("k") is None
    cache.put("k", old)
    assert cache.get("k") is old
    time.sleep(0.06)
    assert cache.peek("k") is None  # a peek never takes the refresh ...
    assert cache.get("k") is None  # the first reader after the TTL renders it again ...
    assert cache.peek("k") is old
    assert cache.get("k") is old  # ... the others meanwhile get the previous rendering
    new = Rendered(b"new", '"2"')
    cache.put("k", new)
    assert cache.get("k") is new


def test_before_routing_one_request_takes_the_refresh_and_the_others_keep_the_old_rendering() -> None:
    # The tail of the read path: after each TTL every request that arrived before someone took the
    # refresh went through routing, a thread and a database slot; now only the one that renders does.
    cache = MicroCache(ttl_s=0.05)
    old = Rendered(b"old", '"1"')
    assert cache.serve("k") == (None, False)  # nothing yet: the endpoint renders
    cache.put("k", old)
    assert cache.serve("k") == (old, False)
    time.sleep(0.06)
    assert cache.serve("k") == (None, True)  # the first after the TTL renders it again ...
    assert cache.serve("k") == (old, False)  # ... everyone else gets the previous one meanwhile
    assert cache.get("k") is old
    cache.put("k", Rendered(b"new", '"2"'))
    assert cache.serve("k")[0] == Rendered(b"new", '"2"')
    cache.STALE_S = 0.0
    time.sleep(0.06)
    assert cache.serve("k") == (None, False)  # too old to serve at all


def test_an_entry_past_the_stale_window_is_never_served() -> None:
    cache = MicroCache(ttl_s=0.01)
    cache.STALE_S = 0.02
    cache.put("k", Rendered(b"old", '"1"'))
    time.sleep(0.05)
    assert cache.get("k") is None
    assert cache.get("k") is None


def test_ttl_zero_turns_the_cache_off_and_the_oldest_entries_go_first() -> None:
    off = MicroCache(ttl_s=0)
    off.put("k", Rendered(b"x", '"1"'))
    assert off.get("k") is None
    small = MicroCache(ttl_s=60, max_entries=2)
    for key in ("a", "b", "c"):
        small.put(key, Rendered(key.encode(), f'"{key}"'))
    assert [small.get(k) is not None for k in ("a", "b", "c")] == [False, True, True]


def test_the_api_keeps_its_start_up_objects_out_of_the_collector_while_it_runs(
    api_settings: Any, broker: Any
) -> None:
    # A full collection walking the ~140 000 start-up objects stopped the process for ~100 ms, the
    # read path's p99 (bench/README.md); frozen, they are skipped, and released at shutdown.
    import gc

    from fastapi.testclient import TestClient

    from app.main import create_app

    gc.unfreeze()
    with TestClient(create_app(api_settings)) as client:
        assert gc.get_freeze_count() > 10_000
        assert client.get("/api/v1/health/live").status_code == 200
    assert gc.get_freeze_count() == 0
