"""The ``results.json`` file of ``taut bench``: its schema, validation and reading.

The schema (JSON Schema 2020-12) is package data, ``taut_bench/schema.json``,
so that an installed bench validates its results wherever it runs.  A file
carries the ``schema_version`` of the layout it was written in; a file of
another version does not validate (its ``schema_version`` is the first
mismatch named).
"""

from __future__ import annotations

import gzip
from functools import cache
from pathlib import Path
from typing import Any

import jsonschema

from taut.io import loads_json, packaged_path, read_json

#: Version of the results layout this bench writes (``results["schema_version"]``).
SCHEMA_VERSION = 4


def schema() -> dict[str, Any]:
    """The JSON schema of ``results.json`` (package data ``taut_bench/schema.json``)."""
    loaded: dict[str, Any] = read_json(packaged_path("schema.json", package="taut_bench"))
    return loaded


def _inlined(node: Any, definitions: dict[str, Any]) -> Any:
    """``node`` with every ``{"$ref": "#/$defs/NAME"}`` replaced by the definition it names (itself inlined);
    the keywords beside a reference apply with it (``allOf``)."""
    if isinstance(node, list):
        return [_inlined(item, definitions) for item in node]
    if not isinstance(node, dict):
        return node
    inlined = {key: _inlined(value, definitions) for key, value in node.items() if key not in ("$ref", "$defs")}
    reference = node.get("$ref")
    if reference is None:
        return inlined
    target = _inlined(definitions[reference.removeprefix("#/$defs/")], definitions)
    return {**inlined, "allOf": [*inlined.get("allOf", []), target]} if inlined else target


@cache
def _validator() -> jsonschema.protocols.Validator:
    """The schema's validator, made once, on the schema with its definitions inlined: the same checks without
    a reference lookup per array element (which made validating a full run's results take several times
    longer)."""
    loaded = schema()
    cls = jsonschema.validators.validator_for(loaded)
    cls.check_schema(loaded)
    return cls(_inlined(loaded, loaded.get("$defs", {})))


def validate(results: dict[str, Any]) -> None:
    """Check ``results`` against :func:`schema`.

    Parameters
    ----------
    results : dict
        A results dict of the current :data:`SCHEMA_VERSION`.

    Raises
    ------
    jsonschema.ValidationError
        The most relevant mismatch (:func:`jsonschema.exceptions.best_match`; its path names the field).
    """
    error = jsonschema.exceptions.best_match(_validator().iter_errors(results))
    if error is not None:
        raise error


def load(path: str | Path) -> dict[str, Any]:
    """Read a ``results.json`` (or the gzipped ``results.json.gz``) and validate it.

    Parameters
    ----------
    path : str or Path
        The file; a ``.gz`` suffix means gzip.

    Returns
    -------
    dict
        The results.

    Raises
    ------
    jsonschema.ValidationError
        When the file does not match the schema (a file of another layout first at ``schema_version``).
    """
    path = Path(path)
    with (gzip.open(path, "rt", encoding="utf-8") if path.suffix == ".gz" else path.open(encoding="utf-8")) as handle:
        results: dict[str, Any] = loads_json(handle.read())
    validate(results)
    return results
