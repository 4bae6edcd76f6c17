"""The Prometheus multi-process folder (`PROMETHEUS_MULTIPROC_DIR`), set up before any metric exists.

prometheus-client picks its storage when it is first imported: with the variable set, every process
writes its samples to files in that folder and a scrape merges them. So the folder must be chosen
before the metrics modules are imported, which is why this module imports nothing from it.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import MutableMapping
from pathlib import Path

MULTIPROC_ENV = "PROMETHEUS_MULTIPROC_DIR"


def fresh_metrics_dir(path: Path) -> Path:
    """Empty `path` (samples of processes from an earlier run must not add up with this one's) and
    create it. For a supervisor that owns the folder (`serve`)."""
    shutil.rmtree(path, ignore_errors=True)
    path.mkdir(parents=True, exist_ok=True)
    return path


def ensure_metrics_dir(role: str, environ: MutableMapping[str, str] | None = None) -> Path:
    """Make sure the processes started from here share a multi-process folder: the given one (created
    if missing), or a new private one for this `role` (e.g. `drivebench worker` with a prefork pool,
    whose pool processes must add up in the metrics the worker serves)."""
    env = os.environ if environ is None else environ
    given = env.get(MULTIPROC_ENV)
    if given:
        folder = Path(given)
        folder.mkdir(parents=True, exist_ok=True)
        return folder
    folder = Path(tempfile.mkdtemp(prefix=f"drivebench-{role}-metrics-"))
    env[MULTIPROC_ENV] = str(folder)
    return folder
