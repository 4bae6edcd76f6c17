"""Figures rendered with matplotlib's Agg canvas (no pyplot, no global backend, nothing at import).

Every function takes plain arrays or scorer results and returns PNG bytes or writes a file, so the
CLI, the worker (plots stored in the database) and the pages share them.
"""
