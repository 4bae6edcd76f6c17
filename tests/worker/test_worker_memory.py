"""A scoring pool process that grew past WORKER_MAX_MEMORY_MIB is recycled after its task."""

from __future__ import annotations

from pathlib import Path

from app.core.settings import Settings
from worker.celery_app import celery_config


def test_the_worker_recycles_a_pool_process_past_the_memory_setting(tmp_path: Path) -> None:
    default = celery_config(Settings(data_dir=tmp_path))
    assert default["worker_max_memory_per_child"] == 1024 * 1024  # KiB, as Celery counts it
    small = celery_config(Settings(data_dir=tmp_path, worker_max_memory_mib=300))
    assert small["worker_max_memory_per_child"] == 300 * 1024
