"""The bench's settings and figures on taut's foundation: strict suite tables and service-bench sizes, one
message per problem naming the file and the key path, and the JSON policy for its figures."""

from __future__ import annotations

import math

import pytest

from taut.errors import ConfigError
from taut.settings import validate_table
from taut_bench.service_settings import ServiceBenchSettings
from taut_bench.suite import load_suite, suite_path
from taut_bench.summary import rounded


def test_bench_figures_keep_an_infinity_and_mark_a_missing_figure_null():
    assert rounded({"residual": [math.inf, 1.234567], "median": math.nan}) == {"residual": [math.inf, 1.2346],
                                                                                 "median": None}


def test_a_suite_name_close_to_a_packaged_one_is_named():
    with pytest.raises(ConfigError, match=r"did you mean 'quick'\?"):
        load_suite("quik")


@pytest.mark.parametrize("old, new, message", [
    ("repeats = ", 'repeats = "3" #', r"repeats: expected an integer \(got '3'\)"),
    ("per_shape = 2", "per_shape = true", r"sets.random-dense.per_shape: expected an integer \(got True\)"),
    ("per_shape = 2", "per_shap = 2", r"sets.random-dense.per_shap: unknown key, did you mean 'per_shape'\?"),
])
def test_suite_files_are_strict_tables(tmp_path, old, new, message):
    """A text or a boolean where a number belongs, or an unknown key: one line naming the file and the key path."""
    bad = tmp_path / "bad.toml"
    text = suite_path("quick").read_text()
    assert old in text
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError, match=rf"^{bad}: {message}$"):
        load_suite(bad)


def test_the_service_bench_sizes_are_a_strict_table():
    """A text where a count belongs, or a count or a duration out of range, is refused naming the key."""
    with pytest.raises(ConfigError, match=r"ticks: expected an integer \(got '5'\)"):
        validate_table(ServiceBenchSettings, {"ticks": "5"})
    with pytest.raises(ConfigError, match=r"rounds: must be >= 1 \(got 0\)"):
        validate_table(ServiceBenchSettings, {"rounds": 0})
    with pytest.raises(ConfigError, match=r"paced_s: must be > 0 s \(got -1.0\)"):
        validate_table(ServiceBenchSettings, {"paced_s": -1.0})
    with pytest.raises(ConfigError, match=r"paced_seconds: unknown key, did you mean 'paced_s'\?"):
        validate_table(ServiceBenchSettings, {"paced_seconds": 10.0})


def test_a_duration_flag_spelt_outside_the_vocabulary_is_refused_naming_the_flag(capsys):
    """``--paced-seconds`` is not a flag (durations end in ``-s``): a usage error naming ``--paced-s``."""
    import argparse

    from taut_bench.command import add_arguments

    parser = argparse.ArgumentParser(prog="taut bench")
    add_arguments(parser)
    assert parser.parse_args(["--service", "--paced-s", "3"]).paced_s == 3.0
    with pytest.raises(SystemExit) as stopped:
        parser.parse_args(["--service", "--paced-seconds", "3"])
    assert stopped.value.code == 2
    assert "--paced-seconds: unknown option, did you mean --paced-s?" in capsys.readouterr().err
