"""The base of every validated settings table, how its problems are told, and how settings are layered.

Settings are pydantic models (:class:`SettingsTable`): unknown keys are
errors, types are strict (a ``true`` or a ``"2"`` where a number belongs is
refused, an integer is a number), NaN and infinity are refused unless a field
allows them.  A validation failure becomes one
:class:`~taut.errors.ConfigError` (or the caller's kind of error) whose
message says, for each problem, where it is and what was expected, one
problem once::

    crane.toml: controller.lamda: unknown key, did you mean 'lambda'?
    cogiro.toml: cables[0].frame_anchor: expected 3 numbers, got 2
    cogiro.toml: platform.mass: must be > 0 kg (got -91.0)

Problems are joined by ``"; "`` on one line.  How a document is layered
from files and flags is :mod:`taut.layering`; how files are read,
:mod:`taut.io`.
"""

from __future__ import annotations

import re
import types
from collections.abc import Mapping
from typing import Annotated, Any, TypeVar, Union, get_args, get_origin

from annotated_types import MaxLen, MinLen
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError
from pydantic.fields import FieldInfo

from taut.errors import ConfigError, TautError, closest_match, did_you_mean

__all__ = ["SettingsTable", "Vector2", "Vector3", "format_validation_error", "tagged_union", "validate_table",
           "validation_problems"]


class SettingsTable(BaseModel):
    """Base of the settings models: closed, strict, immutable, finite unless a field says otherwise.

    Dumped as JSON (``model_dump_json``), a non-finite float that a field
    allows is one of the strings of :data:`taut.io.NON_FINITE`, as in every
    JSON file taut writes.
    """

    model_config = ConfigDict(extra="forbid", populate_by_name=True, frozen=True, allow_inf_nan=False,
                              strict=True, ser_json_inf_nan="strings")


Model = TypeVar("Model", bound=BaseModel)


#: A TOML array of exactly two numbers (a list; ``expected 2 numbers, got 3`` otherwise).
Vector2 = Annotated[list[float], Field(min_length=2, max_length=2)]
#: A TOML array of exactly three numbers.
Vector3 = Annotated[list[float], Field(min_length=3, max_length=3)]


def tagged_union(key: str, default: str, *models: type[BaseModel]) -> Any:
    """The type of a table that is one of ``models``, picked by its ``key`` (default ``default``).

    Each model has a ``Literal`` field ``key`` whose default is its tag
    (``law = "computed-torque"``).  Validation errors name the keys of the
    file only (the member, tagged ``key=value``, is left out of the path); a
    value of ``key`` that names no model is one problem at ``<table>.key``
    listing the values that do.

    Parameters
    ----------
    key : str
        The tag field (``"law"``, ``"kind"``, ...).
    default : str
        The tag of a table that does not give ``key``.
    *models : type of BaseModel
        The members.

    Returns
    -------
    Any
        An annotated type for a pydantic field.
    """
    tags = {str(model.model_fields[key].default): model for model in models}
    for tag, model in tags.items():
        _MEMBER_KEYS[f"{key}={tag}"] = (set(_table_keys(model)), tuple(other for other in tags if other != tag))

    def tag_of(value: Any) -> str:
        chosen = value.get(key, default) if isinstance(value, Mapping) else getattr(value, key, default)
        return f"{key}={chosen}"

    members = tuple(Annotated[model, Tag(f"{key}={tag}")] for tag, model in tags.items())
    return Annotated[Union[members], Discriminator(tag_of)]  # noqa: UP007 (a runtime-built union)


#: Location parts pydantic adds for the members of a union type (not keys of the file).
_UNION_TAGS = {"float", "int", "str", "bool", "list[float]", "list[str]", "dict[str,any]", "none"}

#: Tag of each :func:`tagged_union` member -> (its keys, the tags of the other members of its union).
_MEMBER_KEYS: dict[str, tuple[set[str], tuple[str, ...]]] = {}

#: Units a field's description may give (``"kg"``, ``"peak period, s"``), for the bounds in messages.
_UNIT = re.compile(r"kg(?: m\^2)?|N(?:/m)?|m(?:/s(?:\^2)?)?|rad(?:/s)?|s|Hz|bytes|deg")

#: What each kind of pydantic error expected, in the words of a settings file.
_EXPECTED = {
    "float_type": "expected a number", "float_parsing": "expected a number",
    "int_type": "expected an integer", "int_parsing": "expected an integer", "int_from_float": "expected an integer",
    "bool_type": "expected true or false", "bool_parsing": "expected true or false",
    "string_type": "expected a string", "list_type": "expected a list", "tuple_type": "expected a list",
    "dict_type": "expected a table", "model_type": "expected a table", "model_attributes_type": "expected a table",
    "finite_number": "expected a finite number", "missing": "required key is missing",
}

