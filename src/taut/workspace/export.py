"""Workspace tables as CSV or Parquet, and summaries as strict JSON.

Parquet needs pyarrow (``pip install "taut[workspace]"``); the summary is stored in
the Parquet file's metadata too (key ``taut.summary``), so the table carries
what produced it.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from taut.atomic import atomic_write
from taut.errors import WorkspaceError
from taut.optional import require

FORMATS = ("csv", "parquet")


def plain(value: Any) -> Any:
    """``value`` as strict JSON data.

    Numpy scalars and arrays become Python data, non-finite floats ``"inf"``,
    ``"-inf"`` or ``None`` (NaN); dicts, lists and tuples are converted
    recursively.

    Parameters
    ----------
    value : Any
        A summary value.

    Returns
    -------
    Any
    """
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        number = float(value)
        if math.isnan(number):
            return None
        if math.isinf(number):
            return "inf" if number > 0 else "-inf"
        return number
    return value


def write_summary(summary: dict[str, Any], path: Path) -> Path:
    """Write ``summary`` as indented strict JSON (see :func:`plain`), whole or not at all (atomic rename).

    Parameters
    ----------
    summary : dict
        The summary.
    path : Path
        The JSON file.

    Returns
    -------
    Path
    """
    with atomic_write(path, "w") as handle:
        handle.write(json.dumps(plain(summary), indent=2, allow_nan=False) + "\n")
    return path


def write_table(columns: dict[str, np.ndarray], path: Path, fmt: str = "csv",
                summary: dict[str, Any] | None = None) -> Path:
    """Write equal-length columns to ``path`` as CSV or Parquet.

    CSV: a header row; booleans ``true``/``false``, floats in shortest
    round-trip form, ``inf``/``-inf``.

    Parameters
    ----------
    columns : dict
        Column name -> (N,) array.
    path : Path
        The file.
    fmt : {"csv", "parquet"}
        The format.
    summary : dict, optional
        Stored as JSON under the Parquet schema's metadata key ``taut.summary``
        (not written to a CSV file).

    Returns
    -------
    Path

    Raises
    ------
    WorkspaceError
        On an unknown format or columns of different lengths.
    MissingDependencyError
        For Parquet without pyarrow.
    """
    if fmt not in FORMATS:
        raise WorkspaceError(f"format must be one of {FORMATS}, got {fmt!r}")
    lengths = {name: len(values) for name, values in columns.items()}
    if len(set(lengths.values())) > 1:
        raise WorkspaceError(f"table columns differ in length: {lengths}")
    if fmt == "parquet":
        pa = require("pyarrow", "workspace", "Parquet output (CSV does without)")
        pq = require("pyarrow.parquet", "workspace", "Parquet output (CSV does without)")
        table = pa.table({name: np.asarray(values) for name, values in columns.items()})
        if summary is not None:
            table = table.replace_schema_metadata({"taut.summary": json.dumps(plain(summary), allow_nan=False)})
        pq.write_table(table, path)
        return path
    names = list(columns)
    data = [np.asarray(columns[name]) for name in names]
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(names)
        for row in zip(*(values.tolist() for values in data)):
            writer.writerow(["true" if v is True else "false" if v is False else repr(v) for v in row])
    return path
