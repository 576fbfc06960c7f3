"""The recommendation that ships with taut: it names back-ends that take its problems, and every place that
shows it (``taut backends --recommend``, docs/backends.md) shows the same table."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from taut.allocation.recommendation import (
    REDUNDANCY_CLASSES,
    RULE,
    load_recommendation,
    provenance_line,
    recommendation_table,
)
from taut.allocation.registry import capabilities
from taut.cli import main
from taut.errors import ConfigError

DOCS = Path(__file__).resolve().parents[1] / "docs" / "backends.md"

PACKAGED = load_recommendation()


def test_every_class_and_objective_names_optimisers_that_take_its_problems():
    assert {entry.redundancy for entry in PACKAGED.entries} == set(REDUNDANCY_CLASSES)
    for entry in PACKAGED.entries:
        redundancy = 3 if entry.redundancy == ">2" else int(entry.redundancy)
        assert PACKAGED.choice(redundancy, entry.objective, "control loop") == entry.control_loop
        assert PACKAGED.choice(redundancy, entry.objective, "analysis") == entry.analysis
        for choice in (entry.control_loop, entry.analysis):
            if choice is None:
                assert entry.success_rate in (None, 0.0), (entry.redundancy, entry.objective)
                continue
            found = capabilities(choice.backend)
            assert found.optimizer and found.supports_redundancy(redundancy), (choice.backend, entry.redundancy)
            assert found.supports_objective(entry.objective), (choice.backend, entry.objective)
            assert choice.median_us <= choice.p99_us
        assert entry.lp_feasible <= entry.problems and entry.unsolved <= entry.lp_feasible


def test_backends_recommend_prints_the_packaged_table_with_its_provenance_and_rule(capsys):
    assert main(["backends", "--recommend"]) == 0
    out = capsys.readouterr().out
    assert provenance_line(PACKAGED) in out and RULE in out
    assert out.endswith(recommendation_table(PACKAGED))


def test_docs_show_the_packaged_recommendation():
    docs = DOCS.read_text()
    assert recommendation_table(PACKAGED) in docs
    assert provenance_line(PACKAGED) in docs


def test_a_damaged_recommendation_file_names_the_key(tmp_path):
    data = PACKAGED.model_dump()
    data["entries"][0]["control_loop"] = {**(data["entries"][0]["control_loop"] or {}), "median_us": "fast"}
    path = tmp_path / "recommendation.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match=r"recommendation\.json: entries\[0\]\.control_loop\.median_us: "):
        load_recommendation(path)
