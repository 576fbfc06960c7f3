"""The base of every validated settings table, and one way of reporting what is wrong with one.

Settings are pydantic models: unknown keys are errors, types are strict (a
``true`` or a ``"2"`` where a number belongs is refused, an integer is a
number), NaN and infinity are refused unless a field allows them.  A
validation failure becomes one :class:`~taut.errors.ConfigError` whose
message names the source, the key path and what was expected::

    crane.toml: controller.lambda: expected 6 values (one per state, as trajectory.offset), got 5
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, TypeVar, Union

from pydantic import BaseModel, ConfigDict, Discriminator, Tag, ValidationError

from taut.errors import ConfigError

__all__ = ["SettingsTable", "format_validation_error", "read_toml", "tagged_union", "validate_table"]


def read_toml(path: Path) -> dict[str, Any]:
    """The document of a TOML file.

    Parameters
    ----------
    path : Path
        The file.

    Returns
    -------
    dict
        Its top-level table.

    Raises
    ------
    ConfigError
        Naming the file: it cannot be read, is not UTF-8 text, or is not valid TOML.
    """
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: invalid TOML: {error}") from None
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not UTF-8 text ({error.reason} at byte {error.start})") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot read: {error.strerror}") from None


class SettingsTable(BaseModel):
    """Base of the settings models: closed, strict, immutable, finite unless a field says otherwise."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True, frozen=True, allow_inf_nan=False,
                              strict=True)


Model = TypeVar("Model", bound=BaseModel)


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
        names = {field.alias or name for name, field in model.model_fields.items()}
        _MEMBER_KEYS[f"{key}={tag}"] = (names, tuple(other for other in tags if other != tag))

    def tag_of(value: Any) -> str:
        chosen = value.get(key, default) if isinstance(value, Mapping) else getattr(value, key, default)
        return f"{key}={chosen}"

    members = tuple(Annotated[model, Tag(f"{key}={tag}")] for tag, model in tags.items())
    return Annotated[Union[members], Discriminator(tag_of)]  # noqa: UP007 (a runtime-built union)


#: Location parts pydantic adds for the members of a union type (not keys of the file).
_UNION_TAGS = {"float", "int", "str", "bool", "list[float]", "list[str]", "dict[str,any]", "none"}


#: Tag of each :func:`tagged_union` member -> (its keys, the tags of the other members of its union).
_MEMBER_KEYS: dict[str, tuple[set[str], tuple[str, ...]]] = {}


def _unknown_member_key(location: tuple[Any, ...]) -> str:
    """For a key unknown to the member tagged in ``location``: which other members have it."""
    tag = next((str(item) for item in location if _member_tag(item)), None)
    if tag is None or tag not in _MEMBER_KEYS:
        return ""
    key, _, value = tag.partition("=")
    owners = [other for other in _MEMBER_KEYS[tag][1] if str(location[-1]) in _MEMBER_KEYS[f"{key}={other}"][0]]
    hint = f", a key of {' and '.join(f'{key} = {other!r}' for other in owners)}" if owners else ""
    return f" for {key} = {value!r}{hint}"


def _is_union_tag(item: str) -> bool:
    tag = item.lower().replace(" ", "")
    member = tag.removeprefix("list[").removesuffix("]")
    return tag in _UNION_TAGS or member.startswith("constrained-")


def _member_tag(item: Any) -> str | None:
    """``"key = 'value'"`` for the tag of a :func:`tagged_union` member in a location, else None."""
    key, sep, value = str(item).partition("=")
    return f"{key} = {value!r}" if sep and key.isidentifier() else None


def _format_location(location: tuple[Any, ...], key_last: bool = False) -> str:
    """Dotted key path of a pydantic location; with ``key_last`` its last item is a key of the file even if
    it reads like a union member's tag (an unknown key named ``float``).  The tags of :func:`tagged_union`
    members (``law=computed-torque``) are not keys of the file either."""
    parts: list[str] = []
    for index, item in enumerate(location):
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif (str(item).startswith("function-") or _is_union_tag(str(item)) or _member_tag(item)) and not (
                key_last and index == len(location) - 1):
            continue
        else:
            parts.append(("." if parts else "") + str(item))
    return "".join(parts)


def format_validation_error(error: ValidationError, source: str = "", prefix: str = "") -> str:
    """One line: ``source: prefix.key.path: what was expected (got ...)``, problems joined by ``; ``.

    The alternatives of a union (a number or a list of numbers) are merged
    into one message per key.

    Parameters
    ----------
    error : pydantic.ValidationError
    source : str
        The file or argument list the settings came from ("" for none).
    prefix : str
        Key path of the table inside its file (``allocation``).
    """
    by_location: dict[str, list[str]] = {}
    received: dict[str, Any] = {}
    for item in error.errors():
        key_path = _format_location(tuple(item["loc"]), key_last=item["type"] == "extra_forbidden")
        location = ".".join(part for part in (prefix, key_path) if part)
        message = item["msg"].removeprefix("Value error, ")
        if item["type"] == "union_tag_invalid":
            key, _, value = str(item["ctx"]["tag"]).partition("=")
            known = [tag.partition("=")[2] for tag in re.findall(r"'([^']*)'", str(item["ctx"]["expected_tags"]))]
            location = f"{location}.{key}" if location else key
            message = f"expected one of {', '.join(map(repr, known))} (got {value!r})"
        elif item["type"] == "extra_forbidden":
            message = "unknown key" + _unknown_member_key(tuple(item["loc"]))
        elif item["type"] == "missing":
            message = "required key is missing"
        elif "input" in item and not isinstance(item["input"], dict):
            received[location] = item["input"]
        by_location.setdefault(location, []).append(message)
    lines = []
    for location, messages in by_location.items():
        if len(messages) > 1 and location in received:
            # A number-or-list setting: the member of the other shape only says "not a list" / "not a number".
            other = "Input should be a valid number" if isinstance(received[location], list) \
                else "Input should be a valid list"
            messages = [m for m in messages if m != other] or messages
        text = messages[0] if len(messages) == 1 else "expected one of: " + " | ".join(dict.fromkeys(messages))
        if location in received and "got " not in text:
            text += f" (got {received[location]!r})"
        lines.append(f"{source + ': ' if source else ''}{location + ': ' if location else ''}{text}")
    return "; ".join(lines)


def validate_table(model: type[Model], data: Mapping[str, Any], source: str = "", prefix: str = "") -> Model:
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

    Returns
    -------
    BaseModel
        An instance of ``model``.

    Raises
    ------
    ConfigError
        Naming every bad key (see :func:`format_validation_error`), or saying
        that ``data`` is not a table at all.
    """
    if not isinstance(data, Mapping):
        where = ": ".join(part for part in (source, prefix) if part) or "settings"
        raise ConfigError(f"{where}: must be a table, got {type(data).__name__}")
    try:
        return model.model_validate(dict(data))
    except ValidationError as error:
        raise ConfigError(format_validation_error(error, source, prefix)) from None

