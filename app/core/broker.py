"""The kombu broker transport options shared by every process that sends or receives tasks.

The embedded default (`drivebench serve`) uses kombu's filesystem transport in `<data dir>/broker`;
the API's queue client (`app.core.queue`) and the worker app (`worker.celery_app`) must configure it
identically, so the options are built here, once.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

from app.core.errors import UserError

# The kombu filesystem transport's poll period, seconds: workers and pings wait on it.
FILESYSTEM_POLLING_INTERVAL_S = 0.2


def filesystem_broker_dir(broker_url: str) -> Path | None:
    """`filesystem://localhost/abs/dir` (or `filesystem:///abs/dir`) → Path('/abs/dir'); None for any
    other broker URL. The host part means nothing to the transport; naming one keeps kombu from
    warning "No hostname was supplied" on every connection."""
    parts = urlsplit(broker_url)
    if parts.scheme != "filesystem":
        return None
    path = unquote(parts.path)
    if not path or path == "/":
        raise UserError(
            f"BROKER_URL={broker_url!r}: the filesystem transport needs a folder, e.g. filesystem://localhost/srv/broker"
        )
    return Path(path)


def filesystem_transport_options(broker_url: str) -> dict[str, Any] | None:
    """kombu transport options for a `filesystem://localhost/DIR` broker URL (None for other brokers).

    Every process that sends or receives (API, sweeper, workers) must use the same options. One folder
    serves both directions, so what a producer writes is what a consumer reads. Taken messages are
    renamed into `processed/` on the same file system: that atomic rename is what keeps two workers
    from taking the same message (kombu's default moves them to the temp dir, which may be a copy).
    """
    folder = filesystem_broker_dir(broker_url)
    if folder is None:
        return None
    queue_dir, control_dir, processed_dir = folder / "queue", folder / "control", folder / "processed"
    for directory in (queue_dir, control_dir, processed_dir):
        directory.mkdir(parents=True, exist_ok=True)
    return {
        "data_folder_in": str(queue_dir),
        "data_folder_out": str(queue_dir),
        "control_folder": str(control_dir),
        "store_processed": True,
        "processed_folder": str(processed_dir),
        "polling_interval": FILESYSTEM_POLLING_INTERVAL_S,
    }
