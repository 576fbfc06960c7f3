"""The "system packages required" helper (tests/system_packages.py) on a fake machine: a PATH and a /usr of
its own, so that the skip and the failure are tested whatever this machine has installed."""

from __future__ import annotations

import pytest

from system_packages import CPP_CLIENT, REQUIRE, missing, require


def _machine(tmp_path, programs=("cmake", "g++", "pkg-config"), files=(
        "include/zmq.hpp", "share/cmake/cppzmq/cppzmqConfig.cmake", "include/msgpack.hpp",
        "lib/x86_64-linux-gnu/cmake/msgpackc-cxx/msgpack-config.cmake")):
    """A PATH folder holding ``programs`` (executables) and a prefix holding ``files``."""
    bin_dir, prefix = tmp_path / "bin", tmp_path / "usr"
    bin_dir.mkdir(parents=True)
    for program in programs:
        (bin_dir / program).write_text("#!/bin/sh\n")
        (bin_dir / program).chmod(0o755)
    for name in files:
        (prefix / name).parent.mkdir(parents=True, exist_ok=True)
        (prefix / name).write_text("")
    return str(bin_dir), [prefix]


def test_a_machine_with_everything_misses_nothing(tmp_path):
    path, prefixes = _machine(tmp_path)
    assert missing(CPP_CLIENT, path, prefixes) == []
    require(CPP_CLIENT, "the C++ client", path=path, prefixes=prefixes, environ={REQUIRE: "1"})   # returns


def test_each_missing_piece_names_its_package(tmp_path):
    path, prefixes = _machine(tmp_path / "a", programs=("cmake", "pkg-config"), files=("include/zmq.hpp",))
    # no compiler; cppzmq's CMake file and all of msgpack-cxx absent
    assert missing(CPP_CLIENT, path, prefixes) == ["g++", "cppzmq-dev", "libmsgpack-cxx-dev"]
    path, prefixes = _machine(tmp_path / "b", programs=("c++",))
    assert missing(CPP_CLIENT, path, prefixes) == ["cmake", "pkg-config"]


def test_a_non_executable_program_does_not_count(tmp_path):
    path, prefixes = _machine(tmp_path)
    (tmp_path / "bin" / "cmake").chmod(0o644)
    assert missing(CPP_CLIENT, path, prefixes) == ["cmake"]


def test_missing_packages_skip_with_their_names_and_the_install_line(tmp_path):
    path, prefixes = _machine(tmp_path, files=())
    with pytest.raises(pytest.skip.Exception) as skipped:
        require(CPP_CLIENT, "the C++ client of taut serve", path=path, prefixes=prefixes, environ={})
    reason = str(skipped.value)
    assert "the C++ client of taut serve needs the Debian packages cppzmq-dev, libmsgpack-cxx-dev" in reason
    assert "apt-get install cppzmq-dev libmsgpack-cxx-dev" in reason


@pytest.mark.parametrize("value, fails", [("1", True), ("0", False), ("", False)])
def test_the_environment_variable_turns_the_skip_into_a_failure(tmp_path, value, fails):
    path, prefixes = _machine(tmp_path, programs=("g++", "pkg-config"))
    outcome = pytest.fail.Exception if fails else pytest.skip.Exception
    with pytest.raises(outcome) as raised:
        require(CPP_CLIENT, "the C++ client", path=path, prefixes=prefixes, environ={REQUIRE: value})
    assert "cmake" in str(raised.value)
    assert (f"{REQUIRE}=1 requires them" in str(raised.value)) == fails
