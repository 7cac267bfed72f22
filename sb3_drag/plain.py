"""Run-folder data as plain values, so that reading a run folder never runs code.

:func:`encode` turns nested dicts, lists, tuples, deques, bytes, numpy arrays and scalars into
JSON-style values (tagged dicts) whose arrays go to a ``store`` callback, and :func:`decode`
reverses it. :func:`save_state` / :func:`load_state` put such a tree in a torch file read with
``weights_only=True``; :func:`save_arrays` / :func:`load_arrays` in an ``.npz`` of arrays plus a
JSON header, read with ``allow_pickle=False``.

Objects are never rebuilt from a file: :func:`snapshot` takes the data attributes of an object
and of the objects it holds (an env's episode state, a buffer's arrays), and :func:`restore`
puts them back into a freshly built object of the same classes.
"""

from __future__ import annotations

import enum
import json
import types
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
import torch

ARRAY, SCALAR, BYTES, TUPLE, DEQUE, ITEMS = "__array__", "__scalar__", "__bytes__", "__tuple__", "__deque__", "__items__"
OBJECT, GENERATOR, OBJECTS = "__object__", "__generator__", "__objects__"
_TAGS = {ARRAY, SCALAR, BYTES, TUPLE, DEQUE, ITEMS, OBJECT, GENERATOR, OBJECTS}
HEADER = "__header__"
_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")


class NotPlainError(TypeError):
    """A value that :func:`encode` cannot store as plain data (an object, an object array)."""


def encode(value: Any, store: Callable[[np.ndarray], Any]) -> Any:
    """``value`` as nested dicts, lists, strings, numbers and what ``store`` makes of each array.

    Torch tensors are kept as they are (for :func:`save_state`).

    :param value: the data
    :param store: called with each array (a scalar as a 0-d array, bytes as uint8); its result
        stands for the array
    :raises NotPlainError: for any other object, naming its type
    """
    if value is None or isinstance(value, (bool, str, torch.Tensor)):
        return value
    if isinstance(value, np.generic):  # before int/float: np.float64 is a float
        return {SCALAR: encode(np.asarray(value), store)}
    if isinstance(value, (int, float)):
        return value
    if isinstance(value, bytes):
        return {BYTES: store(np.frombuffer(value, dtype=np.uint8))}
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise NotPlainError("an array of Python objects")
        return {ARRAY: store(value)}
    if isinstance(value, deque):
        return {DEQUE: [encode(v, store) for v in value], "maxlen": value.maxlen}
    if isinstance(value, tuple):
        return {TUPLE: [encode(v, store) for v in value]}
    if isinstance(value, list):
        return [encode(v, store) for v in value]
    if isinstance(value, dict):
        if all(isinstance(k, str) for k in value) and not _TAGS & value.keys():
            return {k: encode(v, store) for k, v in value.items()}
        return {ITEMS: [[encode(k, store), encode(v, store)] for k, v in value.items()]}
    raise NotPlainError(f"a {type(value).__module__}.{type(value).__qualname__}")


def decode(value: Any, load: Callable[[Any], np.ndarray]) -> Any:
    """The data :func:`encode` made ``value`` of; ``load`` turns what ``store`` returned back into the array."""
    if isinstance(value, list):
        return [decode(v, load) for v in value]
    if not isinstance(value, dict):
        return value
    if ARRAY in value:
        return load(value[ARRAY])
    if SCALAR in value:
        return decode(value[SCALAR], load)[()]
    if BYTES in value:
        return load(value[BYTES]).tobytes()
    if TUPLE in value:
        return tuple(decode(v, load) for v in value[TUPLE])
    if DEQUE in value:
        return deque((decode(v, load) for v in value[DEQUE]), maxlen=value["maxlen"])
    if ITEMS in value:
        return {_hashable(decode(k, load)): decode(v, load) for k, v in value[ITEMS]}
    return {k: decode(v, load) for k, v in value.items()}


def _hashable(key: Any) -> Any:
    if isinstance(key, (list, dict, np.ndarray)):
        raise ValueError(f"a dict key is a {type(key).__name__}")
    return key


def is_plain(value: Any) -> bool:
    """Whether :func:`encode` can store ``value``."""
    try:
        encode(value, lambda a: None)
    except NotPlainError:
        return False
    return True


# -- files ------------------------------------------------------------------------------------
def _to_tensor(array: np.ndarray) -> tuple[torch.Tensor, str, list[int]]:
    """The array's bytes as a uint8 tensor, its dtype and its shape (torch has no tensor for every numpy dtype)."""
    array = np.asarray(array, order="C")
    return torch.from_numpy(array.reshape(-1).view(np.uint8).copy()), array.dtype.str, list(array.shape)


def _from_tensor(stored: Any) -> np.ndarray:
    data, dtype, shape = stored
    if not (isinstance(data, torch.Tensor) and data.dtype == torch.uint8 and isinstance(dtype, str)):
        raise ValueError("an array entry is not (uint8 tensor, dtype, shape)")
    return data.numpy().view(np.dtype(dtype)).reshape(tuple(shape))


def save_state(value: Any, file: str | Path | IO[bytes]) -> None:
    """Write ``value`` (:func:`encode`-able) with ``torch.save``, readable with ``weights_only=True``."""
    torch.save(encode(value, _to_tensor), file)