#: The bound of each kind of range error: (its ``ctx`` key, the relation).
_BOUNDS = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="), "less_than": ("lt", "<"),
           "less_than_equal": ("le", "<=")}


def _table_keys(model: type[BaseModel]) -> list[str]:
    """The keys of ``model``'s table as a file spells them (aliases)."""
    return [field.alias or name for name, field in model.model_fields.items()]


def _is_union_tag(item: Any) -> bool:
    tag = str(item).lower().replace(" ", "")
    member = tag.removeprefix("list[").removesuffix("]")
    return isinstance(item, str) and (tag in _UNION_TAGS or member.startswith("constrained-"))


def _member_tag(item: Any) -> str | None:
    """``"key = 'value'"`` for the tag of a :func:`tagged_union` member in a location, else None."""
    key, sep, value = str(item).partition("=")
    return f"{key} = {value!r}" if sep and key.isidentifier() else None


def _not_a_key(item: Any) -> bool:
    """Whether a part of a pydantic location is pydantic's (a validator, a union member), not a key of the file."""
    return isinstance(item, str) and (item.startswith("function-") or _is_union_tag(item) or bool(_member_tag(item)))


def _format_location(location: tuple[Any, ...], key_last: bool = False) -> str:
    """Dotted key path of a pydantic location; with ``key_last`` its last item is a key of the file even if
    it reads like a union member's tag (an unknown key named ``float``)."""
    parts: list[str] = []
    for index, item in enumerate(location):
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif not _not_a_key(item) or (key_last and index == len(location) - 1):
            parts.append(("." if parts else "") + str(item))
    return "".join(parts)


def _strip(node: Any) -> tuple[Any, list[Any]]:
    """A type without its ``Annotated`` wrapping, and the metadata that wrapping held."""
    metadata: list[Any] = []
    while get_origin(node) is Annotated:
        node, *extra = get_args(node)
        metadata.extend(extra)
    return node, metadata


def _member_name(member: Any) -> str:
    """How pydantic names a member of a union in a location (``float``, ``list[float]``, a model's name)."""
    node = _strip(member)[0]
    if get_origin(node) in (list, tuple):
        return f"list[{_member_name(get_args(node)[0])}]" if get_args(node) else "list"
    return getattr(node, "__name__", str(node)).lower()


def _walk(schema: Any, location: tuple[Any, ...]) -> tuple[Any, FieldInfo | None, list[Any]]:
    """The type at ``location`` of ``schema`` (None where the location leaves what the types describe), the
    model field it is in (or None) and the type's metadata."""
    node, metadata = _strip(schema)
    field: FieldInfo | None = None
    for item in location:
        if isinstance(item, str) and item.startswith("function-"):
            continue
        origin = get_origin(node)
        if origin in (Union, types.UnionType):
            members = get_args(node)
            wanted = str(item).lower().replace("constrained-", "")
            chosen = [member for member in members
                      if any(getattr(meta, "tag", None) == item for meta in _strip(member)[1])
                      or _member_name(member) == wanted]
            if chosen or _not_a_key(item):
                node, metadata = _strip(chosen[0]) if chosen else (None, [])
                continue
            others = [member for member in members if member is not type(None)]
            if len(others) != 1:
                return None, field, []
            node, metadata = _strip(others[0])
            origin = get_origin(node)
        if isinstance(node, type) and issubclass(node, BaseModel):
            named = [info for name, info in node.model_fields.items() if item in (name, info.alias)]
            if not named:
                return None, field, []
            field = named[0]
            node, metadata = _strip(field.annotation)
            metadata = [*field.metadata, *metadata]
        elif origin in (list, tuple) and isinstance(item, int) and get_args(node):
            arguments = [a for a in get_args(node) if a is not Ellipsis]      # tuple[int, ...]: every item an int
            node, metadata = _strip(arguments[min(item, len(arguments) - 1)] if origin is tuple else arguments[0])
        elif origin is dict and isinstance(item, str):
            node, metadata = _strip(get_args(node)[1])
        else:
            return None, field, []
    if get_origin(node) in (Union, types.UnionType):      # an optional table or list: what it is when given
        others = [member for member in get_args(node) if member is not type(None)]
        if len(others) == 1:
            node, extra = _strip(others[0])
            metadata = [*metadata, *extra]
    return node, field, metadata


def _unit(field: FieldInfo | None) -> str:
    """`` kg`` where a field's description gives its unit, else ``""``."""
    for piece in re.split(r"[,;(]", (field.description or "") if field is not None else ""):
        if _UNIT.fullmatch(piece.strip()):
            return " " + piece.strip()
    return ""


