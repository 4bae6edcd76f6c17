"""Submissions: upload (safe archives, quota), lifecycle, scoring (`scoring.score_submission`), sweeping."""
