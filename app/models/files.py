"""Stored files: every upload, ground-truth array, error series and plot lives in the database."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import BigInteger, Index, LargeBinary, String
from sqlalchemy.orm import Mapped, mapped_column

from app.models.base import Base, UTCDateTime, utcnow


class StoredFile(Base):
    """One compressed blob. `sha256` and `size_bytes` describe the uncompressed content."""

    __tablename__ = "stored_files"
    __table_args__ = (Index("ix_stored_files_kind_sha256", "kind", "sha256"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    kind: Mapped[str] = mapped_column(String(32))  # upload | groundtruth | timestamps | series | plot
    filename: Mapped[str] = mapped_column(String(255))
    media_type: Mapped[str] = mapped_column(String(100))
    compression: Mapped[str] = mapped_column(String(16))  # "zlib" or "none"
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    stored_bytes: Mapped[int] = mapped_column(BigInteger)
    sha256: Mapped[str] = mapped_column(String(64))
    data: Mapped[bytes] = mapped_column(LargeBinary)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
