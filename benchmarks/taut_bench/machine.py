"""Where a benchmark ran: CPU, cores, OS, Python, load, and every solver package's version."""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

from taut.machine import load_average

#: Distributions whose versions go into every report (import name differs for some).
PACKAGES = ("taut", "numpy", "scipy", "qpsolvers", "daqp", "quadprog", "proxsuite", "piqp", "highspy",
            "scs", "ecos", "cvxopt", "qpalm", "clarabel", "osqp", "cvxpy", "qtqp", "sip-qp-python", "pyqpmad",
            "jaxopt", "qpax", "jax")


def cpu_model() -> str:
    """The CPU's marketing name from /proc/cpuinfo, else platform.processor()."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def machine_info() -> dict:
    """CPU model, logical cores, OS, Python and the 1/5/15-min load averages at call time."""
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "load_average": load_average(),
    }


def package_versions() -> dict[str, str | None]:
    """``importlib.metadata`` version of each of :data:`PACKAGES` (None if not installed)."""
    versions: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def source_state() -> dict:
    """The git commit of the taut checkout under test and its modified files under ``src/`` and
    ``benchmarks/taut_bench/`` (what the benchmark really ran).

    Only for a taut imported from a checkout (``<root>/src/taut``, editable
    install); an installed wheel has no commit to report (None, no files),
    even when its environment lives inside some other git repository.
    """
    import taut

    package = Path(taut.__file__).resolve().parent
    root = package.parents[1]
    if package != root / "src" / "taut" or not (root / "pyproject.toml").is_file():
        return {"commit": None, "modified": []}

    def git(*args: str) -> str | None:
        try:
            return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10,
                                  check=True).stdout
        except (OSError, subprocess.SubprocessError):
            return None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--", "src", "benchmarks/taut_bench") or ""
    return {"commit": commit.strip() if commit else None,
            "modified": [line[3:] for line in status.splitlines() if line.strip()]}
