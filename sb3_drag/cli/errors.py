"""User errors of the command line: one line on stderr, exit code 2, nothing written."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Iterator
from contextlib import contextmanager

#: exit status of every bad-input error (the same as argparse's)
USAGE_EXIT_CODE = 2


class UsageError(Exception):
    """A problem with the user's command line, yml file or run folder.

    ``train.py`` prints ``str(error)`` as one line and exits with :data:`USAGE_EXIT_CODE`.
    The message names the problem and how to fix it.
    """

    def __str__(self) -> str:
        return " ".join(super().__str__().split())


def did_you_mean(name: str, options: Iterable[str]) -> str:
    """A ``"; did you mean 'x'?"`` suffix naming the closest option, or ``""`` if none is close.

    :param name: what the user wrote
    :param options: the valid names
    """
    by_lower = {option.lower(): option for option in options}
    matches = difflib.get_close_matches(name.lower(), list(by_lower), n=1, cutoff=0.6)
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


@contextmanager
def user_errors(where: str) -> Iterator[None]:
    """Turn a ``ValueError``/``TypeError`` raised while building ``where`` into a :class:`UsageError`.

    The components validate their arguments at construction; this keeps their message and
    says which part of the configuration it came from.

    :param where: the yml block or flag being built, e.g. ``"representation"``
    """
    try:
        yield
    except (ValueError, TypeError) as e:
        raise UsageError(f"{where}: {e}" if where else str(e)) from e
