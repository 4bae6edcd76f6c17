"""Blobs are stored compressed in the database and read back verified."""

from __future__ import annotations

import io

import numpy as np
import pytest
from sqlalchemy.orm import Session

from app.core import storage
from app.models import StoredFile


def test_bytes_round_trip_compressed_with_size_and_hash(db: Session) -> None:
    content = b"0.0 1 2 3 0 0 0 1\n" * 5000
    row = storage.store_bytes(db, content, kind="upload", filename="a.txt", media_type="text/plain")
    db.commit()
    assert row.size_bytes == len(content)
    assert row.stored_bytes < len(content) // 20
    db.expunge_all()
    assert storage.read_bytes(db, row.id) == content


def test_stream_larger_than_the_limit_is_refused(db: Session) -> None:
    with pytest.raises(storage.StreamTooLarge):
        storage.store_stream(
            db,
            io.BytesIO(b"x" * 3_000_001),
            kind="upload",
            filename="big",
            media_type="x",
            max_bytes=3_000_000,
        )


def test_corrupted_blob_is_detected(db: Session) -> None:
    row = storage.store_bytes(db, b"hello world", kind="upload", filename="h", media_type="text/plain")
    db.commit()
    row.sha256 = "0" * 64
    db.commit()
    with pytest.raises(storage.StoredFileCorrupt, match="does not match"):
        storage.read_bytes(db, row.id)


def test_arrays_round_trip_exactly_and_identical_arrays_give_identical_bytes(db: Session) -> None:
    arrays = {
        "t_ns": np.array([1, 2, 2**62], dtype=np.int64),
        "positions": np.random.default_rng(0).random((3, 3)),
    }
    assert storage.arrays_to_npz(arrays) == storage.arrays_to_npz(dict(arrays))
    row = storage.store_arrays(db, arrays, kind="groundtruth", filename="gt.npz")
    db.commit()
    back = storage.read_arrays(db, row.id)
    assert back["t_ns"].dtype == np.int64 and back["t_ns"].tolist() == [1, 2, 2**62]
    np.testing.assert_array_equal(back["positions"], arrays["positions"])
    found = storage.find_identical(db, kind="groundtruth", sha256=row.sha256)
    assert isinstance(found, StoredFile) and found.id == row.id
