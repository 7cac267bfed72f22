"""Constructor checks shared by the goal-selection models (clear errors for bad settings)."""

from __future__ import annotations

import numbers


def check_int(name: str, value: object, minimum: int) -> int:
    """Return ``value`` if it is an integer ``>= minimum``, else raise.

    :param name: the setting's name, quoted in the error
    :param value: the value received
    :param minimum: the smallest allowed value
    :raises TypeError: ``value`` is not an integer (bools are refused)
    :raises ValueError: ``value < minimum``
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer >= {minimum}, got {value!r} of type {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value}; pass a value of at least {minimum}")
    return int(value)


def check_float(
    name: str,
    value: object,
    low: float,
    high: float = float("inf"),
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` as a float if it lies in the interval, else raise.

    :param name: the setting's name, quoted in the error
    :param value: the value received
    :param low: lower end of the allowed interval
    :param high: upper end of the allowed interval
    :param low_open: exclude ``low`` itself
    :param high_open: exclude ``high`` itself
    :raises TypeError: ``value`` is not a real number
    :raises ValueError: ``value`` lies outside the interval (or is NaN)
    """
    interval = f"{'(' if low_open else '['}{low}, {high}{')' if high_open or high == float('inf') else ']'}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number in {interval}, got {value!r} of type {type(value).__name__}")
    x = float(value)
    above_low = x > low if low_open else x >= low
    below_high = x < high if high_open else x <= high
    if not (above_low and below_high):
        raise ValueError(f"{name} must lie in {interval}, got {value}; choose a value inside that interval")
    return x
