"""The committed full report is what the generator makes of the committed results."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from taut.allocation.recommendation import load_recommendation
from taut_bench.recommend import recommend
from taut_bench.report import write_report
from taut_bench.results import load

#: The newest committed run of the full suite.
RESULTS = max((Path(__file__).resolve().parents[1] / "results").glob("*-full"))


@pytest.fixture(scope="module")
def committed_results() -> dict[str, Any]:
    """The committed run's results, read and validated against the schema once (the validation of the full
    run takes most of these tests' time)."""
    return load(RESULTS / "results.json.gz")


@pytest.mark.slow
def test_committed_report_is_rendered_from_the_committed_results(committed_results: dict[str, Any]) -> None:
    assert write_report(committed_results) == (RESULTS / "report.md").read_text()


@pytest.mark.slow
def test_the_packaged_recommendation_is_the_committed_runs(committed_results: dict[str, Any]) -> None:
    """``taut backends --recommend`` reads ``taut/data/recommendation.json``: it is the committed full run's
    ``recommendation.json``, and that is what :func:`recommend` makes of the run's results."""
    packaged = load_recommendation()
    assert packaged == load_recommendation(RESULTS / "recommendation.json")
    assert packaged == recommend(committed_results)


def test_the_success_rate_of_a_backend_that_is_no_optimiser_carries_its_note():
    report = (RESULTS / "report.md").read_text()
    # the headline and per-set tables (the ones with a success column) come before the cold/warm section
    with_success = report.split("## Cold against warm")[0]
    rows = [line for line in with_success.splitlines() if line.startswith("| `interval`")]
    assert len(rows) == 7 and all(row.startswith("| `interval` †") for row in rows)
    # the note comes from the registry's capabilities (interval: optimizer=False), with its description
    assert "† `interval` (the paper's interval rule on the null-space variable m" in report
    assert "is not an optimiser" in report
    assert not any(line.startswith("| `daqp` †") for line in report.splitlines())
