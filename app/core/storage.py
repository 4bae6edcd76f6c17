"""Files kept in the database as compressed blobs (DESIGN §2: no shared disk between hosts).

`store_bytes` / `store_stream` compress with zlib (level 6) and record the uncompressed size and
SHA-256; `read_bytes` decompresses and verifies both. Arrays are stored as `.npz` (`store_arrays`).
"""

from __future__ import annotations

import hashlib
import io
import zipfile
import zlib
from collections.abc import Mapping
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.models import StoredFile

CHUNK_BYTES = 1 << 20
COMPRESSION_LEVEL = 6


class StoredFileCorrupt(RuntimeError):
    """A stored blob whose size or hash no longer matches what was recorded (an infrastructure fault)."""


class StreamTooLarge(Exception):
    """Raised by `store_stream` when the stream exceeds `max_bytes`."""

    def __init__(self, max_bytes: int) -> None:
        super().__init__(f"more than {max_bytes} bytes")
        self.max_bytes = max_bytes


def store_stream(
    db: Session, stream: BinaryIO, *, kind: str, filename: str, media_type: str, max_bytes: int | None = None
) -> StoredFile:
    """Compress `stream` chunk by chunk into a new StoredFile (flushed, so it has an id)."""
    compressor = zlib.compressobj(COMPRESSION_LEVEL)
    digest = hashlib.sha256()
    out = io.BytesIO()
    size = 0
    while chunk := stream.read(CHUNK_BYTES):
        size += len(chunk)
        if max_bytes is not None and size > max_bytes:
            raise StreamTooLarge(max_bytes)
        digest.update(chunk)
        out.write(compressor.compress(chunk))
    out.write(compressor.flush())
    data = out.getvalue()
    row = StoredFile(
        kind=kind,
        filename=filename,
        media_type=media_type,
        compression="zlib",
        size_bytes=size,
        stored_bytes=len(data),
        sha256=digest.hexdigest(),
        data=data,
    )
    db.add(row)
    db.flush()
    return row


def store_bytes(db: Session, content: bytes, *, kind: str, filename: str, media_type: str) -> StoredFile:
    return store_stream(db, io.BytesIO(content), kind=kind, filename=filename, media_type=media_type)


def find_identical(db: Session, *, kind: str, sha256: str) -> StoredFile | None:
    """An existing file of `kind` with this content hash (to share unchanged ground truth across versions)."""
    return db.scalars(
        select(StoredFile).where(StoredFile.kind == kind, StoredFile.sha256 == sha256).limit(1)
    ).first()


def decode(row: StoredFile) -> bytes:
    """The uncompressed content of `row`, checked against its recorded size and SHA-256."""
    data = zlib.decompress(row.data) if row.compression == "zlib" else bytes(row.data)
    if len(data) != row.size_bytes or hashlib.sha256(data).hexdigest() != row.sha256:
        raise StoredFileCorrupt(f"stored file {row.id} ({row.filename}) does not match its recorded hash")
    return data


def read_bytes(db: Session, file_id: int) -> bytes:
    row = db.get(StoredFile, file_id)
    if row is None:
        raise StoredFileCorrupt(f"stored file {file_id} is missing")
    return decode(row)


def arrays_to_npz(arrays: Mapping[str, NDArray[np.generic]]) -> bytes:
    """An `.npz` (readable by `np.load`) that is byte-identical for identical arrays.

    `np.savez` stamps members with the current time; fixed member times make the bytes (and so the
    stored SHA-256) a function of the content, which lets unchanged ground truth be shared.
    """
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_STORED) as archive:
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(arrays[name]), allow_pickle=False)
            archive.writestr(
                zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0)), member.getvalue()
            )
    return buffer.getvalue()


def npz_to_arrays(content: bytes) -> dict[str, NDArray[np.generic]]:
    with np.load(io.BytesIO(content), allow_pickle=False) as npz:
        return {name: npz[name] for name in npz.files}


def store_arrays(
    db: Session, arrays: Mapping[str, NDArray[np.generic]], *, kind: str, filename: str
) -> StoredFile:
    return store_bytes(
        db, arrays_to_npz(arrays), kind=kind, filename=filename, media_type="application/x-npz"
    )


def read_arrays(db: Session, file_id: int) -> dict[str, NDArray[np.generic]]:
    return npz_to_arrays(read_bytes(db, file_id))
