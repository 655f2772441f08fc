"""Tiny value checks shared by the configurations and constructors of every room."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def is_int(v: Any) -> bool:
    """A Python or numpy integer, not a bool."""
    return isinstance(v, int | np.integer) and not isinstance(v, bool)


def is_num(v: Any) -> bool:
    """A finite Python or numpy number, not a bool."""
    return isinstance(v, int | float | np.number) and not isinstance(v, bool) and math.isfinite(v)


def positive_int(name: str, value: Any) -> int:
    """``value`` as an int if it is a positive integer (not a bool); otherwise ``ValueError``
    naming ``name``."""
    if not is_int(value) or value < 1:
        raise ValueError(f"{name} must be a positive int; got {value!r}")
    return int(value)


def widths(name: str, value: Any) -> tuple[int, ...]:
    """A non-empty sequence of positive ints (hidden layer widths) as a tuple; ``ValueError``
    naming ``name`` otherwise."""
    try:
        out = tuple(value)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of positive ints; got {value!r}") from None
    if not out or not all(is_int(h) and h >= 1 for h in out):
        raise ValueError(f"{name} must be a non-empty sequence of positive ints; got {value!r}")
    return tuple(int(h) for h in out)