def _lengths(metadata: list[Any]) -> tuple[int | None, int | None]:
    """The least and most items a list type's metadata allow."""
    least = most = None
    for meta in metadata:
        for item in (meta.metadata if isinstance(meta, FieldInfo) else [meta]):
            if isinstance(item, MinLen):
                least = item.min_length
            elif isinstance(item, MaxLen):
                most = item.max_length
    return least, most


def _items_word(node: Any) -> str:
    """What the items of a list type are, for a message: numbers, lists, tables or values."""
    item = _strip(get_args(node)[0])[0] if get_origin(node) in (list, tuple) and get_args(node) else None
    if item in (float, int):
        return "numbers"
    if get_origin(item) in (list, tuple):
        return "lists"
    return "tables" if isinstance(item, type) and issubclass(item, BaseModel) else "values"


def _got(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _message(item: Mapping[str, Any], schema: Any) -> str:
    """What one pydantic error expected, in the words of a settings file (without what was given)."""
    kind, context = item["type"], item.get("ctx") or {}
    location = tuple(item["loc"])
    if kind in ("too_short", "too_long") and context.get("field_type") in ("List", "Tuple"):
        node, _, metadata = _walk(schema, location)
        least, most = _lengths(metadata)
        least = context.get("min_length", least)
        most = context.get("max_length", most)
        count = f"{least}" if least == most else f"at least {least}" if kind == "too_short" else f"at most {most}"
        words = _items_word(node)
        return f"expected {count} {words[:-1] if count.endswith(' 1') or count == '1' else words}, " \
               f"got {context['actual_length']}"
    if kind in _BOUNDS:
        name, relation = _BOUNDS[kind]
        return f"must be {relation} {context[name]:g}{_unit(_walk(schema, location)[1])}"
    if kind == "literal_error":
        return f"expected {context.get('expected')}"
    if kind == "union_tag_invalid":
        known = [tag.partition("=")[2] for tag in re.findall(r"'([^']*)'", str(context["expected_tags"]))]
        return f"expected one of {', '.join(map(repr, known))}"
    return _EXPECTED.get(kind, str(item["msg"]).removeprefix("Value error, "))


def _given(item: Mapping[str, Any]) -> tuple[bool, Any]:
    """(whether to say what was given, and what) for one pydantic error."""
    if item["type"] == "union_tag_invalid":
        return True, str(item["ctx"]["tag"]).partition("=")[2]
    if item["type"] in ("missing", "extra_forbidden", "too_short", "too_long") or "input" not in item:
        return False, None
    return not isinstance(item["input"], Mapping), item["input"]


def _hint(item: Mapping[str, Any], given: Any) -> str:
    """``, did you mean 'x'?`` for a text that is close to one of the values a setting takes."""
    if not isinstance(given, str):
        return ""
    if item["type"] == "literal_error":
        return did_you_mean(given, re.findall(r"'([^']*)'", str(item["ctx"].get("expected", ""))))
    if item["type"] == "union_tag_invalid":
        return did_you_mean(given, [tag.partition("=")[2] for tag in
                                    re.findall(r"'([^']*)'", str(item["ctx"]["expected_tags"]))])
    return ""


def _union_member(location: tuple[Any, ...]) -> tuple[tuple[Any, ...], str] | None:
    """(the location of the union, the member) for an error inside a member of a number-or-list union."""
    for index, item in enumerate(location):
        if _is_union_tag(item):
            return location[:index], str(item)
    return None


def _fitting_errors(errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The errors of a number-or-list value, of the member whose shape the value has: a list's items are
    not also told "expected a number", a number is not told "expected a list"."""
    inputs: dict[tuple[Any, ...], Any] = {}
    for item in errors:
        member = _union_member(tuple(item["loc"]))
        if member is not None and tuple(item["loc"]) == member[0] + (member[1],) and "input" in item:
            inputs[member[0]] = item["input"]
    kept = []
    for item in errors:
        member = _union_member(tuple(item["loc"]))
        if member is not None and member[0] in inputs:
            is_list_member = member[1].lower().startswith("list[")
            if is_list_member != isinstance(inputs[member[0]], list):
                continue
        kept.append(item)
    return kept or errors


def _unknown_key(location: tuple[Any, ...], schema: Any, absent: list[str]) -> tuple[str, str | None]:
    """The message of an unknown key, and the required key that is missing beside it and that it is a
    misspelling of (None if it is none)."""
    member = _unknown_member_key(location)
    if ", a key of " in member or schema is None or not isinstance(location[-1], str):
        return "unknown key" + member, None
    meant = closest_match(location[-1], absent)
    if meant is None:
        node = _walk(schema, location[:-1])[0]
        known = _table_keys(node) if isinstance(node, type) and issubclass(node, BaseModel) else []
        return "unknown key" + member + did_you_mean(location[-1], known), None
    return f"unknown key{member}, did you mean {meant!r}?", meant


def validation_problems(error: ValidationError, schema: Any = None, prefix: str = "") -> list[tuple[str, str]]:
    """The problems of a validation error: (key path, what was expected and what was given), one per problem.

    An unknown key close to a required key that is missing at the same place
    is one problem (``unknown key, did you mean 'platform_anchor'?``), not
    two; of the alternatives of a number-or-list setting, the one that fits
    the value's shape is told.

    Parameters
    ----------
    error : pydantic.ValidationError
    schema : type, optional
        The model (or type) validated, for the keys and units of its tables (None: messages without them).
    prefix : str
        Key path of the table inside its file (``allocation``).

    Returns
    -------
    list of (str, str)
    """
    errors = _fitting_errors([dict(item) for item in error.errors()])
    missing = [tuple(item["loc"]) for item in errors if item["type"] == "missing"]
    misspelt: set[tuple[Any, ...]] = set()
    by_location: dict[str, list[str]] = {}
    given: dict[str, Any] = {}
    hints: dict[str, str] = {}
    for item in errors:
        location = tuple(item["loc"])
        if item["type"] == "extra_forbidden":
            key_path = _format_location(location, key_last=True)
            absent = [str(other[-1]) for other in missing if other[:-1] == location[:-1] and other not in misspelt]
            message, meant = _unknown_key(location, schema, absent)
            if meant is not None:
                misspelt.add(location[:-1] + (meant,))
        else:
            key_path = _format_location(location)
            if item["type"] == "union_tag_invalid":
                tag = str(item["ctx"]["tag"]).partition("=")[0]
                key_path = f"{key_path}.{tag}" if key_path else tag
            message = _message(item, schema)
        path = ".".join(part for part in (prefix, key_path) if part)
        by_location.setdefault(path, []).append(message)
        say, value = _given(item)
        if say:
            given.setdefault(path, value)
            hints.setdefault(path, _hint(item, value))
    for location in misspelt:
        by_location.pop(".".join(part for part in (prefix, _format_location(location)) if part), None)
    problems = []
    for path, messages in by_location.items():
        unique = list(dict.fromkeys(messages))
        text = unique[0] if len(unique) == 1 else "expected one of: " + " | ".join(unique)
        if path in given and "got " not in text:
            text += f" (got {_got(given[path])}){hints[path]}"
        problems.append((path, text))
    return problems


def _unknown_member_key(location: tuple[Any, ...]) -> str:
    """For a key unknown to the member tagged in ``location``: which other members have it."""
    tag = next((str(item) for item in location if _member_tag(item)), None)
    if tag is None or tag not in _MEMBER_KEYS:
        return ""
    key, _, value = tag.partition("=")
    owners = [other for other in _MEMBER_KEYS[tag][1] if str(location[-1]) in _MEMBER_KEYS[f"{key}={other}"][0]]
    hint = f", a key of {' and '.join(f'{key} = {other!r}' for other in owners)}" if owners else ""
    return f" for {key} = {value!r}{hint}"


def format_validation_error(error: ValidationError, source: str = "", prefix: str = "", schema: Any = None) -> str:
    """One line: ``source: prefix.key.path: what was expected (got ...)``, problems joined by ``; ``.

    Parameters
    ----------
    error : pydantic.ValidationError
    source : str
        The file or argument list the settings came from ("" for none).
    prefix : str
        Key path of the table inside its file (``allocation``).
    schema : type, optional
        The model validated (see :func:`validation_problems`).

    Returns
    -------
    str
    """
    lead = f"{source}: " if source else ""
    return "; ".join(f"{lead}{location + ': ' if location else ''}{text}"
                     for location, text in validation_problems(error, schema, prefix))


def validate_table(model: type[Model], data: Mapping[str, Any], source: str = "", prefix: str = "",
                   error: type[TautError] = ConfigError) -> Model:
    """``data`` validated as ``model``.

    Parameters
    ----------
    model : type of BaseModel
        The settings model.
    data : Mapping
        The table.
    source : str
        The file or argument list it came from, for messages ("" for none).
    prefix : str
        Key path of the table inside its file (``allocation``), for messages.
    error : type of TautError
        What to raise (``ConfigError``).

    Returns
    -------
    BaseModel
        An instance of ``model``.

    Raises
    ------
    TautError
        Of type ``error``, naming every bad key (see :func:`format_validation_error`), or saying that
        ``data`` is not a table at all.
    """
    if not isinstance(data, Mapping):
        where = ": ".join(part for part in (source, prefix) if part) or "settings"
        raise error(f"{where}: must be a table, got {type(data).__name__}")
    try:
        return model.model_validate(dict(data))
    except ValidationError as problem:
        raise error(format_validation_error(problem, source, prefix, model)) from None
