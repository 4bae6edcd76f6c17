"""Benchmark definition and data: schema (benchmark.yaml, calibration.yaml), the folder reader,
session naming, the DRIVE-like generator, the real-data importer and the participant export.

Read a benchmark only through `app.benchmarks.folder.read_benchmark`.
"""