def load_state(file: str | Path | IO[bytes], map_location: str = "cpu") -> Any:
    """Read :func:`save_state`'s file with ``weights_only=True``: a pickled object is refused, never run.

    :raises pickle.UnpicklingError: when the file holds anything but tensors and plain values
    """
    return decode(torch.load(file, map_location=map_location, weights_only=True), _from_tensor)


def save_arrays(value: Any, path: str | Path) -> None:
    """Write ``value`` (:func:`encode`-able, no tensors) to ``path`` as an ``.npz``: its arrays, and a JSON header of the rest."""
    arrays: dict[str, np.ndarray] = {}

    def store(array: np.ndarray) -> str:
        key = f"a{len(arrays)}"
        arrays[key] = array
        return key

    header = json.dumps(encode(value, store))
    arrays[HEADER] = np.frombuffer(header.encode(), dtype=np.uint8)
    with open(path, "wb") as f:
        np.savez(f, **arrays)  # type: ignore[arg-type]  # (numpy's stub types **kwds as allow_pickle's bool)


def load_arrays(path: str | Path) -> Any:
    """Read :func:`save_arrays`'s file with ``allow_pickle=False``.

    :raises ValueError: when it is no such file (a pickle, a truncated zip, a missing array)
    """
    with np.load(path, allow_pickle=False) as npz:
        if not isinstance(npz, np.lib.npyio.NpzFile) or HEADER not in npz.files:
            raise ValueError(f"{path} is not an .npz with a {HEADER}")
        header = json.loads(npz[HEADER].tobytes().decode())
        return decode(header, lambda key: npz[str(key)])


# -- objects ------------------------------------------------------------------------------------
def _state_of(obj: Any) -> dict[str, Any]:
    """What pickling would take of ``obj`` (its ``__getstate__``), as a dict."""
    state = obj.__getstate__() if hasattr(obj, "__getstate__") else None
    return dict(state) if isinstance(state, dict) else dict(vars(obj))


#: classes that stand for another with the same data: rl_zoo3 replaces gymnasium's TimeLimit by its subclass
#: when it is imported, so a run saved in one process and resumed in another may see either
CLASS_ALIASES = {"rl_zoo3.gym_patches.PatchedTimeLimit": "gymnasium.wrappers.common.TimeLimit"}


def _class_name(obj: Any) -> str:
    name = f"{type(obj).__module__}.{type(obj).__qualname__}"
    return CLASS_ALIASES.get(name, name)


def snapshot(value: Any) -> Any:
    """The data ``value`` holds, :func:`encode`-able; ``None`` when it holds none.

    Plain values are taken as they are, numpy generators as their state, objects as their
    attributes, recursively (each object once); classes, functions, modules, enums and objects
    without a ``__dict__`` are left out: a freshly built object has them from its construction.

    :param value: an object (an env, a replay buffer), a list of them, or plain data
    """
    return _node(value, set())


def _node(value: Any, seen: set[int]) -> Any:
    if is_plain(value):
        return {"value": value}
    if isinstance(value, np.random.Generator):
        return {GENERATOR: value.bit_generator.state}
    if isinstance(value, (list, tuple)):
        return {OBJECTS: [_node(v, seen) for v in value]}
    held = not isinstance(value, (type, types.ModuleType, types.FunctionType, types.MethodType, enum.Enum))
    if not (held and hasattr(value, "__dict__")) or id(value) in seen:
        return None
    seen.add(id(value))
    attrs = {}
    for name, attr in _state_of(value).items():
        node = _node(attr, seen)
        if node is not None:
            attrs[name] = node
    return {OBJECT: _class_name(value), "attrs": attrs}


def restore(current: Any, node: Any) -> Any:
    """What ``current``, freshly built like the value :func:`snapshot` took, becomes with its data.

    Plain values replace it; generators and objects are restored in place (only plain values
    and generator states are set, through ``__setstate__`` where the class defines one).

    :raises ValueError: when a class or an attribute differs from the snapshot's
    """
    if not isinstance(node, dict):
        raise ValueError("a snapshot entry is not a mapping")
    if "value" in node:
        return node["value"]
    if GENERATOR in node:
        if not isinstance(current, np.random.Generator):  # not made yet (gymnasium seeds at the first reset)
            kind = node[GENERATOR].get("bit_generator") if isinstance(node[GENERATOR], dict) else None
            if kind not in _BIT_GENERATORS:
                raise ValueError(f"a random generator of {kind!r} was saved; numpy's are {', '.join(_BIT_GENERATORS)}")
            current = np.random.Generator(getattr(np.random, kind)())
        current.bit_generator.state = node[GENERATOR]
        return current
    if OBJECTS in node:
        if not isinstance(current, (list, tuple)) or len(current) != len(node[OBJECTS]):
            raise ValueError("a list of objects was saved where this run has another")
        for i, (item, child) in enumerate(zip(current, node[OBJECTS])):
            if child is not None:
                restored = restore(item, child)
                if isinstance(current, list):
                    current[i] = restored
        return current
    saved = str(node.get(OBJECT))
    if CLASS_ALIASES.get(saved, saved) != _class_name(current):
        raise ValueError(f"a {node.get(OBJECT)} was saved where this run has a {_class_name(current)}")
    state = _state_of(current)
    for name, child in node["attrs"].items():
        if name not in state and OBJECT in child:  # data may be set that construction leaves for later, objects not
            raise ValueError(f"{_class_name(current)} has no attribute {name!r}")
        state[name] = restore(state.get(name), child)
    if hasattr(type(current), "__setstate__"):
        current.__setstate__(state)
    else:
        current.__dict__.update(state)
    return current
