"""Mappings from yml onto typed dataclasses: unknown keys get the closest valid key suggested."""

from __future__ import annotations

import dataclasses
import inspect
import types
import typing
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

from sb3_drag.cli.errors import UsageError, did_you_mean, user_errors

T = TypeVar("T")


def check_keys(where: str, keys: Iterable[str], allowed: Iterable[str]) -> None:
    """Raise :class:`UsageError` for the first key not in ``allowed``, suggesting the closest.

    :param where: the yml block, e.g. ``"representation"`` (``""`` for the top level)
    :param keys: the keys found
    :param allowed: the valid keys
    """
    allowed = sorted(allowed)
    for key in keys:
        if key not in allowed:
            name = f"{where}.{key}" if where else str(key)
            raise UsageError(
                f"unknown key {name!r}{did_you_mean(str(key), allowed)} (valid keys{' of ' + where if where else ''}: "
                f"{', '.join(allowed)})"
            )


def _type_name(annotation: Any) -> str:
    return getattr(annotation, "__name__", str(annotation))


def coerce(name: str, value: Any, annotation: Any) -> Any:
    """Check ``value`` against a type annotation; integral floats (``1e5``) become ints.

    :param name: dotted key for the error message
    :param value: the yml value
    :param annotation: ``int``, ``float``, ``bool``, ``str``, ``dict[...]``, ``list[...]``,
        ``tuple[...]``, ``X | None`` or ``Any``
    :raises UsageError: naming the key, the expected type and the value received
    """
    origin = typing.get_origin(annotation)
    if annotation is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        errors = []
        for option in typing.get_args(annotation):
            if option is type(None):
                if value is None:
                    return None
                continue
            try:
                return coerce(name, value, option)
            except UsageError as e:
                errors.append(e)
        raise errors[0] if errors else UsageError(f"{name}: expected None, got {value!r}")
    expected = origin or annotation
    if expected is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if expected is int and isinstance(value, float) and value.is_integer():
        return int(value)
    if expected is tuple and isinstance(value, list):
        value = tuple(value)
    if expected is list and isinstance(value, tuple):
        value = list(value)
    ok = isinstance(value, expected) and not (expected in (int, float) and isinstance(value, bool))
    if not ok:
        raise UsageError(f"{name}: expected {_type_name(expected)}, got {value!r} ({type(value).__name__})")
    return value


def from_mapping(cls: type[T], mapping: Any, where: str) -> T:
    """Build the dataclass ``cls`` from a yml mapping, checking keys and field types.

    :param cls: a dataclass whose fields have defaults or are required
    :param mapping: the yml value (``None`` counts as empty)
    :param where: the yml block's name for error messages
    :raises UsageError: unknown or missing key, wrong type, or a ``ValueError`` from ``cls``
    """
    mapping = {} if mapping is None else mapping
    if not isinstance(mapping, dict):
        raise UsageError(f"{where}: expected a mapping of keys to values, got {mapping!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    check_keys(where, mapping, fields)
    hints = typing.get_type_hints(cls)
    missing = [n for n, f in fields.items() if n not in mapping and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise UsageError(f"{where}: missing required key {missing[0]!r}")
    values = {key: coerce(f"{where}.{key}" if where else key, value, hints[key]) for key, value in mapping.items()}
    with user_errors(where):
        return cls(**values)


def keyword_parameters(factory: Callable[..., Any], skip: Iterable[str] = ()) -> list[str]:
    """Names of the keyword parameters of ``factory`` (a class: its ``__init__``).

    A class whose ``__init__`` forwards ``**kwargs`` also takes its base classes' parameters.

    :param factory: a class or function
    :param skip: names to leave out
    """
    skipped = {"self", *skip}
    inits = [c.__dict__["__init__"] for c in factory.__mro__ if "__init__" in c.__dict__] if isinstance(factory, type) else [factory]
    names: list[str] = []
    for init in inits:
        params = inspect.signature(init).parameters.values()
        names += [
            p.name
            for p in params
            if p.name not in skipped and p.name not in names and not p.name.startswith("_")
            and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        ]  # fmt: skip
        if not any(p.kind == p.VAR_KEYWORD for p in params):
            break
    return names


def to_plain(value: Any) -> Any:
    """Dataclasses, tuples and numpy scalars as plain yml-safe values (dicts, lists, numbers).

    :param value: any nesting of dataclasses, dicts, lists and tuples
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): to_plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_plain(v) for v in value]
    if hasattr(value, "item") and callable(value.item):
        return value.item()
    return value
