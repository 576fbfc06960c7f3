"""Workspace tables as Parquet or CSV.

Parquet needs pyarrow (``pip install "taut[workspace]"``) and is the format
where it is installed (:func:`taut.io.default_table_format`); the summary is
stored in the Parquet file's metadata too (key ``taut.summary``, JSON as
:func:`taut.io.dumps_json` writes it), so the table carries what produced it.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from taut.atomic import atomic_write
from taut.errors import WorkspaceError
from taut.io import TABLE_FORMATS, default_table_format, dumps_json
from taut.optional import require

FORMATS = TABLE_FORMATS


def write_table(columns: dict[str, np.ndarray], path: Path, fmt: str | None = None,
                summary: dict[str, Any] | None = None) -> Path:
    """Write equal-length columns to ``path`` as Parquet or CSV, whole or not at all: a write stopped half-way
    leaves the previous file, or none (:func:`taut.atomic.atomic_write`).

    CSV: a header row; booleans ``true``/``false``, floats in shortest
    round-trip form, ``inf``/``-inf``.

    Parameters
    ----------
    columns : dict
        Column name -> (N,) array.
    path : Path
        The file.
    fmt : {"parquet", "csv"}, optional
        The format (default: :func:`taut.io.default_table_format`).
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
    fmt = default_table_format() if fmt is None else fmt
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
            table = table.replace_schema_metadata({"taut.summary": dumps_json(summary)})
        with atomic_write(path) as handle:
            pq.write_table(table, handle)
        return path
    names = list(columns)
    data = [np.asarray(columns[name]) for name in names]
    with atomic_write(path, "w") as handle:
        writer = csv.writer(handle)
        writer.writerow(names)
        for row in zip(*(values.tolist() for values in data)):
            writer.writerow(["true" if v is True else "false" if v is False else repr(v) for v in row])
    return path
