"""yml files, ``key:value`` command-line values and dotted keys, read safely (never ``eval``)."""

from __future__ import annotations

import ast
import re
from pathlib import Path
from typing import Any

import yaml

from sb3_drag.checks import UsageError


class ConfigLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads ``1e-3`` as a float (plain YAML 1.1 wants ``1.0e-3``) and
    refuses a key given twice in one mapping (PyYAML keeps the last silently); keys merged in with
    ``<<: *anchor`` may be overridden."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge" or not isinstance(key_node, yaml.ScalarNode):
                continue
            key = self.construct_object(key_node)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    "while reading a mapping", node.start_mark, f"found the key {key!r} twice", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


ConfigLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


#: the most values and nesting a settings file may hold (a "billion laughs" file of aliases holds 10^9)
MAX_VALUES, MAX_DEPTH = 100_000, 32


def check_bounded(data: Any, where: str) -> Any:
    """``data`` itself, once it is known to hold at most :data:`MAX_VALUES` values (aliases counted
    each time they are used) nested at most :data:`MAX_DEPTH` deep: the checks that walk it stay quick.

    :param data: what ``yaml.load`` returned
    :param where: the file, for the message
    :raises UsageError: when it holds more
    """
    count = 0
    stack = [(data, 0)]
    while stack:
        value, depth = stack.pop()
        count += 1
        if count > MAX_VALUES or depth > MAX_DEPTH:
            raise UsageError(
                f"{where} holds more than {MAX_VALUES} values or nests deeper than {MAX_DEPTH} (aliases counted each time "
                "they are used); a settings file is smaller: give the run's own file"
            )
        children = value.values() if isinstance(value, dict) else value if isinstance(value, list) else ()
        stack.extend((child, depth + 1) for child in children)
    return data


def load_yaml(path: str | Path, what: str) -> Any:
    """Read a yml file with :class:`ConfigLoader`.

    :param path: the file
    :param what: how the error message names the file, e.g. ``"--conf-file"``
    :raises UsageError: when the file is missing, unreadable or not valid yml
    """
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"{what}: no such file {str(path)!r}; give the path of an existing .yml file")
    try:
        with path.open() as f:
            data = yaml.load(f, Loader=ConfigLoader)  # noqa: S506 (a SafeLoader subclass)
    except UnicodeDecodeError as e:
        raise UsageError(f"{what}: {str(path)!r} is not a text file (a binary or zip?); give a .yml file") from e
    except (OSError, yaml.YAMLError) as e:
        raise UsageError(f"{what}: cannot read {str(path)!r}: {' '.join(str(e).split())}") from e
    return check_bounded(data, f"{what}: {str(path)!r}")


def _dict_call(text: str) -> dict[str, Any] | None:
    """Read rl-zoo's ``dict(a=1, b=[2, 3])`` form with literal arguments only, else ``None``."""
    try:
        node = ast.parse(text, mode="eval").body
    except SyntaxError:
        return None
    if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args):
        return None
    try:
        return {kw.arg: ast.literal_eval(kw.value) for kw in node.keywords if kw.arg is not None}
    except ValueError:
        return None


def parse_value(text: str) -> Any:
    """Parse one command-line value: yml first, then Python literals and ``dict(...)``.

    ``"0.001"``, ``"1e-3"`` -> float; ``"[64, 64]"`` -> list; ``"{a: 1}"`` -> dict;
    ``"(1, 'episode')"`` -> tuple; ``"dict(net_arch=[64, 64])"`` -> dict; ``"normal"`` -> str.

    :param text: the value as typed after ``key:``
    :raises UsageError: when the text is not valid yml (e.g. an unclosed bracket)
    """
    try:
        value = yaml.load(text, Loader=ConfigLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as e:
        first_line = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise UsageError(f'malformed value {text!r} ({first_line}); quote it, e.g. key:"[64, 64]"') from e
    if isinstance(value, str):
        try:
            return ast.literal_eval(value)
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            as_dict = _dict_call(value)
            return value if as_dict is None else as_dict
    return value


def parse_key_values(items: list[str], flag: str) -> dict[str, Any]:
    """Parse ``key:value`` pairs as rl-zoo's ``-params`` does (but without ``eval``).

    :param items: the strings after the flag
    :param flag: the flag's name for error messages
    :return: ``{key: value}``; a key may be dotted (``representation.lam``)
    :raises UsageError: for an item without ``:``, an empty key or a malformed value
    """
    parsed: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition(":")
        key = key.strip()
        if not sep or not key or not all(part.isidentifier() for part in key.split(".")):
            raise UsageError(f"{flag}: malformed item {item!r}; write key:value, e.g. {flag} learning_rate:0.001")
        try:
            parsed[key] = parse_value(text)
        except UsageError as e:
            raise UsageError(f"{flag} {key}: {e}") from e
    return parsed


def set_dotted(mapping: dict[str, Any], dotted_key: str, value: Any) -> None:
    """``set_dotted(d, "a.b", 1)`` sets ``d["a"]["b"] = 1``, creating inner dicts as needed.

    :param mapping: the dict to change in place
    :param dotted_key: ``"a.b.c"``
    :param value: the new value
    :raises UsageError: when a parent key holds a non-mapping value
    """
    *parents, last = dotted_key.split(".")
    node = mapping
    for i, part in enumerate(parents):
        child = node.setdefault(part, {})
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            prefix = ".".join(parents[: i + 1])
            raise UsageError(f"cannot set {dotted_key!r}: {prefix!r} is {child!r}, not a mapping")
        node = child
    node[last] = value


def get_dotted(mapping: dict[str, Any], dotted_key: str) -> Any:
    """``get_dotted(d, "a.b")`` is ``d["a"]["b"]``; ``None`` where a key is missing.

    :param mapping: the nested dict
    :param dotted_key: ``"a.b.c"``
    """
    node: Any = mapping
    for part in dotted_key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node


def deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``base`` where mappings in ``override`` are merged key by key, other values replace.

    :param base: the original mapping (not changed)
    :param override: the values that win
    """
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged
