"""Classes named in yml files by dotted path, imported with ``importlib`` (never ``eval``)."""

from __future__ import annotations

import importlib
from typing import Any

from sb3_drag.cli.errors import UsageError, did_you_mean


def resolve_dotted(name: str, what: str) -> Any:
    """Import the object a dotted path names: ``"sb3_drag.DRAGBuffer"``, ``"torch.nn.ReLU"``.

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
