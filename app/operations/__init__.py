"""The host's view of the service: health, worker heartbeats, Prometheus metrics, backups.

Nothing here changes a submission: it observes (health, metrics from the database), records that a
worker lives (heartbeats), and copies the database (backup/restore).
"""
