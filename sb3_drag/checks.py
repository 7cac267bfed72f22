"""Checking user settings: keys (closest valid one suggested), value types, dotted class names.

One checker for every configuration: the yml blocks of ``train.py``, the kwargs checked against
a constructor's signature, and :class:`~sb3_drag.RepresentationConfig`'s fields.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import inspect
import numbers
import pickle
import types
import typing
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

T = TypeVar("T")

#: exit status of ``train.py`` and the sweep command for a :class:`UsageError` (the same as argparse's)
USAGE_EXIT_CODE = 2


class UsageError(ValueError):
    """A problem with the user's settings, command line or run folder, in one line that says how to fix it.

    ``train.py`` prints ``str(error)`` and exits with :data:`USAGE_EXIT_CODE`.
    """

    def __str__(self) -> str:
        return " ".join(super().__str__().split())


def did_you_mean(name: str, options: Iterable[str]) -> str:
    """A ``"; did you mean 'x'?"`` suffix naming the closest option, or ``""`` if none is close.

    >>> did_you_mean("lamda", ["lam", "alpha"])
    "; did you mean 'lam'?"

    :param name: what the user wrote
    :param options: the valid names
    """
    by_lower = {str(option).lower(): str(option) for option in options}
    matches = difflib.get_close_matches(str(name).lower(), list(by_lower), n=1, cutoff=0.6)
    return f"; did you mean {by_lower[matches[0]]!r}?" if matches else ""


def check_choice(what: str, value: str, options: Iterable[str]) -> None:
    """Raise :class:`UsageError` unless ``value`` is one of ``options`` (closest one suggested).

    :param what: the name of the setting, e.g. ``"--algo"``
    :param value: the value received
    :param options: the allowed values
    """
    options = list(options)
    if value not in options:
        shown = ", ".join(options) if len(options) <= 12 else ", ".join(options[:12]) + ", ..."
        raise UsageError(f"{what}: unknown value {value!r}{did_you_mean(value, options)} (choose from {shown})")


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


@contextmanager
def user_errors(where: str) -> Iterator[None]:
    """Turn a ``ValueError``/``TypeError`` raised while building ``where`` into a :class:`UsageError`.

    The components validate their arguments at construction; this keeps their message and
    says which part of the configuration it came from.

    :param where: the yml block or flag being built, e.g. ``"representation"``
    """
    try:
        yield
    except UsageError:
        raise
    except (ValueError, TypeError) as e:
        raise UsageError(f"{where}: {e}" if where else str(e)) from e


@contextmanager
def file_errors(where: str) -> Iterator[None]:
    """Turn any error while reading an untrusted file into one line: a :class:`UsageError` saying ``where``.

    A pickle that ``weights_only=True`` refuses is named as such (torch's own message
    suggests loading it unsafely).

    :param where: the file and what it should be, e.g. ``"'run/representation.pt' is unreadable"``
    """
    try:
        yield
    except UsageError:
        raise
    except pickle.UnpicklingError as e:
        raise UsageError(f"{where}: it holds a pickled object, which is refused (loading it could run code)") from e
    except Exception as e:
        first = (str(e).strip().splitlines() or [""])[0]
        raise UsageError(f"{where} ({type(e).__name__}{': ' + first if first else ''})") from e


_TYPE_NAMES = {int: "an integer", float: "a number", bool: "true or false", str: "a string", dict: "a mapping"}


def _type_name(annotation: Any) -> str:
    origin, args = typing.get_origin(annotation) or annotation, typing.get_args(annotation)
    if origin in (list, tuple):
        element = args[0] if args else Any
        return "a list" if element is Any else f"a list of {_type_name(element).split(' ', 1)[1]}s"
    return _TYPE_NAMES.get(origin, getattr(origin, "__name__", str(origin)))


def coerce(name: str, value: Any, annotation: Any, example: Any = None) -> Any:
    """Check ``value`` against a type annotation; integral floats (``1e5``) become ints, lists tuples.

    >>> coerce("n_epochs", 1e1, int), coerce("channels", [8, 16], tuple[int, ...])
    (10, (8, 16))

    :param name: the setting, for the error message
    :param value: the value
    :param annotation: ``int``, ``float``, ``bool``, ``str``, ``dict[...]``, ``list[X]``,
        ``tuple[X, ...]``, ``X | None`` or ``Any``
    :param example: a valid value the error message shows, ``None`` for none
    :raises TypeError: naming the setting, the expected type and the value received
    """
    if annotation is Any:
        return value
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        if value is None and len(options) < len(args):
            return None
        for option in options:
            try:
                return coerce(name, value, option)
            except TypeError:
                pass
        expected = " or ".join(_type_name(o) for o in options) + (" or null" if len(options) < len(args) else "")
    else:
        kind = origin or annotation
        number = isinstance(value, numbers.Real) and not isinstance(value, bool)
        if kind is float and number:
            return float(value)
        if kind is int and number and float(value).is_integer():
            return int(value)
        if kind in (list, tuple) and isinstance(value, (list, tuple)):
            element = args[0] if args else Any
            try:
                return kind(coerce(name, v, element) for v in value)
            except TypeError:
                pass
        elif isinstance(value, kind) and not (kind in (int, float) and isinstance(value, bool)):
            return value
        expected = _type_name(annotation)
    hint = "" if example is None else f"; e.g. {name}={example!r}"
    raise TypeError(f"{name} must be {expected}, got {value!r} ({type(value).__name__}){hint}")


def from_mapping(cls: type[T], mapping: Any, where: str) -> T:
    """Build the dataclass ``cls`` from a yml mapping, checking its keys (the closest valid one suggested).

    The values are checked by ``cls`` itself (:func:`check_fields` in its ``__post_init__``).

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
    missing = [
        n
        for n, f in fields.items()
        if n not in mapping and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise UsageError(f"{where}: missing required key {missing[0]!r}")
    with user_errors(where):
        return cls(**mapping)


def check_fields(instance: Any) -> None:
    """Check (and coerce in place) every field of a dataclass instance against its annotation.

    For a dataclass's ``__post_init__``; the error shows the field's default as an example.

    :param instance: a dataclass instance (frozen ones too)
    :raises TypeError: for the first field of the wrong type
    """
    hints = typing.get_type_hints(type(instance))
    for f in dataclasses.fields(instance):
        default = None if f.default is dataclasses.MISSING else f.default
        example = list(default) if isinstance(default, tuple) else default
        object.__setattr__(instance, f.name, coerce(f.name, getattr(instance, f.name), hints[f.name], example))


def keyword_parameters(factory: Callable[..., Any], skip: Iterable[str] = ()) -> list[str]:
    """Names of the keyword parameters of ``factory`` (a class: its ``__init__``).

    A class whose ``__init__`` forwards ``**kwargs`` also takes its base classes' parameters.

    :param factory: a class or function
    :param skip: names to leave out
    """
    skipped = {"self", *skip}
    inits = (
        [c.__dict__["__init__"] for c in factory.__mro__ if "__init__" in c.__dict__]
        if isinstance(factory, type)
        else [factory]
    )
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


def signature_kwargs(
    cls: type, mapping: Any, where: str, keys: Iterable[str], extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """A yml block of keyword arguments of ``cls``, checked against its ``__init__`` and completed with its defaults.

    Each setting keeps the one default of the constructor it configures.

    :param cls: the class the block configures (e.g. :class:`~sb3_drag.LatentGoalWrapper`)
    :param mapping: the yml block (``None`` counts as empty)
    :param where: the block's name for error messages
    :param keys: the parameters of ``cls`` the block may set
    :param extra: further keys of the block, not ``cls``'s, with their defaults (of the type they take)
    :raises UsageError: unknown key (closest suggested) or a value of the wrong type
    """
    mapping = {} if mapping is None else mapping
    if not isinstance(mapping, dict):
        raise UsageError(f"{where}: expected a mapping of keys to values, got {mapping!r}")
    parameters, hints = inspect.signature(cls).parameters, typing.get_type_hints(cls.__init__)  # type: ignore[misc]
    defaults = {
        **{key: (parameters[key].default, hints[key]) for key in keys},
        **{k: (v, type(v)) for k, v in (extra or {}).items()},
    }
    check_keys(where, mapping, defaults)
    with user_errors(where):
        return {key: coerce(key, mapping.get(key, default), annotation) for key, (default, annotation) in defaults.items()}


def resolve_allowed(name: Any, what: str, base: type, prefixes: tuple[str, ...], example: str) -> type:
    """:func:`resolve_dotted` for a setting that names a class: only a ``base`` subclass from
    ``prefixes`` is allowed, checked on the name before anything is imported. The class is
    imported, never called: a run folder's settings cannot make a run import or call other code.

    :param name: the dotted name
    :param what: the setting, for the message (``"policy_kwargs.activation_fn"``)
    :param base: the class it must subclass
    :param prefixes: the dotted prefixes it may start with (``("torch.nn.",)``)
    :param example: an allowed name, for the message
    :raises UsageError: in one line naming the allowed ones
    """
    allowed = f"a subclass of {base.__name__} from {' or '.join(p.rstrip('.') for p in prefixes)}, e.g. {example!r}"
    if not (isinstance(name, str) and name.replace(":", ".").startswith(prefixes)):
        raise UsageError(f"{what}: {name!r} is not allowed; give {allowed}")
    obj = resolve_dotted(name, what)
    if not (isinstance(obj, type) and issubclass(obj, base)):
        raise UsageError(f"{what}: {name!r} is not a class of the kind allowed; give {allowed}")
    return obj


def resolve_dotted(name: str, what: str) -> Any:
    """Import the object a dotted path names: ``"sb3_drag.DRAGBuffer"``, ``"torch.nn.ReLU"`` (never ``eval``).

    ``"package.module:Name"`` is accepted too. The longest importable module prefix is
    imported, then the rest is looked up as attributes.

    :param name: the dotted path
    :param what: the setting it came from, for the error message (e.g. ``"replay_buffer_class"``)
    :raises UsageError: when no prefix imports or an attribute is missing (closest name suggested)
    """
    if not isinstance(name, str) or not name:
        raise UsageError(f"{what}: expected a dotted class name such as 'sb3_drag.DRAGBuffer', got {name!r}")
    parts = name.replace(":", ".").split(".")
    if not all(part.isidentifier() for part in parts):
        raise UsageError(f"{what}: {name!r} is not a dotted name; write e.g. 'sb3_drag.DRAGBuffer'")
    for split in range(len(parts), 0, -1):
        module_name = ".".join(parts[:split])
        try:
            obj: Any = importlib.import_module(module_name)
        except ModuleNotFoundError as e:
            if e.name is not None and not module_name.startswith(e.name):
                raise UsageError(f"{what}: importing {module_name!r} failed: {e}") from e
            continue
        for attr in parts[split:]:
            if not hasattr(obj, attr):
                options = {n for n in [*dir(obj), *getattr(obj, "__all__", [])] if not n.startswith("_")}
                raise UsageError(
                    f"{what}: {getattr(obj, '__name__', module_name)!r} has no attribute {attr!r}"
                    f"{did_you_mean(attr, options)} (in {name!r})"
                )
            obj = getattr(obj, attr)
        return obj
    raise UsageError(f"{what}: no module named {parts[0]!r} (in {name!r}); give a full dotted path like 'sb3_drag.DRAGBuffer'")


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
