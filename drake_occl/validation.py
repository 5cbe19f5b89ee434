"""The one check of every number a user gives: finite, in range, of the right kind.

Every loader (scenario, layout, plan) and every command-line option passes its
numbers through these functions before any value reaches Drake, numpy or pymoo,
so that NaN, infinity, a string or a value out of range is an
:class:`~drake_occl.errors.InputError` naming the file (or option), the field
and the unit, instead of a Drake assertion, an ``OverflowError`` or a result
that means nothing. Bounds are given by keyword: ``above`` / ``below`` are
strict, ``at_least`` / ``at_most`` inclusive.
"""

import math
import numbers

from drake_occl.errors import InputError


def _show(value, unit):
    text = f"{value:g}" if isinstance(value, float) else repr(value)
    return f"{text} {unit}" if unit else text


def number(source, field, value, unit="", *, above=None, below=None, at_least=None,
           at_most=None) -> float:
    """``value`` as a float, checked to be a finite real number inside the bounds.

    ``unit`` (``m``, ``deg``, ``s``, ``m3``, ...) is written after the values in
    the message. Raises InputError naming ``source`` and ``field``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(source, field, f"expected a number{f' in {unit}' if unit else ''}, "
                         f"got {value!r}")
    if not math.isfinite(value):
        raise InputError(source, field, f"must be a finite number, got {_show(value, unit)}")
    for bound, holds, words in ((above, lambda b: value > b, "above"),
                                (below, lambda b: value < b, "below"),
                                (at_least, lambda b: value >= b, "at least"),
                                (at_most, lambda b: value <= b, "at most")):
        if bound is not None and not holds(bound):
            raise InputError(source, field, f"must be {words} {_show(bound, unit)}, "
                             f"got {_show(value, unit)}")
    return float(value)


def integer(source, field, value, *, at_least=None, at_most=None) -> int:
    """``value`` checked to be a whole number inside the inclusive bounds."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(source, field, f"expected a whole number, got {value!r}")
    for bound, holds, words in ((at_least, lambda b: value >= b, "at least"),
                                (at_most, lambda b: value <= b, "at most")):
        if bound is not None and not holds(bound):
            raise InputError(source, field, f"must be {words} {bound}, got {value}")
    return int(value)


# The seeds numpy's and pymoo's generators take: 0 to 2**32 - 1.
SEED_RANGE = {"at_least": 0, "at_most": 2**32 - 1}


def seed(source, field, value) -> int:
    """A random seed: a whole number from 0 to 2**32 - 1."""
    return integer(source, field, value, **SEED_RANGE)


def vector(source, field, values, length, unit="", **bounds) -> list[float]:
    """A list of ``length`` numbers, each checked by :func:`number` (as ``field[i]``)."""
    if not isinstance(values, list | tuple) or len(values) != length:
        raise InputError(source, field, f"expected {length} numbers{f' in {unit}' if unit else ''}"
                         f", got {values!r}")
    return [number(source, f"{field}[{i}]", v, unit, **bounds) for i, v in enumerate(values)]


def interval(source, field, values, unit="", **bounds) -> list[float]:
    """Bounds ``[min, max]`` with ``min <= max``, each number checked by :func:`number`."""
    lo, hi = vector(source, field, values, 2, unit, **bounds)
    if lo > hi:
        raise InputError(source, field, f"expected bounds [min, max] with min <= max, "
                         f"got {values}")
    return [lo, hi]
