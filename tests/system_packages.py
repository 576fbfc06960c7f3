"""Tests that need Debian packages outside Python: found or not, a skip that names them, or a failure.

A test calls :func:`require` with the packages it needs.  When some are missing it is skipped with a reason
that names them and the ``apt-get install`` line, unless the environment variable :data:`REQUIRE` is ``1``
(``.ci/run`` sets it and installs them): then it fails, so that a CI machine without them cannot pass by
skipping.  A package counts as present when what the test uses of it is there: a program on ``PATH``, or
files under ``/usr`` or ``/usr/local`` (a header, a CMake package file).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import pytest

#: The environment variable that turns a skip for missing packages into a failure.
REQUIRE = "TAUT_REQUIRE_SYSTEM_PACKAGES"

#: Where Debian's packages (and a local install) put headers and CMake package files.
PREFIXES = (Path("/usr"), Path("/usr/local"))


@dataclass(frozen=True)
class SystemPackage:
    """A Debian package as a test sees it.

    Parameters
    ----------
    name : str
        The Debian package's name.
    programs : tuple of str
        Present when any one of these is on ``PATH``.
    files : tuple of str
        Present when every one of these glob patterns matches a file under one of the prefixes.
    """

    name: str
    programs: tuple[str, ...] = ()
    files: tuple[str, ...] = ()

    def present(self, path: str | None = None, prefixes: Sequence[Path] = PREFIXES) -> bool:
        """Whether the package's programs and files are there (``path``: the ``PATH`` to search, default the
        process's)."""
        if self.programs and not any(shutil.which(program, path=path) for program in self.programs):
            return False
        return all(any(any(prefix.glob(pattern)) for prefix in prefixes) for pattern in self.files)


#: What ``clients/cpp`` (built by tests/test_service_cpp.py) needs: CMake, a C++ compiler, pkg-config (cppzmq's
#: CMake file finds libzmq through it), cppzmq's and msgpack-cxx's headers and CMake package files.
CPP_CLIENT = (
    SystemPackage("cmake", programs=("cmake",)),
    SystemPackage("g++", programs=("c++", "g++")),
    SystemPackage("pkg-config", programs=("pkg-config", "pkgconf")),
    SystemPackage("cppzmq-dev", files=("include/zmq.hpp", "share/cmake/cppzmq/cppzmqConfig.cmake")),
    SystemPackage("libmsgpack-cxx-dev", files=("include/msgpack.hpp", "lib/*/cmake/msgpackc-cxx/msgpack-config.cmake")),
)


def missing(packages: Sequence[SystemPackage], path: str | None = None,
            prefixes: Sequence[Path] = PREFIXES) -> list[str]:
    """Names of the packages that are not there, in the order given."""
    return [package.name for package in packages if not package.present(path, prefixes)]


def require(packages: Sequence[SystemPackage], what: str, *, path: str | None = None,
            prefixes: Sequence[Path] = PREFIXES, environ: Mapping[str, str] = os.environ) -> None:
    """Skip the calling test (or fail it, with :data:`REQUIRE` = 1) unless every package is there.

    Parameters
    ----------
    packages : sequence of SystemPackage
        What the test needs.
    what : str
        What needs them, for the message ("the C++ client of taut serve").
    path, prefixes : optional
        Where to look (the tests of this module fake them).
    environ : mapping
        The environment (default: the process's).
    """
    absent = missing(packages, path, prefixes)
    if not absent:
        return
    message = (f"{what} needs the Debian packages {', '.join(absent)} "
               f"(apt-get install {' '.join(absent)}; .ci/run installs them)")
    if environ.get(REQUIRE) == "1":
        pytest.fail(f"{message}; {REQUIRE}=1 requires them", pytrace=False)
    pytest.skip(message)
