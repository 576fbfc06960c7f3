"""The committed full report is what the generator makes of the committed results."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

from taut.bench.report import write_report

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "2026-12-12-full"


def test_committed_report_is_rendered_from_the_committed_results():
    results = json.load(gzip.open(RESULTS / "results.json.gz"))
    assert write_report(results) == (RESULTS / "report.md").read_text()


def test_the_interval_rule_success_rate_carries_its_note():
    report = (RESULTS / "report.md").read_text()
    # the headline and per-set tables (the ones with a success column) come before the cold/warm section
    with_success = report.split("## Cold against warm")[0]
    rows = [line for line in with_success.splitlines() if line.startswith("| `interval`")]
    assert len(rows) == 7 and all(row.startswith("| `interval` †") for row in rows)
    assert "† `interval` is the paper's selection rule" in report
