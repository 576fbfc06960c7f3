"""Benchmarks of the allocation back-ends: problem sets, metrics, timing, reports.

Run with ``taut bench`` (see :mod:`taut_bench.command` and docs/benchmarks.md).
"""
