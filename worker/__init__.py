"""Celery scoring workers: `worker.celery_app` (the app), `worker.tasks`, `worker.sweeper`.

`worker` imports `app`; `app` never imports `worker` (it sends tasks by name).
"""
